"""``evaluation=bootstrap``: `run_bootstrap`, the participant bootstrap of a metric model and its claims.

Replicates are fitted in chunks and appended to ``replicates.csv`` as each ends
(`metriclearn.cli.bootstrap_replicates`), then ``intervals.csv``, ``claims.csv`` and
``intervals.png`` are written. `claims_of` are the claims checked (the paper's and the config's),
`quantity_names` the quantities they may name.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import torch

from metriclearn.cli.bootstrap_replicates import append_replicates
from metriclearn.cli.cv_run import GAPS
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import (
    bootstrap_rows,
    claim_probabilities,
    percentile_intervals,
    quantity_rows,
    start_quantities,
)
from metriclearn.evaluation.fit_claims import Claim, paper_claims
from metriclearn.evaluation.heldout import cross_validate, fold_masks, parse_folds
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.durable_files import write_atomic

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

__all__ = [
    "FEW_PARTICIPANTS",
    "check_participants",
    "claims_of",
    "quantity_names",
    "run_bootstrap",
    "write_interval_figure",
]


def quantity_names(data: EvaluationData) -> list[str]:
    """The quantities a bootstrap reports (and claims may name): the model's entries, costs, correlations (a
    conditional model's: of its mean M over the questions' starts, then its costs and correlations at each reference
    start, which no claim can name); the gaps."""
    eye = torch.eye(data.robot.dof, dtype=torch.float64)[None]
    at_starts = dict.fromkeys(data.model.reference_starts, eye) if data.model.conditional else {}
    return [
        *matrix_quantities(eye, data.joint_names, data.model.diagonal),
        *start_quantities(at_starts, data.joint_names),
        *GAPS,
    ]


def claims_of(data: EvaluationData, settings: Mapping[str, Any]) -> list[Claim]:
    """The claims a bootstrap checks (the paper's, when asked, then the config's), each checked against the quantities."""
    texts = paper_claims(data.robot.name, data.task, data.criterion) if settings.get("paper_claims", True) else []
    extra = settings.get("claims") or []
    if not isinstance(extra, (list, tuple)):
        raise MetricLearnError(
            f"evaluation.claims={extra!r}; expected a list of claims, e.g. ['cost[elbow] is largest']"
        )
    names = quantity_names(data)
    claims = [Claim.parse(text) for text in [*texts, *[t for t in extra if t not in texts]]]
    for claim in claims:
        claim.check(names)
    return claims


def _bootstrap_identity(data: EvaluationData, settings: Mapping[str, Any], seed: int, k: int) -> dict[str, Any]:
    return {
        "dataset": str(data.path),
        "dataset_sha256": data.dataset_sha256,
        "criterion": data.criterion,
        "task": data.task,
        "metric": data.model.family,
        "normalization": data.model.normalization,
        "metric_options": dict(data.model.options),
        "seed": seed,
        "folds": settings["folds"],
        "n_folds": k,
    }


#: Below this many participants a bootstrap's intervals rest on few distinct resamples (10 participants give 92,378).
FEW_PARTICIPANTS = 10


def check_participants(data: EvaluationData) -> None:
    count = len(data.participant_ids)
    if count < 2:
        raise MetricLearnError(
            f"evaluation=bootstrap on {data.path}: it has {count} participant(s) "
            f"({', '.join(map(str, data.participant_ids)) or 'none'}); a participant bootstrap needs at "
            "least 2 (with one, every replicate redraws the same answers: zero-width intervals and "
            "P = 1 for every claim); use evaluation=cv"
        )
    if count < FEW_PARTICIPANTS:
        warnings.warn(
            f"evaluation=bootstrap on {data.path}: only {count} participants; the replicates resample so few "
            f"that the intervals and claim probabilities are unreliable (at least {FEW_PARTICIPANTS} advised)",
            RuntimeWarning,
            stacklevel=3,
        )


def run_bootstrap(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """The participant bootstrap; writes bootstrap.json, replicates.csv (appended), intervals.csv, claims.csv, intervals.png.

    Refuses fewer than 2 participants (every replicate would redraw the same answers: zero-width intervals and P = 1
    for every claim) and warns under `FEW_PARTICIPANTS`, where the replicates take few distinct values."""
    check_participants(data)
    claims = claims_of(data, settings)
    n = len(data.question_ids)
    k = parse_folds(settings["folds"], n)
    fits = _ReplicateFits(data, seed, fold_masks(n, k, seed), folder / "replicates.csv")
    total = settings["replicates"]
    replicates = fits.appended(_bootstrap_identity(data, settings, seed, k), total, settings["chunk"], progress)
    intervals = percentile_intervals(fits.estimates(), replicates, settings["confidence"])
    probabilities = claim_probabilities(claims, replicates)
    _write_bootstrap_results(data, folder, total, intervals, probabilities, writer)
    return {
        "replicates": total,
        "n_folds": k,
        "confidence": settings["confidence"],
        "converged_share": float(replicates["converged"].mean()),
        "intervals": intervals.to_dict(orient="records"),
        "claims": probabilities.to_dict(orient="records"),
    }


@dataclass(frozen=True)
class _ReplicateFits:
    """A bootstrap's fits: the data, the seed and the fold masks (k, Q) of its cross-validation, and the
    replicates.csv that each chunk of replicates is appended to as it ends."""

    data: EvaluationData
    seed: int
    masks: torch.Tensor
    path: Path

    def appended(self, identity: dict[str, Any], total: int, chunk: int, progress: bool) -> pd.DataFrame:
        """Replicates 0..total-1 by number (`append_replicates`), fitted by `bootstrap_rows`."""
        return append_replicates(self.path, identity, total, chunk, progress, self._fitted)

    def _fitted(self, replicates: list[int]) -> pd.DataFrame:
        data = self.data
        return bootstrap_rows(
            data.model,
            data.start,
            data.choices,
            data.participant_counts,
            data.participant_ids,
            data.joint_names,
            replicates,
            self.seed,
            self.masks,
        )

    def estimates(self) -> dict[str, float]:
        """Each bootstrapped quantity's estimate: the same fits on the data as collected."""
        data = self.data
        observed = quantity_rows(
            cross_validate(data.model, data.start, data.choices, data.counts[None], self.masks),
            data.joint_names,
            data.model.diagonal,
        )
        return {name: float(observed[name].iloc[0]) for name in quantity_names(data)}


