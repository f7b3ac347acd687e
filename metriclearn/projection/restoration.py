"""Restoration: onto c(q) = 0 moving only the free entries of z.

Levenberg-Marquardt from starts, Newton from trial points (both `robots.least_squares`); where
the constraint declares closed-form placements (a jaco7 position target: its subchain IKs of
joints 2-4 and 4-6), those first (`place`). Where c = 0 cannot be reached, Newton's method on
|c|^2 finds the closest point (`closest`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.constraints.constraint import Linearization
from metriclearn.projection.kkt import matvec, on_free
from metriclearn.projection.problem import Problem
from metriclearn.robots.least_squares import damped_step, levenberg_marquardt

__all__ = ["RESIDUAL_TOL", "RETRACT_ITER", "restore", "retract", "place", "closest"]

#: Restoration and retraction keep the SQP's iterates within this of c = 0 (metres / radians).
RESIDUAL_TOL = 1e-10
#: Newton corrections allowed to bring a trial step back onto the constraint.
RETRACT_ITER = 6


def place(problem: Problem, z: torch.Tensor, held: torch.Tensor) -> torch.Tensor:
    """z (N, d) with rows put exactly onto the constraint by its closed-form placements.

    Each placement the constraint declares in turn (`Constraint.placements`; a position target
    of jaco7: the subchain IKs, longest lever first) moves its joints to the solution on their
    own branches, for the rows not yet placed. A row keeps its z where the constraint has no
    placement, or for every placement one of its joints is `held` (bool (N, d)), no branch
    reaches the target or the solution leaves the box.
    """
    z = z.clone()
    todo = torch.arange(len(z), device=z.device)
    for placement in problem.constraint.placements(problem.robot):
        if len(todo) == 0:
            break
        part = problem.take(todo)
        q = part.q_start + z[todo]
        moved, found = placement.place(q, part.constraint)
        placed = z[todo] + (moved - q)
        ok = (
            found
            & ~held[todo][:, list(placement.joints)].any(-1)
            & ((placed >= part.box.lower) & (placed <= part.box.upper)).all(-1)
        )
        z[todo[ok]] = placed[ok]
        todo = todo[~ok]
    return z


@dataclass(frozen=True)
class _Restoration:
    """The `least_squares.LeastSquares` of putting starts z onto c(q_start + z) = 0 within the box."""

    problem: Problem
    weighted: bool
    wrap: bool = True

    def take(self, index: torch.Tensor) -> _Restoration:
        return _Restoration(self.problem.take(index), self.weighted, self.wrap)

    def linearize(self, z: torch.Tensor) -> Linearization:
        return self.problem.linearize(z)

    def project(self, z: torch.Tensor) -> torch.Tensor:
        box = self.problem.box
        return box.clamp(box.wrap(z) if self.wrap else z)[0]

    def free(self, z: torch.Tensor, residual: torch.Tensor, jacobian: torch.Tensor) -> torch.Tensor:
        # An entry on a bound stays there when the residual's descent direction points out.
        return ~self.problem.box.pushed_out(z, -matvec(jacobian.transpose(-1, -2), residual))

    def weight(self, free: torch.Tensor) -> torch.Tensor | None:
        if not self.weighted:
            return None
        return self.problem.metric_inverse * (free.unsqueeze(-1) & free.unsqueeze(-2))


def restore(
    problem: Problem, z: torch.Tensor, *, weighted: bool, max_iter: int, damping: float, tol: float, wrap: bool = True
) -> tuple[torch.Tensor, torch.Tensor, Linearization]:
    """Drive the residual to `tol` from starts z (N, d): a start onto the constraint.

    Levenberg-Marquardt (`robots.least_squares`) with the damping relative to the trace of
    A W A^T, W the inverse metric on the entries free to move (`weighted`: a start lands near
    its M-closest point) or the identity. Entries on a bound that the residual's descent
    direction pushes outward are held; entries a step pushes out of the box are clamped
    (projected LM), except periodic ones, which wrap around (this is a search for any feasible
    point, not yet a descent within one sheet of the cost), unless `wrap` is False: they are
    clamped at +-pi too (a push from a point on the task constraint, where crossing the
    half-turn would move it to the other sheet of a correlated M's cost, far costlier).
    Euclidean restorations (of samples) first try `place`.

    Returns:
        z (N, d), feasible (N,) (|c|_inf <= tol), and the linearization at z.
    """
    z = z.clone()
    if not weighted:
        # Samples land anywhere nearby: the closed form, where it applies, is exact in one step.
        z = place(problem, z, torch.zeros_like(z, dtype=torch.bool))
    z, lin, feasible = levenberg_marquardt(
        _Restoration(problem, weighted, wrap),
        z,
        problem.linearize(z).owned(),
        max_iter=max_iter,
        damping=damping,
        tol=tol,
    )
    return z, feasible, lin


def retract(
    problem: Problem, z: torch.Tensor, active: torch.Tensor, *, max_iter: int, tol: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, Linearization]:
    """Newton's method back onto c = 0 from a point near it (a trial step of the SQP).

    Rows the subchain IK can place (`place`; most trial points of jaco7 position tasks) are
    exact at once. For the others, plain minimum-norm Newton corrections dz = -A^T (A A^T)^-1 c
    on the free entries (a trace-relative 1e-12 regularises a singular A), quadratically
    convergent near the constraint; entries a correction pushes out of the box are clamped and
    join the active set.
    Rows that do not reach `tol` within `max_iter` corrections, or whose residual does not
    fall from one correction to the next, are reported infeasible (the line search then
    shortens the step).

    Returns:
        z (N, d), active (N, d), feasible (N,), and the linearization at z.
    """
    z, active = place(problem, z, active), active.clone()
    lin = problem.linearize(z).owned()
    todo = torch.arange(len(problem), device=z.device)
    part = lin
    previous = torch.full((len(problem),), torch.inf, dtype=z.dtype, device=z.device)
    for _ in range(max_iter):
        norm = part.residual.abs().amax(-1)
        # A row whose residual stops falling has failed. (Not "halving": a collision contact
        # whose row joins between two corrections, `contacts.LIFT_OFF`, slows one of them.)
        far = (norm > tol) & (norm < previous)
        if not far.any():
            break
        keep = far.nonzero().squeeze(-1)
        todo, part, previous = todo[keep], part.take(keep), norm[keep]
        # A fixed, trace-relative 1e-12 damping only regularises a singular A.
        step = damped_step(part.jacobian * (~active[todo]).unsqueeze(-2), part.residual, 1e-12, relative=True)
        sub = problem.take(todo)
        trial, clamped = sub.box.clamp(z[todo] + step)
        z[todo] = trial
        active[todo] = active[todo] | clamped
        part = sub.linearize(trial)
        lin.put_(todo, part)
    return z, active, lin.residual.abs().amax(-1) <= tol, lin


def closest(problem: Problem, z: torch.Tensor, *, max_iter: int) -> torch.Tensor:
    """Newton's method on f(z) = |c(q_start + z)|^2 / 2 within the box, from z (N, d): the closest point.

    Where c = 0 is out of reach, LM's Gauss-Newton model J^T J misses the curvature that a
    residual of ~1 m brings (sum_k c_k d2c_k/dq2) and converges slowly, some 1e-5 m short near
    a stretched arm; Newton with the full Hessian, its eigenvalues made positive (|lambda|,
    floored), converges quadratically. Entries on a bound that the gradient pushes outward are
    held; a step is halved until f falls (up to 10 times), and rows stop when none does.
    """
    z = z.clone()
    todo = torch.arange(len(z), device=z.device)
    for _ in range(max_iter):
        if len(todo) == 0:
            break
        sub = problem.take(todo)
        box, x = sub.box, z[todo]
        lin = sub.linearize(x)
        gradient = matvec(lin.jacobian.transpose(-1, -2), lin.residual)
        hessian = lin.jacobian.transpose(-1, -2) @ lin.jacobian
        curvature = lin.hessian(lin.residual)
        if curvature is not None:
            hessian = hessian + curvature
        free = ~box.pushed_out(x, -gradient)
        values, vectors = torch.linalg.eigh(on_free(hessian, free))
        floor = 1e-12 * values.abs().amax(-1, keepdim=True).clamp_min(1e-300)
        inverse = vectors @ torch.diag_embed(1 / torch.maximum(values.abs(), floor)) @ vectors.transpose(-1, -2)
        step = -matvec(inverse, gradient * free) * free
        size = lin.residual.square().sum(-1)
        better = torch.zeros_like(size, dtype=torch.bool)
        for _ in range(10):
            pending = (~better).nonzero().squeeze(-1)
            if len(pending) == 0:
                break
            part = sub.take(pending)
            trial = part.box.clamp(part.box.wrap(x[pending] + step[pending]))[0]
            lower = part.linearize(trial).residual.square().sum(-1) < size[pending]
            x[pending[lower]] = trial[lower]
            better[pending[lower]] = True
            step = step / 2
        z[todo] = x
        todo = todo[better]
    return z
