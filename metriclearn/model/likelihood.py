"""The log-likelihood of answers under the choice model, in total and in nats per answer.

Each answer is one choice, so answer counts c (n, m) on n questions have log-likelihood

    log L(M) = sum_ij c_ij log sigma_ij(M),

sigma the choice model's probabilities (`metriclearn.model.choice_model`) with the scale that M
carries, and with a lapse eps (optional) (1 - eps) sigma + eps / m (`lapsed_log_probabilities`): the paper's model (normalization "frobenius", ||M||_F = 1, beta = 1) and the free-scale
model (M = beta S / ||S||_F) are scored alike, by their `matrix()`. Divided by the number of
answers it is the log-likelihood per answer, comparable across studies of any size and across
models with any number of groups (a mixture's is its marginal log-likelihood over the answers).
Chance (every choice equally likely) scores -log m per answer.

>>> import torch
>>> start = torch.zeros(1, 2, dtype=torch.float64)
>>> choices = torch.tensor([[[1.0, 0.0], [2.0, 0.0]]], dtype=torch.float64)
>>> counts = torch.tensor([[3.0, 1.0]], dtype=torch.float64)     # 3 answers of the near choice, 1 of the far
>>> M = torch.eye(2, dtype=torch.float64)
>>> round(answer_log_likelihood(counts, M, start, choices).item(), 6)    # 3 log 0.9526 + log 0.0474
-3.194349
>>> round(log_likelihood_per_answer(counts, M, start, choices).item(), 6)
-0.798587
>>> round(log_likelihood_per_answer(counts, 0 * M, start, choices).item(), 6)   # chance: -log 2
-0.693147
>>> round(answer_log_likelihood(counts, M, start, choices, lapse=0.1).item(), 6)  # 3 log 0.9073 + log 0.0927
-2.670358
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import choice_log_probabilities, lapsed_log_probabilities

__all__ = ["answer_log_likelihood", "log_likelihood_per_answer"]


def answer_log_likelihood(
    counts: torch.Tensor,
    M: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None = None,
    lapse: torch.Tensor | float | None = None,
    per_question: bool = False,
) -> torch.Tensor:
    """sum_ij counts_ij log sigma_ij(M): counts (..., n, m), M (..., d, d), start (n, d), choices (n, m, d) -> (...).

    The batch shapes of counts and M broadcast, e.g. counts (P, 1, n, m) and M (K, d, d) give (P, K):
    every participant's answers under every metric. With `per_question` M is (..., n, d, d), one per
    question (a start-dependent metric's M at each question's start). `lapse`: None (none), or each
    metric's probability of a random answer, broadcasting against M's batch shape (e.g. (K,)); sigma is
    then (1 - lapse) sigma + lapse / m. An unchosen answer contributes nothing (0 log 0 = 0).
    """
    counts = torch.as_tensor(counts, dtype=torch.float64)
    if counts.shape[-2:] != choices.shape[-3:-1]:
        raise MetricLearnError(
            f"answer counts of shape {tuple(counts.shape)} do not match choices {tuple(choices.shape)}: "
            f"expected counts (..., n, m) = (..., {choices.shape[-3]}, {choices.shape[-2]})"
        )
    log_sigma = choice_log_probabilities(M if per_question else M.unsqueeze(-3), start, choices, continuous)
    if lapse is not None:
        lapse = torch.as_tensor(lapse, dtype=torch.float64)
        log_sigma = lapsed_log_probabilities(log_sigma, lapse[..., None])  # one lapse per metric, every question
    return torch.where(counts > 0, counts * log_sigma, 0.0).sum((-2, -1))


def log_likelihood_per_answer(
    counts: torch.Tensor,
    M: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None = None,
    lapse: torch.Tensor | float | None = None,
) -> torch.Tensor:
    """`answer_log_likelihood` divided by the number of answers, sum_ij counts_ij, in nats: shapes as it.

    MetricLearnError when a set of counts holds no answer (its per-answer likelihood is undefined).
    """
    counts = torch.as_tensor(counts, dtype=torch.float64)
    answers = counts.sum((-2, -1))
    if not bool((answers > 0).all()):
        raise MetricLearnError(
            f"answer counts with no answer (totals {answers.tolist()}): the log-likelihood per answer needs answers"
        )
    return answer_log_likelihood(counts, M, start, choices, continuous, lapse) / answers
