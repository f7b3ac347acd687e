"""Whether a batch of answers identifies M: the Hessian of the KL in M, and unanimous answers.

The training KL is a function of M through the distances d_ij = wrap(q_s - q_j)^T M wrap(q_s - q_j),
which are linear in M, so its Hessian with respect to M's free entries x is the Fisher
information of the choice model, sum_i Phi_i^T (diag(sigma_i) - sigma_i sigma_i^T) Phi_i
(Phi_i: the m x k derivatives of question i's distances). The data determine M near the fit
exactly where this is positive definite; its condition number measures how well. The free
entries are the family's (the diagonal for "diagonal", all d(d+1)/2 for "full", the scale for
"euclidean"); with ||M||_F = 1 (normalization "frobenius") they are those tangent to the sphere,
the normalisation fixing the radial one. The sphere's own curvature term (-<grad, M> I in its
Riemannian Hessian) is left out: it can make a point locally unique where the answers carry no
information, so it measures the normalisation rather than the data. One
question gives at most m - 1 independent frequencies, fewer than a full 3-DOF M's 5 directions:
the Hessian is singular. Answers that are unanimous in every question say which choice is
nearest but not by how much; with a learned scale they have no finite optimum (the KL falls as
M grows), and with ||M||_F = 1 the fit is set by the normalisation rather than the data.

Everything here measures one M. A conditional metric (one M per start, `Conditional`) has no
single M whose Hessian or projected gradient these would be, so `MetricLearner` computes neither
for it (both recorded as None) and keeps only the unanimity warning, which is about the answers.

>>> import torch
>>> batch = {"start": torch.zeros(1, 2, dtype=torch.float64),
...          "choices": torch.tensor([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]], dtype=torch.float64),
...          "probs": torch.tensor([[0.5, 0.3, 0.2]], dtype=torch.float64)}
>>> M = torch.eye(2, dtype=torch.float64) / 2**0.5
>>> hessian_condition_number(M, batch, family="full", normalization="free")  # one question, 3 entries
4503599627370496.0
>>> round(hessian_condition_number(M, batch, family="diagonal", normalization="free"), 4)  # 2 entries: identified
5.0562
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.objective import per_question_kl

__all__ = [
    "GRADIENT_TOLERANCE",
    "MAX_CONDITION_NUMBER",
    "STATIONARITY_STEP",
    "WARN_CONDITION_NUMBER",
    "family_basis",
    "free_basis",
    "hessian_condition_number",
    "identifiability_warnings",
    "stationarity_residual",
    "unanimous",
]

# Beyond 1/eps the smallest eigenvalue is rounding noise: the Hessian is singular in float64.
MAX_CONDITION_NUMBER = 1.0 / torch.finfo(torch.float64).eps
# the default gradient_tolerance of the fits: orders of magnitude above what the fits of the paper's
# grid reach, orders below a fit stalled far from the optimum (docs/training.md, "Convergence")
GRADIENT_TOLERANCE = 1e-2
# The projected gradient's step: small against ||M||_F = 1, so the sphere's curvature does not
# matter, large against the parameterisation's floors (1e-6), which it sees as the boundary.
STATIONARITY_STEP = 1e-2
# Beyond 1/sqrt(eps) a Newton step in the worst direction keeps fewer than half of float64's digits.
WARN_CONDITION_NUMBER = MAX_CONDITION_NUMBER**0.5


def family_basis(family: str, dof: int) -> torch.Tensor:
    """A Frobenius-orthonormal basis of the family's matrices: (k, d, d)."""
    eye = torch.eye(dof, dtype=torch.float64)
    if family == "euclidean":
        return (eye / dof**0.5)[None]
    diagonal = [torch.diag(eye[i]) for i in range(dof)]
    if family == "diagonal":
        return torch.stack(diagonal)
    if family == "full":
        off = [
            (torch.outer(eye[i], eye[j]) + torch.outer(eye[j], eye[i])) / 2**0.5
            for i in range(dof)
            for j in range(i + 1, dof)
        ]
        return torch.stack(diagonal + off)
    raise MetricLearnError(f"unknown metric family {family!r}; expected one of ['diagonal', 'euclidean', 'full']")


def free_basis(matrix: torch.Tensor, family: str, normalization: str = "frobenius") -> torch.Tensor:
    """A Frobenius-orthonormal basis of M's free directions at `matrix` (d, d): (k, d, d).

    The family's matrices (`family_basis`); with ||M||_F = 1 ("frobenius") those of them tangent to
    the unit sphere at `matrix`, the normalisation fixing the radial one (k one fewer).
    """
    basis = family_basis(family, matrix.shape[-1])
    if normalization != "frobenius":
        return basis
    along = torch.einsum("kij,ij->k", basis, matrix.to(torch.float64))
    along = along / along.norm()
    _, vectors = torch.linalg.eigh(torch.eye(len(along), dtype=torch.float64) - torch.outer(along, along))
    return torch.einsum("ka,kij->aij", vectors[:, 1:], basis)  # eigenvalue 0 first: M's own direction


