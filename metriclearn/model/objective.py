"""The paper's learning objective on a batch of questions: per question KL(f || softmax(-d)).

For question i with start q_s, choices q_1..q_m and answer frequencies f,

    KL_i = sum_j f_j log f_j + sum_j f_j d_j + logsumexp_j(-d_j),   d_j = ||q_s - q_j||_M^2,

with 0 log 0 = 0 (the choice model, `metriclearn.model.choice_model`). It is convex in M (linear d,
convex log-sum-exp); the training loss is the sum over questions (the paper's Tables I and II
report that sum).

>>> import torch
>>> batch = {"start": torch.zeros(1, 2, dtype=torch.float64),
...          "choices": torch.tensor([[[1.0, 0.0], [2.0, 0.0]]], dtype=torch.float64),
...          "probs": torch.tensor([[1.0, 0.0]], dtype=torch.float64)}
>>> kl = per_question_kl(torch.eye(2, dtype=torch.float64), batch)   # -log softmax(-[1, 4])_0
>>> round(kl.item(), 6)
0.048587
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model import choice_model
from metriclearn.model.metrics.metric import Metric

__all__ = ["per_question_kl"]


def _check_batch(batch: Mapping[str, torch.Tensor], dof: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    missing = [key for key in ("start", "choices", "probs") if key not in batch]
    if missing:
        raise MetricLearnError(
            f"batch is missing {missing}; expected keys 'start' (n, d), 'choices' (n, m, d), 'probs' (n, m)"
        )
    start, choices, probs = batch["start"], batch["choices"], batch["probs"]
    n = start.shape[0] if start.ndim == 2 else -1
    if (
        start.ndim != 2
        or start.shape[1] != dof
        or choices.ndim != 3
        or choices.shape[0] != n
        or choices.shape[2] != dof
    ):
        raise MetricLearnError(
            f"batch shapes start {tuple(start.shape)}, choices {tuple(choices.shape)} do not match "
            f"start (n, {dof}), choices (n, m, {dof}) for a {dof}-joint metric"
        )
    if probs.shape != choices.shape[:2]:
        raise MetricLearnError(
            f"batch 'probs' has shape {tuple(probs.shape)}, expected (n, m) = {tuple(choices.shape[:2])}"
        )
    return start, choices, probs


def per_question_kl(
    metric_or_matrix: Metric | torch.Tensor,
    batch: Mapping[str, torch.Tensor],
    continuous: Sequence[bool] | torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-question KL(f || softmax(-d)) for a batch {"start" (n, d), "choices" (n, m, d), "probs" (n, m)}: (n,).

    `metric_or_matrix` is a `Metric` (a conditional one measures each question at its start), an M (d, d)
    or one M per question (n, d, d); for a bare matrix `continuous` (d,) marks the joints whose
    differences wrap to (-pi, pi].
    """
    if isinstance(metric_or_matrix, Metric):
        metric = metric_or_matrix
        matrix = metric.matrix(batch["start"]) if metric.conditional and "start" in batch else metric.matrix()
        continuous = metric.continuous
    else:
        matrix = torch.as_tensor(metric_or_matrix)
    start, choices, probs = _check_batch(batch, matrix.shape[-1])
    dtype = matrix.dtype
    log_sigma = choice_model.choice_log_probabilities(matrix, start.to(dtype), choices.to(dtype), continuous)
    return choice_model.kl_divergence(probs, log_sigma)
