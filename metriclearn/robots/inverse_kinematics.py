"""Batched position inverse kinematics (Levenberg-Marquardt on the end-effector error)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = ["damped_least_squares"]


def damped_least_squares(
    robot: Robot, target: torch.Tensor, q0: torch.Tensor, max_iter: int = 200, tol: float = 1e-12
) -> tuple[torch.Tensor, torch.Tensor]:
    """Solve end_effector(q) = target from seeds q0, keeping q inside the joint limits.

    Each problem has its own damping, lowered after an accepted step and raised after a
    rejected one, so near a solution the step becomes Gauss-Newton (quadratic convergence to
    `tol`). Iterates are projected onto the limit box (continuous joints wrapped): a projected
    method, so a target reachable only outside the limits is reported as not converged.

    Args:
        target: (..., workspace_dim); q0: (..., dof); the batch shapes broadcast.
    Returns:
        q (..., dof), converged bool (...).
    """
    shape = torch.broadcast_shapes(target.shape[:-1], q0.shape[:-1])
    target = target.expand(*shape, target.shape[-1])
    q = _project(robot, q0.expand(*shape, robot.dof).clone())
    err = robot.end_effector(q) - target
    cost = (err * err).sum(-1)
    damping = torch.full(shape, 1e-2, dtype=q.dtype, device=q.device)
    eye = torch.eye(target.shape[-1], dtype=q.dtype, device=q.device)
    for _ in range(max_iter):
        active = cost > tol * tol
        if not active.any():
            break
        jac = robot.jacobian(q)
        system = jac @ jac.transpose(-1, -2) + damping[..., None, None] * eye
        step = -(jac.transpose(-1, -2) @ torch.linalg.solve(system, err.unsqueeze(-1))).squeeze(-1)
        q_new = _project(robot, q + step)
        err_new = robot.end_effector(q_new) - target
        cost_new = (err_new * err_new).sum(-1)
        accept = active & (cost_new < cost)
        q = torch.where(accept.unsqueeze(-1), q_new, q)
        err = torch.where(accept.unsqueeze(-1), err_new, err)
        cost = torch.where(accept, cost_new, cost)
        damping = torch.where(accept, damping * 0.1, damping * 10).clamp(1e-15, 1e6)
    return q, cost <= tol * tol


def _project(robot: Robot, q: torch.Tensor) -> torch.Tensor:
    lower, upper, free = (x.to(q.device) for x in (robot.lower, robot.upper, robot.continuous))
    return torch.where(free, robot.wrap(q), torch.minimum(torch.maximum(q, lower), upper))
