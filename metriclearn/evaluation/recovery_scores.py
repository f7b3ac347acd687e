"""How a recovery table scores its fits: alignment and scaled error against the planted metric, a cell's row, and
the participants a threshold needs.

>>> import torch
>>> planted = torch.eye(2, dtype=torch.float64)
>>> fitted = torch.stack([2 * planted, torch.diag(torch.tensor([1.0, 0.0], dtype=torch.float64))])
>>> [round(a, 12) for a in alignment(planted, fitted).tolist()]   # the same direction; 1/sqrt(2)
[1.0, 0.707106781187]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.fit_claims import Claim
from metriclearn.evaluation.quantities import matrix_quantities, normalised

__all__ = ["THRESHOLDS", "alignment", "participants_needed", "scaled_error", "score_row"]

THRESHOLDS = (0.95, 0.99)  #: the alignments a designer asks about: ``reached_<t>`` columns, `participants_needed`


def alignment(planted: torch.Tensor, fitted: torch.Tensor) -> torch.Tensor:
    """tr(M M_hat) / (||M||_F ||M_hat||_F): planted (d, d), fitted (B, d, d) -> (B,)."""
    return (normalised(planted) * normalised(fitted)).sum((-2, -1))


def scaled_error(planted: torch.Tensor, fitted: torch.Tensor) -> torch.Tensor:
    """||M_hat / ||M_hat||_F - M / ||M||_F||_F: planted (d, d), fitted (B, d, d) -> (B,)."""
    return torch.linalg.matrix_norm(normalised(fitted) - normalised(planted))


def score_row(
    family, n, q, planted, fitted, converged, directions, texts, joint_names, weights=None
) -> dict[str, object]:
    """A table row: fitted (B, d, d), converged (B,), weights (B,) the mixture's Euclidean weights (None: NaN)."""
    a, e = alignment(planted, fitted), scaled_error(planted, fitted)
    percentiles = torch.tensor([0.025, 0.975], dtype=torch.float64)
    row: dict[str, object] = {"family": family, "participants": n, "questions": q, "replicates": len(fitted)}
    for name, values in (("alignment", a), ("error", e)):
        low, high = torch.quantile(values, percentiles).tolist()
        row |= {f"{name}_mean": values.mean().item(), f"{name}_low": low, f"{name}_high": high}
    row |= {f"reached_{t:g}": (a >= t).to(torch.float64).mean().item() for t in THRESHOLDS}
    low, high = torch.quantile(weights, percentiles).tolist() if weights is not None else (math.nan, math.nan)
    mean = weights.mean().item() if weights is not None else math.nan
    row |= {"euclidean_weight_mean": mean, "euclidean_weight_low": low, "euclidean_weight_high": high}
    row |= {
        "converged": converged.to(torch.float64).mean().item(),
        "directions": directions[0],
        "entries": directions[1],
    }
    values = matrix_quantities(fitted, joint_names)
    for text in texts:
        row[f"claim:{text}"] = Claim.parse(text).holds(values).to(torch.float64).mean().item()
    return row


def participants_needed(
    table: pd.DataFrame, questions: int, thresholds: Sequence[float] = THRESHOLDS, statistic: str = "low"
) -> pd.DataFrame:
    """The smallest N of the grid whose alignment reaches each threshold at `questions`, per family.

    statistic "low" (the default) reads the 2.5% percentile over the replicates: 97.5% of the
    simulated studies of N participants reach the threshold, the assurance a designer who runs
    one study needs; "mean" reads the average study, and a good share of studies of that N fall
    short of it (half, for a symmetric spread). N counts only when every larger N of the grid
    reaches it too (a noisy dip does not count as reached). Returns family, threshold,
    participants (None: not reached within the grid) and largest_in_grid.
    """
    if statistic not in ("low", "mean"):
        raise MetricLearnError(f"statistic={statistic!r}; expected 'low' (2.5% percentile) or 'mean'")
    available = sorted(set(table["questions"]))
    if questions not in available:
        raise MetricLearnError(f"questions={questions!r} is not in the table; it has questions {available}")
    found = []
    for family, rows in table[table["questions"] == questions].groupby("family", sort=False):
        rows = rows.sort_values("participants")
        values, counts = rows[f"alignment_{statistic}"].to_numpy(), rows["participants"].to_numpy()
        for threshold in thresholds:
            # reached from index k on: the suffix of the grid that stays at or above the threshold
            reached = np.flip(np.logical_and.accumulate(np.flip(values >= threshold)))
            first = int(counts[reached.argmax()]) if reached.any() else None
            found.append(
                {
                    "family": family,
                    "threshold": threshold,
                    "statistic": statistic,
                    "participants": first,
                    "largest_in_grid": int(counts.max()),
                }
            )
    frame = pd.DataFrame(found)
    frame["participants"] = pd.Series([f["participants"] for f in found], dtype=object)  # None stays None, not NaN
    return frame
