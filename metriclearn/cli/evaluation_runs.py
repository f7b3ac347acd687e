"""The evaluations of `metriclearn-evaluate`, each writing its files into a run folder and returning its summary.

`EVALUATIONS` maps ``evaluation.name`` to its runner ``(data, settings, folder, seed, progress, writer) -> summary``
(writer: a TensorBoard ``SummaryWriter`` or None):

- ``cv``: `cross_validate` on the data as collected; writes ``cv.json``;
- ``bootstrap``: `bootstrap_rows` in chunks, each appended to ``replicates.csv`` as it ends
  (``bootstrap.json`` records what is being bootstrapped, so a resumed run can check it goes
  on with the same), then ``intervals.csv``, ``claims.csv`` and ``intervals.png``;
- ``recovery``: `recovery_table` of a planted metric (the dataset's ground truth or a given
  matrix) over a grid of participants and questions, simulated with the dataset's recorded
  settings; each cell appended to ``recovery.csv`` as it is fitted, then ``recovery.png``.
"""

from __future__ import annotations

import io
import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import torch
from tqdm import tqdm

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import (
    bootstrap_rows,
    claim_probabilities,
    percentile_intervals,
    quantity_rows,
    start_quantities,
)
from metriclearn.evaluation.fit_claims import Claim, paper_claims
from metriclearn.evaluation.heldout import CrossValidation, cross_validate, fold_masks, is_conditional, parse_folds
from metriclearn.evaluation.mixture_recovery import MIXTURE
from metriclearn.evaluation.power_study import CellWriter
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.evaluation.recovery import THRESHOLDS, participants_needed, recorded_simulation, recovery_table
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.mixture import parse_components
from metriclearn.learning.run_directory import append_text, complete_lines, write_atomic
from metriclearn.model.choice_model import choice_probabilities

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

__all__ = [
    "EVALUATIONS",
    "GAPS",
    "append_replicates",
    "check_participants",
    "claims_of",
    "mixture_lapse",
    "write_interval_figure",
    "write_json",
    "quantity_names",
    "run_bootstrap",
    "run_cv",
    "run_recovery",
]

GAPS = ("kl_gap_heldout", "kl_gap_heldout_fair")  # the evaluation's own quantities, beside the metric's


def write_json(path: Path, record: Mapping[str, Any]) -> None:
    write_atomic(path, lambda p: p.write_text(json.dumps(record, indent=2) + "\n"))


def _kl_summary(result: CrossValidation, b: int = 0) -> dict[str, Any]:
    n = int(result.answered[b].sum())
    summary: dict[str, Any] = {}
    for split, table in (("train", result.train), ("heldout", result.heldout)):
        for name, kl in table.items():
            summary[f"kl_{split}_{name}"] = kl[b].sum().item()
            summary[f"kl_{split}_{name}_mean"] = kl[b].sum().item() / n
    for gap, baseline in zip(GAPS, ("euclidean", "fair_euclidean")):
        # paired by question: the standard error of the summed gap from the per-question differences
        difference = result.heldout[baseline][b] - result.heldout["learned"][b]
        summary[gap] = difference.sum().item()
        summary[f"{gap}_se"] = (difference.std() * n**0.5).item() if n > 1 else None
    return summary


def _references(data: EvaluationData) -> dict[str, torch.Tensor]:
    """The fixed models cv scores beside the fits, for simulated data: the truth (the simulation's own answer
    probabilities) and the population metric in the paper's model (beta 1, no lapse, no Euclidean-minded group)."""
    if data.truth is None:
        return {}
    population = choice_probabilities(data.population_metric, data.start, data.choices, data.model.continuous)
    return {"truth": data.truth, "population_metric": population}


