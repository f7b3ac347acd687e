"""``evaluation=recovery``: `run_recovery`, how well a planted metric is recovered over a grid of study sizes.

`recovery_table` of a planted metric (the dataset's ground truth or a given matrix) over a grid
of participants and questions, simulated with the dataset's recorded settings; each cell is
appended to ``recovery.csv`` as it is fitted, then ``recovery.png`` is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.heldout import is_conditional
from metriclearn.evaluation.mixture_recovery import MIXTURE
from metriclearn.evaluation.power_study import CellWriter
from metriclearn.evaluation.recovery import recovery_table
from metriclearn.evaluation.recovery_scores import THRESHOLDS, participants_needed
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.durable_files import write_atomic
from metriclearn.learning.mixture import parse_components

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

__all__ = ["mixture_lapse", "run_recovery"]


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
    table_file = folder / "recovery.csv"
    families = _recovered_families(data, settings, table_file)
    at = settings["at_questions"]
    simulation = recorded_simulation(data.metadata, data.criterion, data.task, **(settings.get("simulation") or {}))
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


def _recovered_families(data: EvaluationData, settings: Mapping[str, Any], table_file: Path) -> list[str]:
    """The families a recovery fits (the model's, or `settings["families"]`), once the run is one it can do: one task,
    no interrupted recovery.csv in `table_file`, constant families and components, `at_questions` in the grid."""
    if data.task is None:
        raise MetricLearnError("evaluation=recovery plants one task's metric; set task=contraction or task=expansion")
    if table_file.exists():
        raise MetricLearnError(
            f"{table_file} is of an interrupted recovery: a recovery starts over (resume=true is for "
            "bootstraps); pass overwrite=true"
        )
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
    return families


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
