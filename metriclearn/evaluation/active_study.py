"""Simulated studies under a question design: how many answers reach a planted metric's alignment target.

A study has `participants` simulated people (`draw_participants` around the planted metric, with a
scenario's variation, beta and lapse), who answer in rounds: in round r every participant answers
one question. The designs:

- ``random``: the paper's, the same `questions` random pool rows for everyone, row r in round r;
- ``d_optimal``: the same protocol, its rows chosen by `d_optimal` in stages of `stage` rounds: the
  first stage's at the family prior around the Euclidean metric, each later stage's at the
  scenario model's fit of the answers so far (as a checkpoint fits them), starting from the
  information of the rows already asked (`choose(..., asked=...)`); `stage` >= `questions` is the
  static design, every row chosen once at the prior;
- ``information_gain``: sequential (`metriclearn.design.sequential.SequentialDesign`): before each
  answer the row of largest gain under the current estimate, the estimate refitted (warm-started)
  after every answer from all answers so far; where the scenario is mixed, the estimate is the
  mixture's (`metriclearn.design.mixture_sequential.MixtureSequentialDesign`, the mixture refitted
  every round, each participant's question scored under their own responsibility).

Every `every` rounds the study is fitted with the scenario's model: the paper's model (one metric
of `family`, the per-answer likelihood over the answered rows) or the mixture (`fit_mixture`,
components [family, euclidean], warm-started from the study's last mixture fit as one more start, as the
mixture design's refit is) whose free component is scored. The score is the alignment with
the planted metric (`metriclearn.evaluation.recovery_scores.alignment`). `answers_to_target` reads the
first checkpoint at or above the target; a study that never gets there is censored at the budget
(recorded as NaN). `answers_to_sustained_target` reads instead the first checkpoint from which every later one is
at or above the target too (NaN where the last is below): a fit that crosses the target once and falls back
does not count there. The sequential design's time per question (update and choice) is kept.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.design.pool import draw_pool
>>> pool = draw_pool(robots.load("planar3"), n_contraction=6, n_expansion=0, seed=0)
>>> planted = torch.diag(torch.tensor([1.0, 2.0, 1.0], dtype=torch.float64))
>>> scenario = Scenario("control", beta=2.0, lapse=0.0, variation=ParticipantVariation(), mixture=False)
>>> trace = run_study(pool, planted, scenario, "random", StudyShape(participants=3, questions=4), "diagonal", seed=0)
>>> trace.answers.tolist(), bool(trace.alignment.min() > 0.5)
([3, 6, 9, 12], True)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.mixture_sequential import MixtureSequentialDesign
from metriclearn.design.pool import Pool
from metriclearn.design.posterior import FixedSamples
from metriclearn.design.selection import choose
from metriclearn.design.sequential import SequentialDesign
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.learning.mixture.mixture_fit import fit_mixture
from metriclearn.learning.mixture.mixture_result import MixtureFit
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.simulation.simulate import ParticipantVariation, draw_participants

__all__ = ["Scenario", "StudyShape", "StudyTrace", "answers_to_sustained_target", "answers_to_target", "run_study"]


@dataclass(frozen=True)
class Scenario:
    """How answers are simulated (beta, lapse, participant `variation`) and whether the mixture fits them."""

    name: str
    beta: float
    lapse: float
    variation: ParticipantVariation
    mixture: bool


@dataclass(frozen=True)
class StudyShape:
    """participants x questions answers; a fit every `every` rounds; mixture `restarts`; design `options`;
    d_optimal's `stage`: the rounds chosen at one estimate (`questions` or more: all at the family prior);
    `mixture_design`: whether sequential information_gain's estimate is the mixture's where the scenario is mixed
    (False: one metric); `component_gain`: whether that mixture design scores I(Y; M, z), the component a
    participant answers by included (`MixtureSequentialDesign(component=True)`)."""

    participants: int
    questions: int
    every: int = 1
    restarts: int = 1
    options: DesignOptions = DesignOptions()
    stage: int = 1
    mixture_design: bool = True
    component_gain: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.stage, bool) or not isinstance(self.stage, int) or self.stage < 1:
            raise MetricLearnError(
                f"stage={self.stage!r} rounds; expected an integer >= 1 (d_optimal's rounds per fit)"
            )


@dataclass(frozen=True)
class StudyTrace:
    """answers (C,) at each checkpoint, the fit's alignment (C,) there, seconds per sequential question (A,: the
    choice and the estimate's update), the pool row of every answer (A,), in the order asked (None: not recorded),
    the seconds of each of the mixture design's refits (R,), which a survey runs off the request path, and the
    process's CPU seconds per sequential question (A,), which a loaded machine moves less than the wall time."""

    answers: np.ndarray
    alignment: np.ndarray
    selection_seconds: np.ndarray
    rows: np.ndarray | None = None
    refit_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    selection_cpu_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))


