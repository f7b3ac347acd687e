"""The learned metric of every (criterion, task) cell of a dataset, with its KL and participant-bootstrap intervals.

`fit_cells` fits the paper's model (`metriclearn.learning.batched_fit.fit_batched`, the fit
`metriclearn-train` makes, from the Euclidean start) to each cell's answer frequencies, one
batched fit per task for all criteria at once. With ``replicates`` > 0 each cell is refitted on
as many participant resamples (`metriclearn.evaluation.bootstrap.resample_participants`: a
participant is drawn with all their answers), in the same batch, and the KL of the Euclidean
I/sqrt(d) and of the learned metric get the replicates' percentile intervals. The bars are the
long table `metriclearn.plots.kl_bars_figure` draws (Tables I/II); the matrices are the learned
metrics the figures show.

`shipped_data` and `shipped_fits` load and fit the shipped datasets (the paper's family per
robot, every cell) once per process: the paper's figures share them. A fit's learned metrics
are the fits to all answers, whatever the replicates beside them in the batch (each problem
of `fit_batched` steps on its own), so the figures that show a learned metric take the tables'
fit.

>>> fits = fit_cells(shipped_data("planar3"), "full", criteria=["naturalness"], tasks=["contraction"])
>>> fits.bars[["bar", "kl"]].round(2).values.tolist()
[['Euclidean', 10.12], ['full', 2.0]]
>>> tuple(fits.matrices["naturalness", "contraction"].shape)
(3, 3)
>>> shipped_fits("kuka")
Traceback (most recent call last):
metriclearn.errors.MetricLearnError: shipped_fits: robot 'kuka'; expected one of planar3, jaco7
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import PreferenceData, PreferenceDataset, load_dataset
from metriclearn.data.format import TASKS
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import CONFIDENCE, resample_participants
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence
from metriclearn.simulation.paper_tables import PAPER_FAMILY

__all__ = ["CellFits", "fit_cells", "shipped_data", "shipped_dataset", "shipped_fits"]


def shipped_dataset(robot: str) -> Path:
    """The folder of the simulated dataset shipped for `robot` (``metriclearn.datasets/<robot>_sim``)."""
    return Path(str(resources.files("metriclearn.datasets") / f"{robot}_sim"))


@functools.cache
def shipped_data(robot: str) -> PreferenceData:
    """The shipped dataset of `robot` (`shipped_dataset`), loaded once per process."""
    return load_dataset(shipped_dataset(robot))


@dataclass(frozen=True)
class CellFits:
    """`matrices[(criterion, task)]` the learned (d, d) metric; `bars` one row per (cell, Euclidean or learned) with
    the columns robot, criterion, task, bar, kl, lower, upper (NaN bounds without replicates)."""

    robot: str
    family: str
    matrices: dict[tuple[str, str], torch.Tensor]
    bars: pd.DataFrame


def _bounds(values: torch.Tensor, confidence: float) -> tuple[float, float]:
    """The percentile interval of the replicates' values (NaN without replicates)."""
    if len(values) == 0:
        return math.nan, math.nan
    tail = (1 - confidence) / 2 * 100
    lower, upper = np.percentile(values.numpy(), [tail, 100 - tail])
    return float(lower), float(upper)


def fit_cells(
    data: PreferenceData,
    family: str,
    criteria: Sequence[str] | None = None,
    tasks: Sequence[str] = TASKS,
    replicates: int = 0,
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> CellFits:
    """Fit `family` to every (criterion, task) of `data` (criteria: all of the dataset's by default)."""
    robot = robots.load(data.robot)
    continuous = robot.continuous.tolist()
    euclidean = torch.eye(robot.dof, dtype=torch.float64) / math.sqrt(robot.dof)
    criteria = list(data.criteria if criteria is None else criteria)
    matrices, rows = {}, []
    for task in tasks:
        cells = [PreferenceDataset(data, criterion, task) for criterion in criteria]
        weights = resample_participants(len(cells[0].participant_ids), range(replicates), seed)
        counts = torch.cat(
            [
                torch.cat([c.tensors["counts"][None], torch.einsum("bp,pnm->bnm", weights, c.participant_counts)])
                for c in cells
            ]
        )  # (criteria * (1 + replicates), n, m)
        probs = counts / counts.sum(-1, keepdim=True)
        start, choices = cells[0].tensors["start"], cells[0].tensors["choices"]
        fit = fit_batched(family, robot.dof, start, choices, probs, continuous=continuous)
        kl_euclidean = kl_divergence(probs, choice_log_probabilities(euclidean, start, choices, continuous)).sum(-1)
        for k, criterion in enumerate(criteria):
            block = slice(k * (1 + replicates), (k + 1) * (1 + replicates))
            matrices[criterion, task] = fit.matrices[block][0]
            for bar, kl in (("Euclidean", kl_euclidean[block]), (family, fit.kl[block])):
                lower, upper = _bounds(kl[1:], confidence)
                rows.append(
                    {
                        "robot": data.robot,
                        "criterion": criterion,
                        "task": task,
                        "bar": bar,
                        "kl": float(kl[0]),
                        "lower": lower,
                        "upper": upper,
                    }
                )
    return CellFits(data.robot, family, matrices, pd.DataFrame(rows))


@functools.cache
def shipped_fits(robot: str, replicates: int = 0, seed: int = 0) -> CellFits:
    """`fit_cells` of every cell of `robot`'s shipped dataset with the paper's family (`PAPER_FAMILY`), once per
    process for each (robot, replicates, seed)."""
    if robot not in PAPER_FAMILY:
        raise MetricLearnError(f"shipped_fits: robot {robot!r}; expected one of {', '.join(PAPER_FAMILY)}")
    return fit_cells(shipped_data(robot), PAPER_FAMILY[robot], replicates=replicates, seed=seed)