def _write_bootstrap_results(
    data: EvaluationData,
    folder: Path,
    total: int,
    intervals: pd.DataFrame,
    probabilities: pd.DataFrame,
    writer: SummaryWriter | None,
) -> None:
    """intervals.csv, claims.csv and intervals.png; the figure and the claim probabilities to TensorBoard."""
    write_atomic(folder / "intervals.csv", lambda p: intervals.to_csv(p, index=False))
    write_atomic(folder / "claims.csv", lambda p: probabilities.to_csv(p, index=False))
    title = f"{data.robot.name} {data.criterion} {data.task or 'both tasks'} {data.model.family}: {total} participant bootstrap replicates"
    write_interval_figure(folder, intervals, title, writer)
    if writer is not None:
        for row in probabilities.itertuples():
            writer.add_scalar(f"claims/{row.claim}", row.probability, 0)


def write_interval_figure(
    folder: Path, intervals: pd.DataFrame, title: str, writer: SummaryWriter | None, families: Sequence[str] = ()
) -> None:
    """intervals.png of a bootstrap's intervals (`metriclearn.plots.interval_figure`; `families`: a mixture's
    component families, named in its panels' titles), and the figure to TensorBoard."""
    from metriclearn.plots import interval_figure, save_png

    figure = interval_figure(intervals, title, families)
    write_atomic(folder / "intervals.png", lambda p: save_png(figure, p, dpi=120))
    if writer is not None:
        writer.add_figure("bootstrap/intervals", figure, 0)
