"""Shared by the mixture tests: small constructed studies of participants in groups, answers drawn from the
choice model with a seeded generator."""

from __future__ import annotations

import torch

from metriclearn.learning import MixtureData
from metriclearn.model.choice_model import choice_probabilities

from checks import gen

__all__ = ["PLANTED_2D", "euclidean_metric", "mixture_study"]


def mixture_study(
    groups: list[tuple[torch.Tensor, int]], questions: int, m: int, seed: int, answers: int = 1, lapse: float = 0.0
) -> MixtureData:
    """Participants in groups (M_g with its scale, how many), each answering every question `answers` times,
    drawn from the choice model (with `lapse`) with a seeded generator; random questions, no continuous joint."""
    g = gen(seed)
    d = groups[0][0].shape[0]
    start = 2 * torch.rand(questions, d, generator=g, dtype=torch.float64) - 1
    choices = start[:, None] + torch.randn(questions, m, d, generator=g, dtype=torch.float64)
    counts = []
    for matrix, size in groups:
        sigma = choice_probabilities(matrix, start, choices, lapse=lapse)
        for _ in range(size):
            drawn = torch.multinomial(sigma, answers, replacement=True, generator=g)
            counts.append(
                torch.zeros(questions, m, dtype=torch.float64).scatter_add_(
                    1, drawn, torch.ones_like(drawn, dtype=torch.float64)
                )
            )
    p = len(counts)
    return MixtureData(
        start,
        choices,
        torch.stack(counts),
        torch.ones(p, dtype=torch.float64),
        tuple(f"p{i:02d}" for i in range(p)),
        (False,) * d,
    )


def euclidean_metric(beta: float, d: int) -> torch.Tensor:
    return beta * torch.eye(d, dtype=torch.float64) / d**0.5


PLANTED_2D = torch.tensor([[3.0, 1.2], [1.2, 1.0]], dtype=torch.float64)
