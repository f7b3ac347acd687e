"""Damped least squares onto c(x) = 0: the one solver behind inverse kinematics and restoration.

A step is the damped minimum-norm correction of the linearisation c + A dx,

    dx = -W A^T (A W A^T + mu I)^-1 c,      A = dc/dx on the entries free to move,

with W the identity or a positive-definite weight (a metric's inverse, so that x moves least
in that metric). `levenberg_marquardt` adapts mu per row: tenfold down after a step that
lowers |c|, tenfold up after one that does not, so it takes Gauss-Newton steps near a
solution and short gradient-like steps near a singularity (a straight arm) or an unreachable
target. With a fixed, tiny mu, `damped_step` alone is Newton's method on an under-determined
system (the projection's retraction onto the constraint).

`Robot.inverse_kinematics` and `projection.restoration` state their problems through
`LeastSquares`: the rows to solve, their linearisation and the box x must stay in.

>>> import torch
>>> jacobian = torch.tensor([[[1.0, 1.0]]], dtype=torch.float64)     # c(x) = x0 + x1 - 1 at x = 0
>>> damped_step(jacobian, torch.tensor([[-1.0]], dtype=torch.float64), torch.tensor([0.0], dtype=torch.float64))
tensor([[0.5000, 0.5000]], dtype=torch.float64)
"""

from __future__ import annotations

import math
from typing import Protocol

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["Linearized", "LeastSquares", "damped_step", "levenberg_marquardt"]

#: Added to the damping so that an all-zero A (every entry held) still gives a solvable system.
TINY = 1e-300


class Linearized(Protocol):
    """c (N, r) and dc/dx (N, r, d) at N points, gathered and written by rows."""

    residual: torch.Tensor
    jacobian: torch.Tensor

    def take(self, index: torch.Tensor) -> Linearized: ...

    def put_(self, index: torch.Tensor, part: Linearized) -> None: ...


class LeastSquares(Protocol):
    """N problems c_n(x_n) = 0 with x_n in a box."""

    def take(self, index: torch.Tensor) -> LeastSquares:
        """The problems `index` (a long tensor)."""

    def linearize(self, x: torch.Tensor) -> Linearized:
        """c and dc/dx at x (N, d), one row per problem."""

    def project(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, d) moved into the box."""

    def free(self, x: torch.Tensor, residual: torch.Tensor, jacobian: torch.Tensor) -> torch.Tensor | None:
        """Which entries may move at x, given c and dc/dx there (bool (N, d)); None: all."""

    def weight(self, free: torch.Tensor | None) -> torch.Tensor | None:
        """W (N, d, d) restricted to the free entries; None: the identity."""


def damped_step(
    jacobian: torch.Tensor,
    residual: torch.Tensor,
    damping: torch.Tensor | float,
    weight: torch.Tensor | None = None,
    relative: bool = False,
) -> torch.Tensor:
    """dx = -W A^T (A W A^T + mu I)^-1 c: jacobian A (N, r, d), residual c (N, r) -> (N, d).

    damping: mu, (N,) or a number; with `relative` it is relative to the mean diagonal of
    A W A^T (scale-free). weight: W (N, d, d), None for the identity.
    """
    transposed = jacobian.transpose(-1, -2)
    weighted = transposed if weight is None else weight @ transposed
    system = jacobian @ weighted
    scale = system.diagonal(dim1=-2, dim2=-1).mean(-1) if relative else 1.0
    mu = torch.as_tensor(damping * scale + TINY, dtype=system.dtype, device=system.device)
    eye = torch.eye(residual.shape[-1], dtype=system.dtype, device=system.device)
    system = system + mu.expand(system.shape[:-2])[:, None, None] * eye
    return -(weighted @ torch.linalg.solve(system, residual.unsqueeze(-1))).squeeze(-1)


def levenberg_marquardt(
    problem: LeastSquares,
    x: torch.Tensor,
    lin: Linearized,
    *,
    max_iter: int,
    damping: float,
    tol: float,
    norm: float = math.inf,
    relative: bool = True,
    max_damping: float = 1e8,
) -> tuple[torch.Tensor, Linearized, torch.Tensor]:
    """Drive every row's residual to |c| <= tol, from x (N, d) with `lin` its linearisation.

    Rows are solved together and leave the batch once solved. A trial x + dx is moved into the
    box and accepted where it lowers |c|_2; mu starts at `damping` and stays in [1e-15,
    max_damping]. `norm` is the order of the norm that `tol` bounds (inf or 2). `x` and `lin`
    are written in place (pass copies you may spend; `lin` from `owned()` where it has one).

    Returns:
        x (N, d), its linearisation, solved (N,) bool.
    """
    if norm not in (2, math.inf):
        raise MetricLearnError(f"levenberg_marquardt: norm={norm!r}; expected 2 or math.inf")
    size = lin.residual.norm(dim=-1)
    mu = torch.full_like(size, damping)
    todo = torch.arange(len(x), device=x.device)
    for _ in range(max_iter):
        todo = todo[_norm(lin.residual[todo], norm) > tol]
        if len(todo) == 0:
            break
        sub = problem.take(todo)
        start, residual, jacobian = x[todo], lin.residual[todo], lin.jacobian[todo]
        free = sub.free(start, residual, jacobian)
        if free is not None:
            jacobian = jacobian * free.unsqueeze(-2)
        step = damped_step(jacobian, residual, mu[todo], sub.weight(free), relative)
        trial = sub.project(start + step)
        trial_lin = sub.linearize(trial)
        trial_size = trial_lin.residual.norm(dim=-1)
        better = trial_size < size[todo]
        accepted = better.nonzero().squeeze(-1)
        x[todo[accepted]] = trial[accepted]
        lin.put_(todo[accepted], trial_lin.take(accepted))
        size[todo] = torch.where(better, trial_size, size[todo])
        mu[todo] = torch.where(better, mu[todo] * 0.1, mu[todo] * 10).clamp(1e-15, max_damping)
    return x, lin, _norm(lin.residual, norm) <= tol


def _norm(residual: torch.Tensor, order: float) -> torch.Tensor:
    # abs().amax() rather than vector_norm(ord=inf), which torch computes many times slower
    return residual.abs().amax(-1) if order == math.inf else residual.norm(dim=-1)
