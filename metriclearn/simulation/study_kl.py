"""A simulated study's KL table, and whether it lies within a tolerance of the paper's Tables I/II.

`kl_table` scores the paper's Euclidean model, the paper's learned metric and the simulation's own
answer model on every (criterion, task) of a dataset; `answers_within` and `euclidean_within` compare
a study with `metriclearn.simulation.paper_tables.PAPER_KL`, as the calibrated build
(`metriclearn.simulation.dataset_build.make_dataset`) chooses its answer seed.
"""

from __future__ import annotations

import torch

from metriclearn import robots
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import kl_divergence
from metriclearn.simulation import ground_truth
from metriclearn.simulation.calibration import euclidean_kl, within
from metriclearn.simulation.expected_answers import expected_answer_probabilities
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL
from metriclearn.simulation.simulate import per_cell

__all__ = ["KLTable", "answers_within", "euclidean_within", "kl_table"]

#: (criterion, task) -> (Euclidean KL, learned KL, truth KL), each summed over the task's questions.
KLTable = dict[tuple[str, str], tuple[float, float, float]]


def kl_table(data: PreferenceData, robot: robots.Robot, beta, lapse: float, variation) -> KLTable:
    """Per (criterion, task), KL(answer frequencies || model) summed over the questions: the paper's
    Euclidean model (I/sqrt(d), beta = 1, no lapse), the learned metric of the paper's model
    (Frobenius-normalised, `PAPER_FAMILY`, fitted by `fit_batched`) and the truth: the simulation's own
    answer model (`expected_answer_probabilities`: the Euclidean-minded and own-metric groups in the
    cell's share, its beta and lapse, the participants' variation averaged)."""
    populations = ground_truth.populations(data.robot)
    table = {}
    for task in TASKS:
        batches = {c: PreferenceDataset(data, c, task).batch() for c in data.criteria}
        first = next(iter(batches.values()))
        probs = torch.stack([b["probs"] for b in batches.values()])
        learned = fit_batched(
            PAPER_FAMILY[data.robot],
            data.dof,
            first["start"],
            first["choices"],
            probs,
            continuous=robot.continuous.tolist(),
        ).kl
        for k, (criterion, batch) in enumerate(batches.items()):
            truth = expected_answer_probabilities(
                *populations[criterion][task],
                batch["start"],
                batch["choices"],
                robot.continuous,
                per_cell(beta, criterion, task, "beta"),
                lapse,
                per_cell(variation, criterion, task, "variation"),
            )
            table[criterion, task] = (
                euclidean_kl(batch["probs"], batch["start"], batch["choices"], robot.continuous).item(),
                learned[k].item(),
                kl_divergence(batch["probs"], truth.log()).sum().item(),
            )
    return table


def answers_within(table: KLTable, robot_name: str, tolerance: float) -> bool:
    paper = PAPER_KL[robot_name]
    return all(
        within(e, paper[c][t][0], tolerance) and within(learned, paper[c][t][1], tolerance)
        for (c, t), (e, learned, _) in table.items()
    )


def euclidean_within(data: PreferenceData, robot: robots.Robot, tolerance: float) -> bool:
    """Whether every cell's Euclidean KL (as `kl_table` computes it) is within `tolerance` of the paper's: a study
    that misses there misses `answers_within` too, without the fits of its learned KLs."""
    paper = PAPER_KL[data.robot]
    for criterion in data.criteria:
        for task in TASKS:
            batch = PreferenceDataset(data, criterion, task).batch()
            euclidean = euclidean_kl(batch["probs"], batch["start"], batch["choices"], robot.continuous).item()
            if not within(euclidean, paper[criterion][task][0], tolerance):
                return False
    return True
