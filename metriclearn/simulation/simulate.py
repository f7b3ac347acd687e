"""Simulated participants: Boltzmann-rational choosers with their own metric and lapses.

A participant answering criterion c on a task-t question picks choice j with probability

    p_j = (1 - lapse) * softmax_j(-beta * ||q_s - q_j||^2_{M_p}) + lapse / m,

where M_p is the population metric of (c, t) perturbed per participant: costs (the diagonal)
jittered log-normally, correlations resampled from a Wishart distribution around the
population's (kept SPD), and M_p scaled to ||M_p||_F = 1 as in the paper's model; a share of
participants (`ParticipantVariation.euclidean_share`, chosen anew per criterion and task) judge
by the Euclidean metric I/sqrt(d) instead. beta and the variation may differ per criterion and
task (the calibrated datasets, `metriclearn.simulation.calibration`). The probabilities are
`metriclearn.model.choice_model.choice_probabilities`.

>>> import torch
>>> metric_from(torch.tensor([1.0, 4.0]), torch.eye(2)).diagonal()
tensor([0.2425, 0.9701], dtype=torch.float64)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd
import torch

from metriclearn.data.format import choice_count, question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.robots import Robot
from metriclearn.simulation.correlation import check_correlation

__all__ = [
    "answer_frequencies",
    "check_settings",
    "draw_participants",
    "metric_from",
    "ParticipantVariation",
    "Participants",
    "participant_metrics",
    "Simulation",
    "simulate_responses",
    "study_choices",
    "per_cell",
]


def metric_from(costs: torch.Tensor, correlations: torch.Tensor) -> torch.Tensor:
    """M_ij = sqrt(c_i c_j) C_ij, scaled to unit Frobenius norm: costs (..., d), C (..., d, d) -> (..., d, d)."""
    costs = torch.as_tensor(costs, dtype=torch.float64)
    correlations = torch.as_tensor(correlations, dtype=torch.float64)
    if not (costs > 0).all():
        raise MetricLearnError(f"joint costs must be positive, got {costs.tolist()}")
    root = costs.sqrt()
    metric = root[..., :, None] * correlations * root[..., None, :]
    metric = (metric + metric.transpose(-1, -2)) / 2  # exactly symmetric despite rounding
    return metric / torch.linalg.matrix_norm(metric)[..., None, None]


@dataclass(frozen=True)
class ParticipantVariation:
    """How one participant's metric differs from the population's.

    cost_log_sd: standard deviation of log(cost) around the population's log cost.
    correlation_df: Wishart degrees of freedom for the correlations (larger: closer to the
        population; must be >= d), or None to give everyone the population correlations.
    euclidean_share: the share of participants, round(share * n) of a study's n chosen at random, who
        judge by the Euclidean metric I/sqrt(d) rather than by their own (people differ in what
        they look at: some judge by how far each joint turns).
    """

    cost_log_sd: float = 0.0
    correlation_df: int | None = None
    euclidean_share: float = 0.0


@dataclass(frozen=True)
class Participants:
    """Drawn participants: metrics (n, d, d), each ||.||_F = 1, and euclidean (n,) bool, who judge by I/sqrt(d)."""

    metrics: torch.Tensor
    euclidean: torch.Tensor


def draw_participants(
    costs: torch.Tensor,
    correlations: torch.Tensor,
    variation: ParticipantVariation,
    n: int,
    generator: torch.Generator,
    studies: int = 1,
) -> Participants:
    """n participants around a population (costs (d,), correlations (d, d)) and who of them is Euclidean-minded.

    The n participants are `studies` consecutive studies of n // studies people, each with its own
    round(euclidean_share * n // studies) Euclidean-minded participants.
    """
    if not 0.0 <= variation.euclidean_share <= 1.0:
        raise MetricLearnError(f"euclidean_share={variation.euclidean_share!r}; expected a probability in [0, 1]")
    costs = torch.as_tensor(costs, dtype=torch.float64)
    correlations = torch.as_tensor(correlations, dtype=torch.float64)
    check_correlation(correlations)
    d = costs.shape[-1]
    log_noise = torch.randn(n, d, generator=generator, dtype=torch.float64) * variation.cost_log_sd
    jittered = costs * log_noise.exp()
    if variation.correlation_df is None:
        personal = correlations.expand(n, d, d)
    else:
        df = variation.correlation_df
        if df < d:
            raise MetricLearnError(f"correlation_df={df}; expected at least d={d} so every sample is positive definite")
        # W = X^T X / df with rows of X ~ N(0, C): E[W] = C; rescaled to a correlation matrix.
        x = torch.randn(n, df, d, generator=generator, dtype=torch.float64) @ torch.linalg.cholesky(correlations).T
        w = x.transpose(-1, -2) @ x / df
        scale = w.diagonal(dim1=-2, dim2=-1).rsqrt()
        personal = w * scale[..., :, None] * scale[..., None, :]
    metrics = metric_from(jittered, personal)
    euclidean = torch.zeros(n, dtype=torch.bool)
    if variation.euclidean_share > 0:  # no draw otherwise: data simulated without a share regenerate unchanged
        if studies < 1 or n % studies:
            raise MetricLearnError(f"{n} participants do not split into studies={studies} equal studies")
        size = n // studies
        # a fixed count per study, not one coin per person: a study of 23 would otherwise swing by +-2.4 people
        ranks = torch.rand(studies, size, generator=generator, dtype=torch.float64).argsort(-1).argsort(-1)
        euclidean = (ranks < round(variation.euclidean_share * size)).reshape(n)
        metrics = torch.where(euclidean[:, None, None], torch.eye(d, dtype=torch.float64) / d**0.5, metrics)
    return Participants(metrics, euclidean)


def participant_metrics(
    costs: torch.Tensor,
    correlations: torch.Tensor,
    variation: ParticipantVariation,
    n: int,
    generator: torch.Generator,
    studies: int = 1,
) -> torch.Tensor:
    """The metrics (n, d, d) of `draw_participants`, each ||.||_F = 1."""
    return draw_participants(costs, correlations, variation, n, generator, studies).metrics


def study_choices(
    costs: torch.Tensor,
    correlations: torch.Tensor,
    variation: ParticipantVariation,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous,
    participants: int,
    studies: int,
    beta: float,
    lapse: float,
    generator: torch.Generator,
) -> torch.Tensor:
    """The choices (studies, participants, n) int64 each participant of `studies` studies of `participants` new people
    picked, answering the questions start (n, d), choices (n, m, d); each study has its own Euclidean-minded count
    (`participant_metrics`); `answer_frequencies` of them are the studies' frequencies (studies, n, m)."""
    metrics = participant_metrics(costs, correlations, variation, participants * studies, generator, studies=studies)
    probs = choice_probabilities(metrics[:, None], start, choices, continuous, beta, lapse)  # (S P, n, m)
    m = choices.shape[-2]
    return torch.multinomial(probs.reshape(-1, m), 1, generator=generator).reshape(studies, participants, -1)


def answer_frequencies(picks: torch.Tensor, m: int) -> torch.Tensor:
    """The answer frequencies (studies, n, m) of the choices picks (studies, participants, n) among m."""
    return torch.nn.functional.one_hot(picks, m).sum(1).to(torch.float64) / picks.shape[1]


def per_cell(value, criterion: str, task: str, name: str):
    """A setting that is one value for every (criterion, task) or a mapping criterion -> task -> value."""
    if not isinstance(value, Mapping):
        return value
    try:
        return value[criterion][task]
    except (KeyError, TypeError):
        raise MetricLearnError(
            f"{name} has no value for criterion {criterion!r}, task {task!r}; expected one value "
            f"or a mapping criterion -> task -> value covering every cell"
        ) from None


def check_settings(n_participants: int, beta, lapse: float) -> None:
    """The simulation's settings, or MetricLearnError naming the one out of range (NaN included)."""
    if isinstance(n_participants, bool) or not isinstance(n_participants, int) or n_participants < 1:
        raise MetricLearnError(f"participants={n_participants!r}; expected an integer >= 1")
    betas = [v for per_task in beta.values() for v in per_task.values()] if isinstance(beta, Mapping) else [beta]
    for value in betas:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise MetricLearnError(f"beta={value!r}; expected a finite rationality > 0 (1 is the paper's model)")
    if isinstance(lapse, bool) or not isinstance(lapse, (int, float)) or not 0 <= lapse <= 1:
        raise MetricLearnError(f"lapse={lapse!r}; expected a probability of a random answer in [0, 1]")


@dataclass(frozen=True)
class Simulation:
    """The answers and who produced them: metrics[(criterion, task)] is (P, d, d), euclidean_minded[(criterion, task)]
    the ids (in `participants` order) of those who judged that cell by the Euclidean metric I/sqrt(d)."""

    responses: pd.DataFrame
    participants: tuple[str, ...]
    metrics: dict[tuple[str, str], torch.Tensor]
    euclidean_minded: dict[tuple[str, str], tuple[str, ...]]

    def euclidean_minded_record(self) -> dict[str, dict[str, list[str]]]:
        """criterion -> task -> the Euclidean-minded ids, as metadata.yaml's ``ground_truth.euclidean_minded``
        records them (`metriclearn.data.simulated_groups`)."""
        record: dict[str, dict[str, list[str]]] = {}
        for (criterion, task), ids in self.euclidean_minded.items():
            record.setdefault(criterion, {})[task] = list(ids)
        return record


def simulate_responses(
    robot: Robot,
    questions: pd.DataFrame,
    populations: Mapping[str, Mapping[str, tuple[torch.Tensor, torch.Tensor]]],
    n_participants: int,
    beta: float | Mapping[str, Mapping[str, float]],
    lapse: float,
    variation: ParticipantVariation | Mapping[str, Mapping[str, ParticipantVariation]],
    seed: int = 0,
) -> Simulation:
    """Every participant answers every question for every criterion.

    Args:
        questions: a questions DataFrame (questions.csv schema), m from its choice columns.
        populations: criterion -> task -> (costs (d,), correlations (d, d)).
        n_participants: participants "p01", "p02", ...
        beta, variation: one for every (criterion, task), or a mapping criterion -> task -> value.
    Returns:
        responses in the responses.csv schema, rows ordered by participant, question, criterion.
    """
    check_settings(n_participants, beta, lapse)
    m = choice_count(list(questions.columns), robot.joint_names)
    _, starts, choices = question_tensors(questions, robot.joint_names, m, robot.workspace_dim)
    tasks = questions["task"].tolist()
    generator = torch.Generator().manual_seed(seed)
    width = max(2, len(str(n_participants)))
    people = tuple(f"p{i + 1:0{width}d}" for i in range(n_participants))
    metrics, euclidean_minded, picks = {}, {}, {}
    for criterion, per_task in populations.items():
        for task in sorted(set(tasks)):
            if task not in per_task:
                raise MetricLearnError(
                    f"no population metric for criterion {criterion!r}, task {task!r}; "
                    f"populations[{criterion!r}] has {sorted(per_task)}"
                )
            drawn = draw_participants(
                *per_task[task], per_cell(variation, criterion, task, "variation"), n_participants, generator
            )
            metrics[criterion, task] = drawn.metrics
            euclidean_minded[criterion, task] = tuple(p for p, e in zip(people, drawn.euclidean.tolist()) if e)
    for criterion in populations:
        for task in sorted(set(tasks)):
            rows = torch.tensor([i for i, t in enumerate(tasks) if t == task])
            personal = metrics[criterion, task][:, None]  # (P, 1, d, d) against (n, m, d)
            rationality = per_cell(beta, criterion, task, "beta")
            probs = choice_probabilities(personal, starts[rows], choices[rows], robot.continuous, rationality, lapse)
            drawn = torch.multinomial(probs.reshape(-1, m), 1, generator=generator).reshape(n_participants, len(rows))
            for k, row in enumerate(rows.tolist()):
                picks[criterion, row] = drawn[:, k]
    ids = questions["question_id"].tolist()
    records = [
        (person, ids[row], criterion, int(picks[criterion, row][p]))
        for p, person in enumerate(people)
        for row in range(len(ids))
        for criterion in populations
    ]
    responses = pd.DataFrame(records, columns=["participant_id", "question_id", "criterion", "choice"])
    return Simulation(responses, people, metrics, euclidean_minded)
