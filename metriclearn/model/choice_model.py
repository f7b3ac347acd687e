"""The paper's choice model: wrapped squared M-distances, choice probabilities and the KL divergence.

A person shown a start q_s and m candidate goals q_1..q_m picks q_j with probability

    sigma_j = (1 - lapse) * softmax_j(-beta * ||wrap(q_s - q_j)||^2_M) + lapse / m,

where wrap(.) takes a continuous joint's difference to (-pi, pi]. The paper's model has beta = 1
and no lapse; the simulated participants (`metriclearn.simulation.simulate`) use both. Answer frequencies
f are scored by KL(f || sigma), with 0 log 0 = 0. Every distance, choice probability and KL in
metriclearn comes from the functions here: the metric modules, the training objective, the
simulated participants, the projection's cost and the scripts.

>>> import torch
>>> M = torch.eye(2, dtype=torch.float64)
>>> start = torch.zeros(2, dtype=torch.float64)
>>> choices = torch.tensor([[1.0, 0.0], [2.0, 0.0]], dtype=torch.float64)
>>> squared_distance(start, choices, M)
tensor([1., 4.], dtype=torch.float64)
>>> choice_probabilities(M, start, choices).round(decimals=4)    # softmax(-[1, 4])
tensor([0.9526, 0.0474], dtype=torch.float64)
>>> round(kl_divergence(torch.tensor([1.0, 0.0], dtype=torch.float64), choice_log_probabilities(M, start, choices)).item(), 6)
0.048587
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.robot import wrap_angle

__all__ = [
    "wrapped_difference",
    "squared_norm",
    "squared_distance",
    "choice_log_probabilities",
    "choice_probabilities",
    "lapsed_log_probabilities",
    "kl_divergence",
]


def _mask(continuous: Sequence[bool] | torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
    if continuous is None:
        return torch.zeros(like.shape[-1], dtype=torch.bool, device=like.device)
    return torch.as_tensor(continuous, dtype=torch.bool, device=like.device)


def wrapped_difference(
    a: torch.Tensor, b: torch.Tensor, continuous: Sequence[bool] | torch.Tensor | None = None
) -> torch.Tensor:
    """a - b with the continuous joints' entries wrapped to (-pi, pi]: broadcast shape (..., d).

    `continuous` (d,) marks the wrapped joints (None: none).
    """
    diff = a - b
    return torch.where(_mask(continuous, diff), wrap_angle(diff), diff)


def squared_norm(z: torch.Tensor, M: torch.Tensor) -> torch.Tensor:
    """z^T M z: z (..., d), M (..., d, d), batch shapes broadcast -> (...)."""
    if M.ndim > 2 and M.shape[:-2] == z.shape[:-1]:
        # one matrix per vector (the projection's per-problem costs): a batched matvec and a dot
        # take about half of einsum's time on small batches
        return (z * (M @ z.unsqueeze(-1)).squeeze(-1)).sum(-1)
    return torch.einsum("...i,...ij,...j->...", z, M, z)


def squared_distance(
    a: torch.Tensor, b: torch.Tensor, M: torch.Tensor, continuous: Sequence[bool] | torch.Tensor | None = None
) -> torch.Tensor:
    """||wrap(a - b)||^2_M: a, b (..., d), M (..., d, d), batch shapes broadcast -> (...)."""
    return squared_norm(wrapped_difference(a, b, continuous), M)


def _choice_distances(M: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous) -> torch.Tensor:
    """||wrap(start - choice_j)||^2_M: M (..., d, d), start (..., d), choices (..., m, d) -> (..., m)."""
    metric = M if M.ndim == 2 else M.unsqueeze(-3)  # a batched M broadcasts against the m choices
    return squared_distance(start.unsqueeze(-2), choices, metric, continuous)


def choice_log_probabilities(
    M: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None = None,
    beta: float = 1.0,
) -> torch.Tensor:
    """log softmax_j(-beta ||wrap(start - choice_j)||^2_M): M (..., d, d), start (..., d), choices (..., m, d) -> (..., m).

    The batch shapes broadcast, e.g. M (P, 1, d, d) against questions (n, m, d) gives (P, n, m).
    """
    return torch.log_softmax(-beta * _choice_distances(M, start, choices, continuous), dim=-1)


def choice_probabilities(
    M: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None = None,
    beta: float = 1.0,
    lapse: float = 0.0,
) -> torch.Tensor:
    """sigma_j = (1 - lapse) softmax_j(-beta d_j) + lapse / m: shapes as `choice_log_probabilities`."""
    if not 0.0 <= lapse <= 1.0:
        raise MetricLearnError(f"lapse={lapse!r}; expected a probability in [0, 1]")
    softmax = torch.softmax(-beta * _choice_distances(M, start, choices, continuous), dim=-1)
    return (1 - lapse) * softmax + lapse / choices.shape[-2]


def lapsed_log_probabilities(log_probabilities: torch.Tensor, lapse: torch.Tensor | float) -> torch.Tensor:
    """log((1 - lapse) sigma_j + lapse / m) from log sigma_j: log_probabilities (..., m), lapse broadcasting against (...).

    By log-sum-exp in the tensor's dtype; a lapse of 0 gives the log-probabilities back unchanged.
    MetricLearnError for a lapse outside [0, 1].

    >>> log_sigma = torch.tensor([0.9, 0.1], dtype=torch.float64).log()
    >>> lapsed_log_probabilities(log_sigma, 0.2).exp()    # 0.8 * [0.9, 0.1] + 0.2 / 2
    tensor([0.8200, 0.1800], dtype=torch.float64)
    """
    lapse = torch.as_tensor(lapse, dtype=log_probabilities.dtype, device=log_probabilities.device)
    if not bool(((lapse >= 0) & (lapse <= 1)).all()):
        raise MetricLearnError(f"lapse={lapse.tolist()!r}; expected probabilities of a random answer in [0, 1]")
    lapse = lapse[..., None]
    chance = torch.log(lapse) - math.log(log_probabilities.shape[-1])
    return torch.logaddexp(torch.log1p(-lapse) + log_probabilities, chance)


def kl_divergence(frequencies: torch.Tensor, log_probabilities: torch.Tensor) -> torch.Tensor:
    """KL(f || sigma) = sum_j f_j (log f_j - log sigma_j), 0 log 0 = 0: (..., m), (..., m) -> (...).

    xlogy(f, f) - f log sigma, the terms torch's `kl_div` forms (the same numbers), written out so that
    `torch.func.vmap` batches it (it has no batching rule for `kl_div`); an unchosen answer contributes nothing.
    """
    frequencies = frequencies.to(log_probabilities.dtype)
    return (torch.xlogy(frequencies, frequencies) - frequencies * log_probabilities).sum(-1)
