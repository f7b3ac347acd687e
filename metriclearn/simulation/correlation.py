"""Correlation matrices: validity checks and the nearest valid one (Higham 2002).

The paper reports joint correlations entry by entry; taken together they need not form a
positive-definite matrix (e.g. shoulder-elbow 0.97, shoulder-wrist 0.4, elbow-wrist 0 has a
negative determinant). `nearest_correlation` finds the closest (Frobenius) matrix with unit
diagonal whose eigenvalues are at least a floor, so a metric built from it is SPD.

>>> import torch
>>> c = torch.tensor([[1.0, 0.97, 0.4], [0.97, 1.0, 0.0], [0.4, 0.0, 1.0]], dtype=torch.float64)
>>> bool(torch.linalg.eigvalsh(c).min() < 0)
True
>>> fixed = nearest_correlation(c, eigenvalue_floor=1e-2)
>>> bool(torch.linalg.eigvalsh(fixed).min() >= 1e-2 - 1e-9)
True
>>> fixed.diagonal()
tensor([1., 1., 1.], dtype=torch.float64)
"""

from __future__ import annotations

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["check_correlation", "nearest_correlation"]


def check_correlation(correlations: torch.Tensor, eigenvalue_floor: float = 0.0, name: str = "correlations") -> None:
    """Raise MetricLearnError unless `correlations` (d, d) is symmetric, unit-diagonal, finite and
    has all eigenvalues > `eigenvalue_floor` (strictly, so a floor of 0 means positive definite)."""
    c = torch.as_tensor(correlations, dtype=torch.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise MetricLearnError(f"{name} must be a square (d, d) matrix, got shape {tuple(c.shape)}")
    if not torch.isfinite(c).all():
        raise MetricLearnError(f"{name} must be finite, got {c.tolist()}")
    if not torch.allclose(c, c.T, atol=1e-12, rtol=0.0):
        raise MetricLearnError(f"{name} must be symmetric, got {c.tolist()}")
    if not torch.allclose(c.diagonal(), torch.ones_like(c.diagonal()), atol=1e-12, rtol=0.0):
        raise MetricLearnError(f"{name} must have a unit diagonal, got diagonal {c.diagonal().tolist()}")
    smallest = torch.linalg.eigvalsh(c).min().item()
    if smallest <= eigenvalue_floor:
        raise MetricLearnError(
            f"{name} {c.tolist()} has smallest eigenvalue {smallest:.6g}, expected > {eigenvalue_floor:g} "
            "(use metriclearn.simulation.correlation.nearest_correlation to repair it)"
        )


def _project_psd(a: torch.Tensor, floor: float) -> torch.Tensor:
    """Nearest symmetric matrix with eigenvalues >= floor (Frobenius)."""
    values, vectors = torch.linalg.eigh((a + a.T) / 2)
    x = (vectors * values.clamp_min(floor)) @ vectors.T
    return (x + x.T) / 2  # exactly symmetric, not just up to rounding


def nearest_correlation(
    a: torch.Tensor, eigenvalue_floor: float = 0.0, tol: float = 1e-13, max_iter: int = 100_000
) -> torch.Tensor:
    """Nearest correlation matrix to a symmetric `a` (d, d) in the Frobenius norm, with every
    eigenvalue >= `eigenvalue_floor`: Higham's alternating projections with Dykstra's correction.

    The iteration alternates the projection onto {X : eig(X) >= floor} (with Dykstra's correction,
    which makes the limit the nearest point rather than just a feasible one) and the projection
    onto {X : diag(X) = 1}. A last eigenvalue clip and diagonal rescaling make the returned matrix
    exactly unit-diagonal and PD even when the loop stops at `tol`. float64 throughout.
    Returns (d, d). A matrix that is already valid comes back unchanged (up to rounding).
    """
    a = torch.as_tensor(a, dtype=torch.float64)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or not torch.isfinite(a).all():
        raise MetricLearnError(f"nearest_correlation needs a finite square matrix, got {a.tolist()}")
    if not 0.0 <= eigenvalue_floor < 1.0:
        raise MetricLearnError(f"eigenvalue_floor must be in [0, 1), got {eigenvalue_floor!r}")
    y = (a + a.T) / 2
    correction = torch.zeros_like(y)
    eye = torch.eye(a.shape[0], dtype=torch.float64)
    for _ in range(max_iter):
        r = y - correction
        x = _project_psd(r, eigenvalue_floor)
        correction = x - r
        y_next = x * (1 - eye) + eye
        if torch.linalg.matrix_norm(y_next - y) <= tol * max(1.0, torch.linalg.matrix_norm(y).item()):
            y = y_next
            break
        y = y_next
    else:
        raise MetricLearnError(f"nearest_correlation did not converge in {max_iter} iterations for {a.tolist()}")
    x = _project_psd(y, eigenvalue_floor)
    scale = x.diagonal().rsqrt()
    # The rescaled diagonal is 1 up to rounding; write it exactly.
    return (x * scale[:, None] * scale[None, :]).fill_diagonal_(1.0)
