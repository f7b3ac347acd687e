"""Simulated participants: Boltzmann-rational choosers with their own metric and lapses.

A participant answering criterion c on a task-t question picks choice j with probability

    p_j = (1 - lapse) * softmax_j(-beta * ||q_s - q_j||^2_{M_p}) + lapse / m,

where M_p is the population metric of (c, t) perturbed per participant: costs (the diagonal)
jittered log-normally, correlations resampled from a Wishart distribution around the
population's (kept SPD), and M_p scaled to ||M_p||_F = 1 as in the paper's model; the
probabilities are `metriclearn.choice_model.choice_probabilities`.

>>> import torch
>>> metric_from(torch.tensor([1.0, 4.0]), torch.eye(2)).diagonal()
tensor([0.2425, 0.9701], dtype=torch.float64)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd
import torch

from metriclearn.choice_model import choice_probabilities
from metriclearn.correlation import check_correlation
from metriclearn.data.format import choice_count, question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.robots import Robot

__all__ = [
    "metric_from",
    "ParticipantVariation",
    "participant_metrics",
    "Simulation",
    "simulate_responses",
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
    """

    cost_log_sd: float = 0.0
    correlation_df: int | None = None


def participant_metrics(
    costs: torch.Tensor, correlations: torch.Tensor, variation: ParticipantVariation, n: int, generator: torch.Generator
) -> torch.Tensor:
    """n participants' metrics around a population (costs (d,), correlations (d, d)): (n, d, d), each ||.||_F = 1."""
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
    return metric_from(jittered, personal)


@dataclass(frozen=True)
class Simulation:
    """The answers and the metrics that produced them: metrics[(criterion, task)] is (P, d, d)."""

    responses: pd.DataFrame
    participants: tuple[str, ...]
    metrics: dict[tuple[str, str], torch.Tensor]


def simulate_responses(
    robot: Robot,
    questions: pd.DataFrame,
    populations: Mapping[str, Mapping[str, tuple[torch.Tensor, torch.Tensor]]],
    n_participants: int,
    beta: float,
    lapse: float,
    variation: ParticipantVariation,
    seed: int = 0,
) -> Simulation:
    """Every participant answers every question for every criterion.

    Args:
        questions: a questions DataFrame (questions.csv schema), m from its choice columns.
        populations: criterion -> task -> (costs (d,), correlations (d, d)).
        n_participants: participants "p01", "p02", ...
    Returns:
        responses in the responses.csv schema, rows ordered by participant, question, criterion.
    """
    m = choice_count(list(questions.columns), robot.joint_names)
    _, starts, choices = question_tensors(questions, robot.joint_names, m, robot.workspace_dim)
    tasks = questions["task"].tolist()
    generator = torch.Generator().manual_seed(seed)
    width = max(2, len(str(n_participants)))
    people = tuple(f"p{i + 1:0{width}d}" for i in range(n_participants))
    metrics, picks = {}, {}
    for criterion, per_task in populations.items():
        for task in sorted(set(tasks)):
            if task not in per_task:
                raise MetricLearnError(f"no population metric for criterion {criterion!r}, task {task!r}; "
                                       f"populations[{criterion!r}] has {sorted(per_task)}")
            metrics[criterion, task] = participant_metrics(*per_task[task], variation, n_participants, generator)
    for criterion in populations:
        for task in sorted(set(tasks)):
            rows = torch.tensor([i for i, t in enumerate(tasks) if t == task])
            personal = metrics[criterion, task][:, None]  # (P, 1, d, d) against (n, m, d)
            probs = choice_probabilities(personal, starts[rows], choices[rows], robot.continuous, beta, lapse)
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
    return Simulation(responses, people, metrics)