def run_cv(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """Held-out KL of the learned metric and the baselines on the data as collected; writes cv.json."""
    n = len(data.question_ids)
    k = parse_folds(settings["folds"], n)
    masks = fold_masks(n, k, seed)
    result = cross_validate(data.model, data.start, data.choices, data.counts[None], masks, _references(data))
    summary = {
        "folds": settings["folds"],
        "n_folds": k,
        **_kl_summary(result),
        "fair_euclidean_scale": result.fair_scale[0].item(),
        "converged": bool(result.converged[0]),
    }
    per_question = {name: kl[0].tolist() for name, kl in result.heldout.items()}
    record = {
        **summary,
        "question_ids": data.question_ids,
        "fold_questions": [[data.question_ids[i] for i in mask.nonzero().flatten().tolist()] for mask in masks],
        "heldout_kl_per_question": per_question,
        "matrix": result.matrices[0].tolist(),
    }
    if data.model.conditional:  # "matrix" is then the mean of M(q_s) over the questions' starts
        record["matrices_at_starts"] = {label: m[0].tolist() for label, m in result.at_starts.items()}
    write_json(folder / "cv.json", record)
    if writer is not None:
        for split in ("train", "heldout"):
            writer.add_scalars(f"cv/kl_{split}", {name: summary[f"kl_{split}_{name}"] for name in result.heldout}, 0)
    return summary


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


def _finished_replicates(folder: Path, identity: dict[str, Any]) -> pd.DataFrame | None:
    """The rows an interrupted bootstrap of the same data and model appended; None when there are none."""
    recorded = folder / "bootstrap.json"
    if not recorded.exists():
        return None
    try:
        earlier = json.loads(recorded.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise MetricLearnError(
            f"cannot resume the bootstrap: {recorded} is not the JSON record a bootstrap writes "
            f"({str(exc)[:200]}); use overwrite=true or another folder"
        ) from None
    if not isinstance(earlier, dict):
        earlier = {}
    if earlier != identity:
        changed = sorted(key for key in identity if earlier.get(key) != identity[key])
        raise MetricLearnError(
            f"cannot resume the bootstrap in {str(folder)!r}: it was of other {', '.join(changed)} "
            f"({', '.join(f'{key}={earlier.get(key)!r}' for key in changed)}); use overwrite=true or another folder"
        )
    text, cut = complete_lines(folder / "replicates.csv")
    if cut:
        print(
            f"resuming: the last row of {folder / 'replicates.csv'} was cut by the interruption; its replicates run again"
        )
    return _checked_replicates(folder / "replicates.csv", text) if text.strip() else None


def _checked_replicates(path: Path, text: str) -> pd.DataFrame:
    """The rows of an interrupted bootstrap's replicates.csv, every cell checked (a replicate number, the drawn
    participants, a converged flag, finite numbers elsewhere); a bad cell raises naming its line and column."""
    table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    missing = [name for name in ("replicate", "participants", "converged") if name not in table.columns]
    if missing:
        raise MetricLearnError(f"cannot resume the bootstrap: {path} has no column {missing[0]!r}; use overwrite=true")
    rows = pd.DataFrame(index=table.index)
    for column in table.columns:
        for line, cell in zip(range(2, len(table) + 2), table[column]):
            try:
                _parse_cell(column, cell)
            except ValueError as exc:
                raise MetricLearnError(
                    f"cannot resume the bootstrap: {path}, line {line}, column {column!r}: "
                    f"{cell[:40]!r} is not {exc}; use overwrite=true or mend the file"
                ) from None
        rows[column] = [_parse_cell(column, cell) for cell in table[column]]
    repeated = rows["replicate"][rows["replicate"].duplicated()]
    if len(repeated):
        raise MetricLearnError(
            f"cannot resume the bootstrap: {path}, line {int(repeated.index[0]) + 2}: replicate "
            f"{int(repeated.iloc[0])} is there twice; use overwrite=true"
        )
    return rows


def _parse_cell(column: str, cell: str) -> Any:
    """One replicates.csv cell by its column: ValueError names the form expected."""
    if column == "participants":
        if not cell:
            raise ValueError("the participants drawn")
        return cell
    if column == "converged":
        if cell not in ("True", "False"):
            raise ValueError("True or False")
        return cell == "True"
    if column == "replicate":
        if not cell.isascii() or not cell.isdigit():
            raise ValueError("a replicate number (an integer >= 0)")
        return int(cell)
    try:
        value = float(cell)
    except ValueError:
        raise ValueError("a number") from None
    if not math.isfinite(value):
        raise ValueError("a finite number")
    return value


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


def append_replicates(
    path: Path,
    identity: dict[str, Any],
    total: int,
    chunk: int,
    progress: bool,
    fitted: Callable[[list[int]], pd.DataFrame],
) -> pd.DataFrame:
    """Replicates 0..total-1 by number: those an interrupted bootstrap of the same `identity` appended to `path`
    (checked), the others fitted `chunk` at a time by `fitted(replicates)` and appended; bootstrap.json records the
    identity first."""
    folder = path.parent
    done = _finished_replicates(folder, identity)
    finished = set() if done is None else set(done["replicate"].tolist())
    write_json(folder / "bootstrap.json", identity)
    todo = [r for r in range(total) if r not in finished]
    with tqdm(total=total, initial=total - len(todo), desc="bootstrap replicates", disable=not progress) as bar:
        for start in range(0, len(todo), chunk):
            rows = fitted(todo[start : start + chunk])
            header = not path.exists() or path.stat().st_size == 0
            append_text(path, rows.to_csv(index=False, header=header))
            bar.update(len(rows))
    replicates = pd.read_csv(path)
    return replicates[replicates["replicate"] < total].sort_values("replicate")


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


def _planted(data: EvaluationData, planted: Any) -> torch.Tensor:
    if planted == "ground_truth":
        if data.population_metric is None:
            raise MetricLearnError(
                f"evaluation.planted=ground_truth, but {data.path} is not simulated (no ground truth); "
                f"give a {data.robot.dof} x {data.robot.dof} matrix, e.g. a run's metrics.json 'matrix'"
            )
        return data.population_metric[0]
    try:
        return torch.tensor(planted, dtype=torch.float64)
    except (TypeError, ValueError):
        raise MetricLearnError(
            f"evaluation.planted={planted!r}; expected ground_truth or a {data.robot.dof} x {data.robot.dof} "
            "matrix (a list of rows)"
        ) from None


def mixture_lapse(settings: Mapping[str, Any]) -> bool:
    """`evaluation.lapse`: whether the evaluation's mixtures have a lapse per component (null: false; with
    ``metric=mixture``, `evaluated_family` has set it to ``metric.lapse``)."""
    lapse = settings.get("lapse")
    if lapse is None:
        return False
    if not isinstance(lapse, bool):
        raise MetricLearnError(
            f"evaluation.lapse={lapse!r}; expected true or false (each mixture component with a lapse of its own), "
            "or null (metric.lapse with metric=mixture, else false)"
        )
    return lapse


def run_recovery(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """Recovery of a planted metric over a grid of participants and questions; writes recovery.csv (a cell appended as
    it is fitted, `CellWriter`), recovery.png. The model's family, or `settings["families"]`, is fitted; the family
    ``mixture`` by a mixture of `settings["components"]` from `settings["restarts"]` EM restarts per study."""
    if data.task is None:
        raise MetricLearnError("evaluation=recovery plants one task's metric; set task=contraction or task=expansion")
    table_file = folder / "recovery.csv"
    if table_file.exists():
        raise MetricLearnError(
            f"{table_file} is of an interrupted recovery: a recovery starts over (resume=true is for "
            "bootstraps); pass overwrite=true"
        )
    simulation = recorded_simulation(data.metadata, data.criterion, data.task, **(settings.get("simulation") or {}))
    families = settings.get("families") or [data.model.family]
    components = settings.get("components")
    mixed = components is not None and any(c.conditional for c in parse_components(components, data.robot.dof))
    if mixed or any(is_conditional(family) for family in families):
        raise MetricLearnError(
            f"evaluation=recovery with the families {list(families)}"
            f"{f' and the components {components!r}' if mixed else ''}: a recovery plants one constant metric and "
            "fits constant families; a conditional metric (M depending on the start) is evaluated by evaluation=cv "
            "or evaluation=bootstrap"
        )
    at = settings["at_questions"]
    if at not in settings["questions"]:
        raise MetricLearnError(
            f"evaluation.at_questions={at!r}; expected one of evaluation.questions={settings['questions']}"
        )
    table = recovery_table(
        data.robot,
        _planted(data, settings["planted"]),
        families,
        settings["participants"],
        settings["questions"],
        settings["replicates"],
        seed,
        data.task,
        data.criterion,
        settings.get("claims") or (),
        m=data.choices.shape[1],
        normalization=data.model.normalization,
        threads=None,
        progress=progress,
        on_cell=CellWriter(table_file),
        components=settings.get("components"),
        restarts=settings.get("restarts", 2),
        mixture_lapse=mixture_lapse(settings),
        **simulation,
    )
    _write_recovery_figure(data, table, folder, writer)
    reached = table[table["questions"] == at][["family", "participants", *(f"reached_{t:g}" for t in THRESHOLDS)]]
    return {
        "simulation": simulation,
        "families": list(families),
        "components": settings.get("components") if MIXTURE in families else None,
        "lapse": mixture_lapse(settings) if MIXTURE in families else None,
        "at_questions": at,
        "participants_needed": participants_needed(table, at).to_dict(orient="records"),
        "reached": reached.to_dict(orient="records"),
        "converged_share": float(table["converged"].mean()),
        "cells": len(table),
    }


def _write_recovery_figure(
    data: EvaluationData, table: pd.DataFrame, folder: Path, writer: SummaryWriter | None
) -> None:
    """recovery.png, and the figure to TensorBoard."""
    from metriclearn.plots import recovery_figure, save_png

    title = f"{data.robot.name} {data.criterion} {data.task}: recovery of the planted metric"
    figure = recovery_figure(table, title=title)
    write_atomic(folder / "recovery.png", lambda p: save_png(figure, p, dpi=120))
    if writer is not None:
        writer.add_figure("recovery/alignment", figure, 0)


EVALUATIONS: dict[str, Callable[..., dict[str, Any]]] = {
    "cv": run_cv,
    "bootstrap": run_bootstrap,
    "recovery": run_recovery,
}
