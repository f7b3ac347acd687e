"""`information_gain`: the mutual information between a question's answer and the metric, under posterior samples.

With samples M_1..M_S of the task's posterior (`metriclearn.design.posterior`: the Laplace
approximation at a fit, bootstrap replicates, or a broad prior around the Euclidean metric), the
answer Y to a question has the predictive distribution p_bar = mean_s p(. | M_s), and

    I(Y; M) = H(p_bar) - mean_s H(p(. | M_s)),

in nats: what an answer is expected to remove from the uncertainty about M. It is 0 exactly when
every sample predicts the same answer distribution, e.g. when the choices are at equal
M-distances from the start under every sample, and at most log m. The static design takes the k
candidates of largest gain (ties to the lower row); the gains of different questions are not
updated for one another here, so near-twins of a good question can all be chosen, unlike
`d_optimal`'s diminishing returns.

>>> import torch
>>> start = torch.zeros(1, 2, dtype=torch.float64)
>>> choices = torch.tensor([[[1.0, 0.0], [-1.0, 0.0]]], dtype=torch.float64)   # mirror images: always 50/50
>>> samples = torch.stack([torch.diag(torch.tensor([c, 1.0], dtype=torch.float64)) for c in (0.5, 2.0)])
>>> answer_information(samples, start, choices).abs().item() < 1e-15
True
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.design.design_problem import DesignProblem
from metriclearn.model.choice_model import choice_log_probabilities

__all__ = ["answer_information", "choose", "gains"]


def _entropy(log_p: torch.Tensor) -> torch.Tensor:
    return -(log_p.exp() * log_p).sum(-1)


def answer_information(
    samples: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: Sequence[bool] | None = None
) -> torch.Tensor:
    """I(Y; M) in nats for each question under equally weighted samples (S, d, d): start (N, d), choices (N, m, d)
    -> (N,)."""
    log_p = choice_log_probabilities(samples[:, None], start, choices, continuous)  # (S, N, m)
    log_mean = torch.logsumexp(log_p, dim=0) - torch.log(torch.tensor(float(samples.shape[0]), dtype=log_p.dtype))
    return _entropy(log_mean) - _entropy(log_p).mean(0)


def gains(problem: DesignProblem, generator: torch.Generator) -> torch.Tensor:
    """Every candidate's I(Y; M) under `problem.options.samples` draws of its task's posterior: (N,)."""
    scores = torch.empty(len(problem.tasks), dtype=torch.float64)
    for task in problem.task_names:
        rows = problem.rows_of(task)
        samples = problem.posteriors[task].draw(problem.options.samples, generator)
        scores[rows] = answer_information(samples, problem.start[rows], problem.choices[rows], problem.continuous)
    return scores


def choose(problem: DesignProblem, k: int, generator: torch.Generator) -> list[int]:
    """The k candidate rows of largest gain, largest first (ties to the lower row)."""
    scores = gains(problem, generator)
    order = sorted(range(len(scores)), key=lambda row: (-float(scores[row]), row))
    return order[:k]
