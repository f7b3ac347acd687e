"""`calibrate`: per (criterion, task) simulation settings whose expected KLs match target tables.

The paper reports, per criterion and task, two numbers of its human data (`paper_tables.PAPER_KL`):
the KL of the Euclidean metric I/sqrt(d) and that of the learned Frobenius-normalised metric,
each summed over the task's questions. In a simulated study both depend mostly on two things:

- how decisive the participants are (`beta`): sharper answers raise both KLs, the learned one
  more, since a unit-norm metric cannot be arbitrarily sharp;
- how many of them judge by the Euclidean metric rather than by the population metric
  (`ParticipantVariation.euclidean_share`): the Euclidean KL falls, and the learned KL rises, as
  no single metric explains the mixture.

For every cell, each point of a grid of (beta, euclidean_share) is simulated `studies` times
with the given participants, lapse and other variation on the dataset's own questions; all
studies of a task are fitted in one `fit_batched` call. The expected KLs are the means over the
studies, and a cell gets the grid point minimising

    (log E/E*)^2 + (log L/L*)^2 + PRIOR_WEIGHT ((log beta)^2 + share^2)

against its targets (E*, L*): of settings that match about equally well (the expected KLs
carry a few per cent of simulation noise), the one nearest the paper's own model (beta = 1,
every participant judging by the population metric). Deterministic for a seed.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.questions.generator import generate
>>> robot = robots.load("planar3")
>>> questions = generate(robot, 3, 0, m=4, seed=1, progress=False)
>>> population = {"closeness": {"contraction": (torch.ones(3, dtype=torch.float64), torch.eye(3, dtype=torch.float64))}}
>>> cells = calibrate(robot, questions, population, {"closeness": {"contraction": (1.0, 0.5)}},
...                   betas=(1.0, 2.0), shares=(0.0,), participants=10, studies=2, progress=False)
>>> cells["closeness", "contraction"].beta in (1.0, 2.0)
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn.data.format import choice_count, question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_probabilities, kl_divergence
from metriclearn.robots import Robot
from metriclearn.simulation.simulate import ParticipantVariation, answer_frequencies, study_choices

__all__ = ["BETAS", "SHARES", "PRIOR_WEIGHT", "CellCalibration", "calibrate", "euclidean_kl", "within"]

#: The default grid: rationality from 0.25 to 6, Euclidean-minded share from none to 90%.
BETAS = (0.25, 0.35, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)
SHARES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: Weight of the preference for the paper's own model: (log 6)^2 costs as much as a 13% miss in one KL.
PRIOR_WEIGHT = 0.005


@dataclass(frozen=True)
class CellCalibration:
    """One cell's chosen settings, its targets and the expected KLs there (mean and standard
    error over the simulated studies)."""

    beta: float
    euclidean_share: float
    target_euclidean: float
    target_learned: float
    euclidean: float
    learned: float
    euclidean_se: float
    learned_se: float

    def record(self) -> dict[str, float]:
        """A YAML-ready record."""
        return {k: float(v) for k, v in self.__dict__.items()}


def euclidean_kl(probs: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous) -> torch.Tensor:
    """Summed KL of the paper's Euclidean model (I/sqrt(d), beta 1): probs (..., n, m) -> (...)."""
    d = start.shape[-1]
    model = choice_probabilities(torch.eye(d, dtype=torch.float64) / d**0.5, start, choices, continuous)
    return kl_divergence(probs, model.log()).sum(-1)


def within(value: float, target: float, tolerance: float) -> bool:
    """|value / target - 1| <= tolerance."""
    return abs(value / target - 1.0) <= tolerance


