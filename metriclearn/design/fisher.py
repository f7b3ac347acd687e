"""The Fisher information one answer to a question carries about M's free directions, in closed form.

The distances d_j = wrap(q_s - q_j)^T M wrap(q_s - q_j) are linear in M's coordinates x in an
orthonormal basis B_1..B_r of its free directions (`metriclearn.learning.fit_checks.free_basis`:
the family's matrices, tangent to ||M||_F = 1 for the paper's model), with derivatives
Phi_ja = wrap(q_s - q_j)^T B_a wrap(q_s - q_j). The choice model is a softmax of -d, so one
answer's Fisher information is F = Phi^T (diag(p) - p p^T) Phi at the choice probabilities p.
With s = sqrt(p), diag(p) - p p^T = L L^T for L = diag(s) (I - s s^T), so F = G G^T with
G = Phi^T L (r, m): a rank m - 1 factor that `d_optimal` adds with low-rank updates.

>>> import torch
>>> start = torch.zeros(1, 2, dtype=torch.float64)
>>> choices = torch.tensor([[[1.0, 0.0], [0.0, 1.0]]], dtype=torch.float64)
>>> G = information_factors(torch.eye(2, dtype=torch.float64) / 2**0.5, start, choices, "diagonal")
>>> G.shape     # 1 question, 1 free direction (the diagonal on the unit sphere), 2 choices
torch.Size([1, 1, 2])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.learning.fit_checks import free_basis
from metriclearn.model.choice_model import choice_probabilities, wrapped_difference

__all__ = ["distance_derivatives", "information_factors", "question_information"]


def distance_derivatives(
    basis: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: Sequence[bool] | None = None
) -> torch.Tensor:
    """Phi: the derivatives of the distances in the basis (r, d, d) coordinates: start (N, d), choices (N, m, d)
    -> (N, m, r)."""
    z = wrapped_difference(start.unsqueeze(-2), choices, continuous)
    return torch.einsum("nmi,aij,nmj->nma", z, basis, z)


def information_factors(
    center: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    family: str,
    normalization: str = "frobenius",
    continuous: Sequence[bool] | None = None,
) -> torch.Tensor:
    """G (N, r, m) with G_q G_q^T the Fisher information of one answer to question q at M = center (d, d), in the
    coordinates of `free_basis(center, family, normalization)`."""
    phi = distance_derivatives(free_basis(center, family, normalization), start, choices, continuous)
    s = choice_probabilities(center, start, choices, continuous).sqrt()  # (N, m)
    m = choices.shape[-2]
    projector = torch.eye(m, dtype=torch.float64) - s[:, :, None] * s[:, None, :]
    return phi.mT @ (s[:, :, None] * projector)


def question_information(factors: torch.Tensor) -> torch.Tensor:
    """The Fisher information matrices G G^T of factors (N, r, m): (N, r, r)."""
    return factors @ factors.mT