class _Study:
    """The answers so far: counts (P, N, m) per participant and pool row; the last fit, kept until an answer comes
    (a d_optimal stage and the checkpoint before it fit the same answers)."""

    def __init__(self, pool: Pool, planted: torch.Tensor, scenario: Scenario, participants: int, seed: int):
        self.pool, self.scenario = pool, scenario
        self.generator = torch.Generator().manual_seed(seed)
        costs = planted.diagonal()
        correlations = planted / (costs[:, None] * costs[None, :]).sqrt()
        correlations.fill_diagonal_(1.0)
        self.metrics = draw_participants(costs, correlations, scenario.variation, participants, self.generator).metrics
        _, self.start, self.choices = pool.tensors()
        self.continuous = pool.robot.continuous.tolist()
        self.counts = torch.zeros(participants, len(pool), pool.m, dtype=torch.float64)
        self._fit: tuple[tuple[str, int], torch.Tensor] | None = None
        self._mixture: MixtureFit | None = None  # the last mixture fit, the next one's warm start

    def answer(self, person: int, row: int) -> int:
        """Simulate participant `person`'s answer to pool row `row` and record it."""
        probs = choice_probabilities(
            self.metrics[person],
            self.start[row],
            self.choices[row],
            self.continuous,
            self.scenario.beta,
            self.scenario.lapse,
        )
        choice = int(torch.multinomial(probs, 1, generator=self.generator))
        self.counts[person, row, choice] += 1.0
        self._fit = None
        return choice

    def fitted(self, family: str, restarts: int) -> torch.Tensor:
        """The scenario model's estimate of the planted metric from the answers so far: (d, d)."""
        if self._fit is None or self._fit[0] != (family, restarts):
            self._fit = (family, restarts), self._estimate(family, restarts)
        return self._fit[1]

    def adopt(self, family: str, restarts: int, design: MixtureSequentialDesign) -> None:
        """Keep the mixture design's last fit as the scenario's fit when it is of the answers so far (the same
        `fit_mixture` call on the same answers: the design refits at the end of a round, the checkpoint fits then)."""
        if design.fit is not None and torch.equal(design.fitted_counts, self.counts):
            self._fit = (family, restarts), design.fit.components[0].unit_matrix
            self._mixture = design.fit

    def _estimate(self, family: str, restarts: int) -> torch.Tensor:
        asked = self.counts.sum((0, 2)) > 0
        start, choices = self.start[asked], self.choices[asked]
        if self.scenario.mixture:
            counts = self.counts[:, asked]
            ids = tuple(f"p{p:02d}" for p in range(len(counts)))
            data = MixtureData(
                start, choices, counts, torch.ones(len(counts), dtype=torch.float64), ids, tuple(self.continuous)
            )
            self._mixture = fit_mixture(data, [family, "euclidean"], restarts=restarts, initial=self._mixture)
            return self._mixture.components[0].unit_matrix
        total = self.counts[:, asked].sum(0)
        answers = total.sum(-1)
        fit = fit_batched(
            family,
            self.start.shape[-1],
            start,
            choices,
            (total / answers[:, None])[None],
            answers[None],
            self.continuous,
        )
        return fit.matrices[0]


