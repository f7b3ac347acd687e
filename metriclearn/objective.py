"""The paper's learning objective: per question KL(f || softmax(-d)), d the squared M-distances.

For question i with start q_s, choices q_1..q_m and answer frequencies f,

    KL_i = sum_j f_j log f_j + sum_j f_j d_j + logsumexp_j(-d_j),   d_j = ||q_s - q_j||_M^2,

with 0 log 0 = 0. It is convex in M (linear d, convex log-sum-exp); the training loss is the
sum over questions (the paper's Tables I and II report that sum).

>>> import torch
>>> batch = {"start": torch.zeros(1, 2, dtype=torch.float64),
...          "choices": torch.tensor([[[1.0, 0.0], [2.0, 0.0]]], dtype=torch.float64),
...          "probs": torch.tensor([[1.0, 0.0]], dtype=torch.float64)}
>>> kl = kl_divergence(torch.eye(2, dtype=torch.float64), batch)   # -log softmax(-[1, 4])_0
>>> round(kl.item(), 6)
0.048587
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.metrics.base import Metric, wrapped_difference

__all__ = ["choice_log_probs", "kl_divergence"]


def _check_batch(batch: Mapping[str, torch.Tensor], dof: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    missing = [key for key in ("start", "choices", "probs") if key not in batch]
    if missing:
        raise MetricLearnError(f"batch is missing {missing}; expected keys 'start' (n, d), 'choices' (n, m, d), 'probs' (n, m)")
    start, choices, probs = batch["start"], batch["choices"], batch["probs"]
    n = start.shape[0] if start.ndim == 2 else -1
    if start.ndim != 2 or start.shape[1] != dof or choices.ndim != 3 or choices.shape[0] != n or choices.shape[2] != dof:
        raise MetricLearnError(
            f"batch shapes start {tuple(start.shape)}, choices {tuple(choices.shape)} do not match "
            f"start (n, {dof}), choices (n, m, {dof}) for a {dof}-joint metric"
        )
    if probs.shape != choices.shape[:2]:
        raise MetricLearnError(f"batch 'probs' has shape {tuple(probs.shape)}, expected (n, m) = {tuple(choices.shape[:2])}")
    return start, choices, probs


def choice_log_probs(
    metric_or_matrix: Metric | torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None = None,
) -> torch.Tensor:
    """The model's log sigma_j = log softmax_j(-||start - choice_j||_M^2): (n, d), (n, m, d) -> (n, m).

    `continuous` (d,) marks wrapped joints when a bare matrix is given (a `Metric` knows its own).
    """
    if isinstance(metric_or_matrix, Metric):
        d = metric_or_matrix.sq_dist(start[..., None, :], choices)
    else:
        matrix = torch.as_tensor(metric_or_matrix)
        dof = matrix.shape[-1]
        mask = torch.zeros(dof, dtype=torch.bool) if continuous is None else torch.as_tensor(continuous, dtype=torch.bool)
        diff = wrapped_difference(start[..., None, :].to(matrix.dtype), choices.to(matrix.dtype), mask.to(matrix.device))
        d = torch.einsum("...i,ij,...j->...", diff, matrix, diff)
    return torch.log_softmax(-d, dim=-1)


def kl_divergence(
    metric_or_matrix: Metric | torch.Tensor,
    batch: Mapping[str, torch.Tensor],
    continuous: Sequence[bool] | torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-question KL(f || softmax(-d)) for a batch {"start" (n, d), "choices" (n, m, d), "probs" (n, m)}: (n,).

    `metric_or_matrix` is a `Metric` or an M (d, d); for a bare matrix `continuous` (d,)
    marks the joints whose differences wrap to (-pi, pi].
    """
    is_metric = isinstance(metric_or_matrix, Metric)
    dof = metric_or_matrix.dof if is_metric else torch.as_tensor(metric_or_matrix).shape[-1]
    start, choices, probs = _check_batch(batch, dof)
    log_sigma = choice_log_probs(metric_or_matrix, start, choices, continuous)
    probs = probs.to(log_sigma.dtype)
    # 0 log 0 = 0 on both terms: an unchosen answer contributes nothing, however unlikely the model finds it
    cross = torch.where(probs > 0, probs * log_sigma, torch.zeros_like(log_sigma))
    return (torch.xlogy(probs, probs) - cross).sum(-1)
