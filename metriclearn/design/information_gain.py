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

The distances are linear in M: d_j = <M, z_j z_j^T> with z_j = wrap(q_s - q_j), so with M's upper
triangle as coordinates (`matrix_coordinates`, (S, K), K = d(d+1)/2) and each choice's
`distance_features` (N, m, K, the off-diagonal products doubled), the distances of every sample
to every choice are one (S, K) x (K, N m) product (`feature_information`); a design that scores
one pool many times computes the features once.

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
from metriclearn.model.choice_model import wrapped_difference

__all__ = ["answer_information", "choose", "distance_features", "feature_information", "gains", "matrix_coordinates"]


#: choice probabilities per block of samples in `feature_information`
_BLOCK = 131_072


def matrix_coordinates(matrices: torch.Tensor) -> torch.Tensor:
    """The upper triangles of symmetric matrices (S, d, d), row by row: (S, d(d+1)/2)."""
    upper = torch.triu_indices(matrices.shape[-1], matrices.shape[-1])
    return matrices[:, upper[0], upper[1]]


def distance_features(
    start: torch.Tensor, choices: torch.Tensor, continuous: Sequence[bool] | None = None
) -> torch.Tensor:
    """z z^T's upper triangle, off-diagonal entries doubled, z = wrap(start - choice): start (N, d), choices
    (N, m, d) -> (N, m, d(d+1)/2), so that `features @ matrix_coordinates(M)` are the squared M-distances."""
    z = wrapped_difference(start.unsqueeze(-2), choices, continuous)
    upper = torch.triu_indices(z.shape[-1], z.shape[-1])
    doubled = torch.where(upper[0] == upper[1], 1.0, 2.0).to(z.dtype)
    return z[..., upper[0]] * z[..., upper[1]] * doubled


def feature_information(
    coordinates: torch.Tensor,
    features: torch.Tensor,
    share: float = 1.0,
    other: torch.Tensor | None = None,
    component: bool = False,
) -> torch.Tensor:
    """I(Y; M) in nats for each question under equally weighted samples, from the samples' `matrix_coordinates`
    (S, K) and the questions' `distance_features` (N, m, K): (N,).

    With `other` (N, m), the answer comes from M with probability `share` and otherwise from a fixed choice
    model whose probabilities are `other` (a mixture's Euclidean-minded component): p_s = share softmax(-d_s) +
    (1 - share) other, so a question's gain shrinks with the share (0 at share 0, where M does not act).
    With `component` as well, the information about M and which component answers together, I(Y; M, z) =
    H(p_bar) - share mean_s H(softmax(-d_s)) - (1 - share) H(other): I(Y; M) plus what the answer tells
    about z, so a question whose choices the two components rank apart scores even where M is known.

    The samples go in blocks of about `_BLOCK` choice probabilities, so each block's passes stay in cache; per
    block and question, H(p_s) = log Z_s - sum_j p_sj x_sj with x = -d shifted by its largest entry (a mixed
    p_s: -sum_j p_sj log p_sj), and the blocks' probabilities and entropies are summed."""
    n, m, k = features.shape
    negative = -features.reshape(n * m, k).T
    step = max(1, _BLOCK // (n * m))
    conditional = torch.zeros(n, dtype=features.dtype)
    mean = torch.zeros(n, m, dtype=features.dtype)
    for first in range(0, len(coordinates), step):
        x = (coordinates[first : first + step] @ negative).view(-1, n, m)
        x = x - x.amax(-1, keepdim=True)
        e = x.exp()
        z = e.sum(-1)
        p = e / z[..., None]
        if other is None:
            conditional += (z.log() - (p * x).sum(-1)).sum(0)
        elif component:
            conditional += share * (z.log() - (p * x).sum(-1)).sum(0)
            p = share * p + (1.0 - share) * other
        else:
            p = share * p + (1.0 - share) * other
            conditional -= torch.special.xlogy(p, p).sum((0, -1))
        mean += p.sum(0)
    mean /= len(coordinates)
    if other is not None and component:
        conditional -= len(coordinates) * (1.0 - share) * torch.special.xlogy(other, other).sum(-1)
    return -torch.special.xlogy(mean, mean).sum(-1) - conditional / len(coordinates)


def answer_information(
    samples: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: Sequence[bool] | None = None
) -> torch.Tensor:
    """I(Y; M) in nats for each question under equally weighted samples (S, d, d): start (N, d), choices (N, m, d)
    -> (N,)."""
    return feature_information(matrix_coordinates(samples), distance_features(start, choices, continuous))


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
