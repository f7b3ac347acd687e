"""The start-dependence comparison over study sizes written to a folder: tables, the verdict, the yaw figure.

`write_study_sizes` runs `metriclearn.analysis.study_sizes.compare_sizes` and writes

- ``scores.csv``: factor, participants, draw, model, kl (held-out KL from the exact
  probabilities, summed over the questions), loglik_per_answer, answers, questions;
- ``gains.csv``: per (factor, model, quantity) the gain over the constant metric paired by
  draw, its mean and 95% Student-t interval (`size_verdict.paired_gains`);
- ``correlations.csv``: corr[joint_2, joint_4] per (factor, model, where, yaw) over the draws
  (`size_verdict.correlation_intervals`), ``within.csv`` whether the conditional's curve lies
  within each band's per-band interval (`size_verdict.within_bands`);
- ``metrics.json``: the settings (the conditional's too), the verdict lines, the gains and the
  strength the conditional chose in each fold;
- ``yaw_correlation.png`` / ``.pdf`` (`metriclearn.plots.yaw_correlation_figure`).

``scripts/start_dependence.py --sizes`` is its command line.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pandas as pd

from metriclearn.analysis.conditional_fitter import StrengthSelectedFit
from metriclearn.analysis.size_verdict import (
    correlation_intervals,
    no_worse,
    paired_gains,
    smallest_gain,
    within_bands,
)
from metriclearn.analysis.study_sizes import SizeComparison, SizeSettings, compare_sizes
from metriclearn.errors import MetricLearnError
from metriclearn.plots import save_figure, yaw_correlation_figure

__all__ = ["verdict_lines", "write_study_sizes"]


def verdict_lines(gains: pd.DataFrame, model: str = "conditional") -> list[str]:
    """Per quantity: the smallest study size with `model`'s paired gain above 0 (or none up to the largest), and
    whether it is no worse than the constant metric at the paper's size (factor 1), when compared there.

    >>> gains = pd.DataFrame({"factor": [1, 3], "model": ["conditional"] * 2, "quantity": ["kl"] * 2,
    ...                       "mean": [0.1, 2.0], "lower": [-1.0, 0.5], "upper": [1.2, 3.5]})
    >>> verdict_lines(gains)[0]
    'kl: the smallest study size with a held-out gain of conditional over constant (paired 95% interval above 0): 3x'
    """
    lines = []
    for quantity in gains[gains["model"] == model]["quantity"].unique():
        smallest = smallest_gain(gains, model, quantity)
        largest = int(gains["factor"].max())
        found = f"{smallest}x" if smallest is not None else f"none up to {largest}x"
        lines.append(
            f"{quantity}: the smallest study size with a held-out gain of {model} over constant "
            f"(paired 95% interval above 0): {found}"
        )
        if 1 in set(gains["factor"]):
            worse = "no worse" if no_worse(gains, model, quantity, 1) else "worse"
            lines.append(f"{quantity}: at the paper's size {model} is {worse} than constant")
    return lines


def _write_tables(result: SizeComparison, out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    result.scores.to_csv(out / "scores.csv", index=False)
    gains = paired_gains(result.scores)
    gains.to_csv(out / "gains.csv", index=False)
    intervals = correlation_intervals(result.correlations)
    intervals.to_csv(out / "correlations.csv", index=False)
    if (intervals["model"] == "conditional").any():
        within_bands(intervals).to_csv(out / "within.csv", index=False)
    return gains, intervals


def write_study_sizes(
    settings: SizeSettings, out: str | Path, conditional: StrengthSelectedFit | None = None, progress: bool = True
) -> tuple[pd.DataFrame, list[str]]:
    """Run the comparison and write the folder `out` (created); returns the paired gains and the verdict lines
    (none without a conditional fit). A folder that cannot be created is a MetricLearnError."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MetricLearnError(f"--out {str(out)!r}: cannot create it ({exc.strerror})") from None
    result = compare_sizes(settings, conditional, progress)
    gains, intervals = _write_tables(result, out)
    lines = verdict_lines(gains) if conditional is not None else []
    record = {
        "settings": {"out": str(out)} | asdict(settings) | {"growth": settings.growth.value},
        "conditional": None if conditional is None else asdict(conditional.settings),
        "verdict": lines,
        "gains": gains.to_dict(orient="records"),
        "chosen_strengths": None if conditional is None else conditional.chosen,
    }
    (out / "metrics.json").write_text(json.dumps(record, indent=1))
    save_figure(yaw_correlation_figure(intervals), out / "yaw_correlation")
    return gains, lines