def calibrate(
    robot: Robot,
    questions: pd.DataFrame,
    populations: Mapping[str, Mapping[str, tuple[torch.Tensor, torch.Tensor]]],
    targets: Mapping[str, Mapping[str, tuple[float, float]]],
    *,
    family: str = "full",
    participants: int = 23,
    lapse: float = 0.05,
    variation: ParticipantVariation = ParticipantVariation(),
    betas: Sequence[float] = BETAS,
    shares: Sequence[float] = SHARES,
    studies: int = 16,
    seed: int = 0,
    progress: bool = True,
) -> dict[tuple[str, str], CellCalibration]:
    """(criterion, task) -> the grid point whose expected (Euclidean, learned) KL is nearest its targets.

    Args:
        questions: the questions.csv table the studies answer; every task of `targets` must have questions.
        populations: criterion -> task -> (costs (d,), correlations (d, d)), as `simulate_responses` takes.
        targets: criterion -> task -> (Euclidean KL, learned KL), e.g. `paper_tables.PAPER_KL[robot]`.
        family: the learned metric's family (Frobenius-normalised, as in the paper).
        variation: the participants' cost and correlation variation; its euclidean_share is the grid's.
    """
    _check_grid(betas, shares, studies, participants)
    m = choice_count(list(questions.columns), robot.joint_names)
    _, starts, choices = question_tensors(questions, robot.joint_names, m, robot.workspace_dim)
    tasks = questions["task"].tolist()
    generator = torch.Generator().manual_seed(seed)
    grid = [(b, s) for b in betas for s in shares]
    prior = torch.tensor([math.log(b) ** 2 + s**2 for b, s in grid], dtype=torch.float64)
    simulated = _Studies(variation, robot.continuous, participants, studies, lapse)
    by_task = _criteria_by_task(targets)
    bar = tqdm(total=len(grid) * sum(map(len, by_task.values())), disable=not progress, desc="calibrate", unit="point")
    cells: dict[tuple[str, str], CellCalibration] = {}
    for task, criteria in by_task.items():
        rows = torch.tensor([i for i, t in enumerate(tasks) if t == task], dtype=torch.long)
        if len(rows) == 0:
            raise MetricLearnError(f"calibration targets name task {task!r} but the questions have none of it")
        start, choice = starts[rows], choices[rows]
        frequencies = []
        for criterion in criteria:
            if criterion not in populations or task not in populations[criterion]:
                raise MetricLearnError(f"no population metric for criterion {criterion!r}, task {task!r} to calibrate")
            for beta, share in grid:
                frequencies.append(
                    simulated.frequencies(populations[criterion][task], beta, share, start, choice, generator)
                )
                bar.update()
        probs = torch.cat(frequencies)  # (criteria * grid * studies, n, m)
        learned = fit_batched(family, robot.dof, start, choice, probs, continuous=robot.continuous.tolist()).kl
        shape = (len(criteria), len(grid), studies)
        learned = learned.reshape(shape)
        euclid = euclidean_kl(probs, start, choice, robot.continuous).reshape(shape)
        for k, criterion in enumerate(criteria):
            cells[criterion, task] = _nearest_point(grid, prior, targets[criterion][task], euclid[k], learned[k])
    bar.close()
    return cells


def _check_grid(betas: Sequence[float], shares: Sequence[float], studies: int, participants: int) -> None:
    if not (betas and shares and all(b > 0 for b in betas) and all(0 <= s <= 1 for s in shares)):
        raise MetricLearnError(
            f"calibration grid betas={list(betas)}, shares={list(shares)}; expected positive "
            "betas and shares in [0, 1], at least one of each"
        )
    if studies < 1 or participants < 1:
        raise MetricLearnError(f"studies={studies}, participants={participants}; expected at least 1 of each")


def _criteria_by_task(targets: Mapping[str, Mapping[str, tuple[float, float]]]) -> dict[str, list[str]]:
    """task -> the criteria with targets for it, in the targets' order."""
    by_task: dict[str, list[str]] = {}
    for criterion, per_task in targets.items():
        for task in per_task:
            by_task.setdefault(task, []).append(criterion)
    return by_task


@dataclass(frozen=True)
class _Studies:
    """How a grid point is simulated: `studies` studies of `participants` participants with
    `lapse`, judging with `variation` (its Euclidean-minded share the point's)."""

    variation: ParticipantVariation
    continuous: torch.Tensor
    participants: int
    studies: int
    lapse: float

    def frequencies(
        self,
        population: tuple[torch.Tensor, torch.Tensor],
        beta: float,
        share: float,
        start: torch.Tensor,
        choices: torch.Tensor,
        generator: torch.Generator,
    ) -> torch.Tensor:
        """The studies' answer frequencies (studies, n, m) on questions start (n, d), choices (n, m, d)."""
        picks = study_choices(
            *population,
            replace(self.variation, euclidean_share=share),
            start,
            choices,
            self.continuous,
            self.participants,
            self.studies,
            beta,
            self.lapse,
            generator,
        )
        return answer_frequencies(picks, choices.shape[-2])


def _nearest_point(
    grid: list[tuple[float, float]],
    prior: torch.Tensor,
    target: tuple[float, float],
    euclid: torch.Tensor,
    learned: torch.Tensor,
) -> CellCalibration:
    """The grid point whose mean KLs (euclid, learned: (points, studies)) come nearest `target`,
    the prior breaking near-ties toward the paper's model; standard errors over the studies."""
    target_e, target_l = target
    studies = euclid.shape[-1]
    e, learned_mean = euclid.mean(-1), learned.mean(-1)
    miss = (e / target_e).log() ** 2 + (learned_mean / target_l).log() ** 2 + PRIOR_WEIGHT * prior
    best = int(miss.argmin())

    def se(x: torch.Tensor) -> float:
        return float(x[best].std() / math.sqrt(studies)) if studies > 1 else float("nan")

    return CellCalibration(
        grid[best][0],
        grid[best][1],
        float(target_e),
        float(target_l),
        float(e[best]),
        float(learned_mean[best]),
        se(euclid),
        se(learned),
    )