def hessian_condition_number(
    matrix: torch.Tensor,
    batch: Mapping[str, torch.Tensor],
    continuous: Sequence[bool] | torch.Tensor | None = None,
    family: str = "full",
    normalization: str = "frobenius",
) -> float | None:
    """Condition number of the Hessian of the summed KL w.r.t. M's free entries at `matrix` (d, d).

    `MAX_CONDITION_NUMBER` when it is singular (to float64 precision) or indefinite; None when nothing is free
    (the Euclidean family with ||M||_F = 1).
    """
    matrix = matrix.detach().to(torch.float64)
    basis = free_basis(matrix, family, normalization)
    if not len(basis):
        return None

    def loss(x: torch.Tensor) -> torch.Tensor:
        return per_question_kl(matrix + torch.einsum("a,aij->ij", x, basis), batch, continuous).sum()

    hessian = torch.autograd.functional.hessian(loss, torch.zeros(len(basis), dtype=torch.float64))
    eigenvalues = torch.linalg.eigvalsh((hessian + hessian.T) / 2)
    smallest, largest = eigenvalues[0].item(), eigenvalues[-1].item()
    # numerically singular below numpy's matrix_rank tolerance (largest * size * eps)
    if smallest <= largest * len(basis) * torch.finfo(torch.float64).eps:
        return MAX_CONDITION_NUMBER
    return largest / smallest


def unanimous(batch: Mapping[str, torch.Tensor]) -> bool:
    """Whether every question's answers all chose one option (each row of probs (n, m) one-hot)."""
    return bool((batch["probs"].amax(dim=-1) == 1).all())


def identifiability_warnings(batch: Mapping[str, torch.Tensor], condition_number: float | None) -> list[str]:
    """Why the batch may not identify M (empty when nothing is wrong), quoting the Hessian's condition number."""
    n, m = batch["probs"].shape
    found = []
    if condition_number is not None and condition_number > WARN_CONDITION_NUMBER:
        found.append(
            f"the data do not identify M: the Hessian of the KL with respect to M's free entries has condition "
            f"number {condition_number:.3g} (> {WARN_CONDITION_NUMBER:.3g}); {n} question(s) of {m} choices "
            f"give at most {n * (m - 1)} independent answer frequencies"
        )
    if unanimous(batch):
        cond = "none" if condition_number is None else f"{condition_number:.3g}"
        found.append(
            f"the data do not identify M: every one of the {n} question(s) was answered unanimously, which says "
            f"which choice is nearest but not by how much (Hessian condition number {cond}); "
            "the fitted M follows from the normalisation, not from the answers"
        )
    return found


def _project_feasible(x: torch.Tensor, family: str, normalization: str) -> torch.Tensor:
    """The nearest matrix of the family's closed cone (PSD; non-negative diagonal; non-negative multiple of I),
    on the unit sphere for "frobenius" (a cone's nearest unit point is its projection, normalised): (d, d)."""
    if family == "full":
        eigenvalues, vectors = torch.linalg.eigh((x + x.T) / 2)
        projected = (vectors * eigenvalues.clamp(min=0)) @ vectors.T
    else:
        basis = family_basis(family, x.shape[-1])
        coordinates = torch.einsum("kij,ij->k", basis, x).clamp(min=0)  # the diagonal's (or the scale's) coordinates
        projected = torch.einsum("k,kij->ij", coordinates, basis)
    if normalization == "frobenius":
        norm = torch.linalg.matrix_norm(projected)
        projected = projected / norm if norm > 0 else projected
    return projected


def stationarity_residual(
    matrix: torch.Tensor,
    batch: Mapping[str, torch.Tensor],
    continuous: Sequence[bool] | torch.Tensor | None = None,
    family: str = "full",
    normalization: str = "frobenius",
) -> float:
    """The summed KL's projected gradient in M, ||M - P(M - t g)||_F / t (t = `STATIONARITY_STEP`): 0 at a stationary point.

    P is the nearest point of the family's cone of M (on the unit sphere for "frobenius", where
    g is first made tangent to it, g - <g, M> M): the KL is minimised over that set (up to the
    parameterisation's floors, 1e-6 inside it), and M = P(M - t g) is its first-order optimality
    condition. Unlike the gradient in the parameters, it does not vanish where the
    parameterisation saturates (costs driven to the floor by a huge step) away from the
    optimum, while at an optimum on the cone's boundary (a cost at the floor, the gradient
    pushing outwards) it does.
    """
    at = matrix.detach().to(torch.float64).clone().requires_grad_(True)
    [gradient] = torch.autograd.grad(per_question_kl(at, batch, continuous).sum(), at)
    matrix = at.detach()
    if normalization == "frobenius":
        gradient = gradient - (gradient * matrix).sum() * matrix / (matrix * matrix).sum()
    step = STATIONARITY_STEP
    return (
        torch.linalg.matrix_norm(matrix - _project_feasible(matrix - step * gradient, family, normalization)).item()
        / step
    )