def _d_optimal_stage(study: _Study, rows: list[int], shape: StudyShape, family: str) -> list[int]:
    """`rows` and the next stage's: d_optimal's at the family prior (the first stage) or at the scenario model's fit
    of the answers so far, starting from the information of the rows asked already."""
    prior, asked = family, None
    if rows:
        center = study.fitted(family, shape.restarts)
        prior = {task: FixedSamples(center, center[None]) for task in study.pool.tasks}
        ones = torch.ones(len(rows), dtype=torch.float64)
        asked = torch.zeros(len(study.pool), dtype=torch.float64).index_add_(0, torch.tensor(rows), ones)
    count = min(shape.stage, shape.questions - len(rows))
    return rows + choose(study.pool, "d_optimal", count, prior, options=shape.options, asked=asked)


class _Everyone:
    """A `SequentialDesign` behind `MixtureSequentialDesign`'s calls: one estimate for every participant."""

    def __init__(self, design: SequentialDesign):
        self.design = design

    def next_question(self, person: int, task: str, generator: torch.Generator) -> int:
        return self.design.next_question(task, generator)

    def add(self, person: int, row: int, choice: int) -> None:
        self.design.add(row, choice)

    def update(self) -> None:
        self.design.update()


def _sequential(pool: Pool, scenario: Scenario, shape: StudyShape, family: str) -> _Everyone | MixtureSequentialDesign:
    """The sequential design of the scenario's model: under the mixture, refitted every round, where it is mixed."""
    if scenario.mixture and shape.mixture_design:
        return MixtureSequentialDesign(
            pool,
            shape.participants,
            family,
            shape.options,
            refit_every=shape.participants,
            restarts=shape.restarts,
            component=shape.component_gain,
        )
    return _Everyone(SequentialDesign(pool, family, shape.options))


def _clock() -> np.ndarray:
    """[wall-clock, this process's CPU] seconds."""
    return np.array([time.perf_counter(), time.process_time()])


def run_study(
    pool: Pool, planted: torch.Tensor, scenario: Scenario, criterion: str, shape: StudyShape, family: str, seed: int
) -> StudyTrace:
    """One simulated study of `criterion` (random, d_optimal or sequential information_gain) on one task's pool."""
    study = _Study(pool, planted, scenario, shape.participants, seed)
    sequential = _sequential(pool, scenario, shape, family) if criterion == "information_gain" else None
    rows = choose(pool, "random", shape.questions, seed=seed) if criterion == "random" else []
    task = pool.tasks[0]
    answers, scores, seconds, asked, refits = [], [], [], [], []
    for round_ in range(shape.questions):
        if criterion == "d_optimal" and round_ == len(rows):
            rows = _d_optimal_stage(study, rows, shape, family)
        for person in range(shape.participants):
            if sequential is None:
                study.answer(person, rows[round_])
                asked.append(rows[round_])
                continue
            begin = _clock()
            row = sequential.next_question(person, task, study.generator)
            seconds.append(_clock() - begin)
            sequential.add(person, row, study.answer(person, row))
            asked.append(row)
            if isinstance(sequential, MixtureSequentialDesign) and sequential.refit_due:
                begin = _clock()
                sequential.refit()
                refits.append((_clock() - begin)[0])
                study.adopt(family, shape.restarts, sequential)
            begin = _clock()
            sequential.update()
            seconds[-1] += _clock() - begin
        if (round_ + 1) % shape.every == 0 or round_ + 1 == shape.questions:
            answers.append((round_ + 1) * shape.participants)
            scores.append(float(alignment(planted, study.fitted(family, shape.restarts)[None])[0]))
    seconds = np.array(seconds).reshape(-1, 2)
    return StudyTrace(
        np.array(answers), np.array(scores), seconds[:, 0], np.array(asked), np.array(refits), seconds[:, 1]
    )


def answers_to_target(trace: StudyTrace, target: float) -> float:
    """The answers at the first checkpoint whose alignment is >= target; NaN where none is (censored)."""
    reached = np.nonzero(trace.alignment >= target)[0]
    return float(trace.answers[reached[0]]) if len(reached) else float("nan")


def answers_to_sustained_target(trace: StudyTrace, target: float) -> float:
    """The answers at the first checkpoint from which the alignment stays >= target through the last checkpoint;
    NaN where the last is below (censored)."""
    below = np.nonzero(trace.alignment < target)[0]
    first = int(below[-1]) + 1 if len(below) else 0
    return float(trace.answers[first]) if first < len(trace.answers) else float("nan")
