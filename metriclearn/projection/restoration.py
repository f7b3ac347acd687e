"""Restoration: onto c(q) = 0 moving only the free entries of z.

Levenberg-Marquardt from starts, Newton from trial points; for a position task of a robot with
a closed-form subchain IK (jaco7: joints 2-4 and 4-6), that IK first (`place`).
"""

from __future__ import annotations

import torch

from metriclearn.constraints import EndEffectorPosition
from metriclearn.constraints.base import Linearization
from metriclearn.constraints.subchain_ik import subchain_iks
from metriclearn.projection.problem import Problem

__all__ = ["restore", "retract", "place"]


def place(problem: Problem, z: torch.Tensor, held: torch.Tensor) -> torch.Tensor:
    """z (N, d) with rows put exactly onto a position constraint by the robot's subchain IKs.

    Each IK in turn (longest lever first) moves its joints to the solution on their own
    branches (`SubchainIK.nearest`), for the rows not yet placed. A row keeps its z where the
    constraint is not a position, the robot has no such IK, or for every IK one of its joints
    is `held` (bool (N, d)), no branch reaches the target or the solution leaves the box.
    """
    iks = subchain_iks(problem.robot) if isinstance(problem.constraint, EndEffectorPosition) else []
    z = z.clone()
    todo = torch.arange(len(z), device=z.device)
    for ik in iks:
        if len(todo) == 0:
            break
        part = problem.take(todo)
        q = part.q_start + z[todo]
        moved, found = ik.nearest(q, part.constraint.target)
        placed = z[todo] + (moved - q)
        ok = found & ~held[todo][:, list(ik.joints)].any(-1) & ((placed >= part.box.lower) & (placed <= part.box.upper)).all(-1)
        z[todo[ok]] = placed[ok]
        todo = todo[~ok]
    return z


def restore(
    problem: Problem,
    z: torch.Tensor,
    *,
    weighted: bool,
    max_iter: int,
    damping: float,
    tol: float,
    lin: Linearization | None = None,
) -> tuple[torch.Tensor, torch.Tensor, Linearization]:
    """Drive the residual to `tol` from starts z (N, d): a start onto the constraint.

    Each step is the damped minimum-norm correction dz = -W A^T (A W A^T + mu I)^-1 c, with W
    the inverse metric on the entries free to move (`weighted`: a start lands near its
    M-closest point) or the identity. The damping mu (relative to the trace of A W A^T) falls tenfold
    after an accepted step and rises tenfold after a rejected one: Gauss-Newton near a solution,
    short gradient-like steps near a singularity (a straight arm) or an unreachable target.
    Entries on a bound that the residual's descent direction pushes outward are held; entries
    a step pushes out of the box are clamped (projected LM), except periodic ones, which wrap
    around (this is a search for any feasible point, not yet a descent within one sheet of
    the cost). Euclidean restorations (of samples) first try `place`.

    Args:
        lin: the linearization at z, if the caller has it.
    Returns:
        z (N, d), feasible (N,) (|c|_inf <= tol), and the linearization at z.
    """
    z = z.clone()
    if not weighted and lin is None:
        # Samples land anywhere nearby: the closed form, where it applies, is exact in one step.
        z = place(problem, z, torch.zeros_like(z, dtype=torch.bool))
    lin = (problem.linearize(z) if lin is None else lin).owned()
    norm = lin.residual.norm(dim=-1)
    mu = torch.full_like(norm, damping)
    eye = torch.eye(lin.residual.shape[-1], dtype=z.dtype, device=z.device)
    todo = torch.arange(len(problem), device=z.device)
    for _ in range(max_iter):
        todo = todo[lin.residual[todo].abs().amax(-1) > tol]
        if len(todo) == 0:
            break
        sub = problem.take(todo)
        x, residual, jacobian = z[todo], lin.residual[todo], lin.jacobian[todo]
        # An entry on a bound stays there when the residual's descent direction points out.
        descent = -(jacobian.transpose(-1, -2) @ residual.unsqueeze(-1)).squeeze(-1)
        outward = sub.box.at_bound(x) & torch.where(sub.box.at_upper(x), descent > 0, descent < 0)
        free = ~outward
        jac = jacobian * free.unsqueeze(-2)
        if weighted:
            wjt = (sub.metric_inverse * (free.unsqueeze(-1) & free.unsqueeze(-2))) @ jac.transpose(-1, -2)
        else:
            wjt = jac.transpose(-1, -2)
        system = jac @ wjt
        scale = system.diagonal(dim1=-2, dim2=-1).mean(-1) + 1e-300
        system = system + (mu[todo] * scale)[:, None, None] * eye
        step = -(wjt @ torch.linalg.solve(system, residual.unsqueeze(-1))).squeeze(-1)
        trial, _ = sub.box.clamp(sub.box.wrap(x + step))
        trial_lin = sub.linearize(trial)
        trial_norm = trial_lin.residual.norm(dim=-1)
        better = trial_norm < norm[todo]
        accepted = better.nonzero().squeeze(-1)
        z[todo[accepted]] = trial[accepted]
        lin.put_(todo[accepted], trial_lin.take(accepted))
        norm[todo] = torch.where(better, trial_norm, norm[todo])
        mu[todo] = torch.where(better, mu[todo] * 0.1, mu[todo] * 10).clamp(1e-15, 1e8)
    return z, lin.residual.abs().amax(-1) <= tol, lin


def retract(problem: Problem, z: torch.Tensor, active: torch.Tensor, *, max_iter: int, tol: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, Linearization]:
    """Newton's method back onto c = 0 from a point near it (a trial step of the SQP).

    Rows the subchain IK can place (`place`; jaco7 position tasks: 75% of trial points) are
    exact at once. For the others, plain minimum-norm Newton corrections dz = -A^T (A A^T)^-1 c
    on the free entries (a trace-relative 1e-12 regularises a singular A), quadratically
    convergent near the constraint; entries a correction pushes out of the box are clamped and
    join the active set.
    Rows that do not reach `tol` within `max_iter` corrections, or whose residual does not
    halve from one correction to the next, are reported infeasible (the line search then
    shortens the step).

    Returns:
        z (N, d), active (N, d), feasible (N,), and the linearization at z.
    """
    z, active = place(problem, z, active), active.clone()
    lin = problem.linearize(z).owned()
    eye = torch.eye(lin.residual.shape[-1], dtype=z.dtype, device=z.device)
    todo = torch.arange(len(problem), device=z.device)
    part = lin
    previous = torch.full((len(problem),), torch.inf, dtype=z.dtype, device=z.device)
    for _ in range(max_iter):
        norm = part.residual.abs().amax(-1)
        # Newton near the constraint at least halves the residual; slower rows have failed.
        far = (norm > tol) & (norm < 0.5 * previous)
        if not far.any():
            break
        keep = far.nonzero().squeeze(-1)
        todo, part, previous = todo[keep], part.take(keep), norm[keep]
        jac = part.jacobian * (~active[todo]).unsqueeze(-2)
        system = jac @ jac.transpose(-1, -2)
        system = system + (1e-12 * system.diagonal(dim1=-2, dim2=-1).mean(-1) + 1e-300)[:, None, None] * eye
        step = -(jac.transpose(-1, -2) @ torch.linalg.solve(system, part.residual.unsqueeze(-1))).squeeze(-1)
        sub = problem.take(todo)
        trial, clamped = sub.box.clamp(z[todo] + step)
        z[todo] = trial
        active[todo] = active[todo] | clamped
        part = sub.linearize(trial)
        lin.put_(todo, part)
    return z, active, lin.residual.abs().amax(-1) <= tol, lin
