"""Batched position inverse kinematics within the joint limits, by damped least squares.

end_effector(q) = target is solved from seeds by `least_squares.levenberg_marquardt` on the
robot's closed-form kinematics (`Robot.kinematics`: position and Jacobian in one pass, tested
against pytorch-kinematics' chain), each iterate projected onto the limit box (continuous joints
wrapped): a target reachable only outside the limits is reported as not converged.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("planar3")
>>> target = torch.tensor([1.0, 0.8], dtype=torch.float64)
>>> q, converged = damped_least_squares(arm, target, arm.sample(4, torch.Generator().manual_seed(0)))
>>> converged                            # seeds 1 and 3 stall with the elbow on a limit
tensor([ True, False,  True, False])
>>> float((arm.end_effector(q[converged]) - target).norm(dim=-1).max()) <= 1e-12
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from metriclearn.geometry.shapes import broadcast_shapes
from metriclearn.robots.least_squares import levenberg_marquardt

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = ["damped_least_squares"]


@dataclass
class _Evaluation:
    """end_effector(q) - target (N, k) and the position Jacobian (N, k, d)."""

    residual: torch.Tensor
    jacobian: torch.Tensor

    def take(self, index: torch.Tensor) -> _Evaluation:
        return _Evaluation(self.residual[index], self.jacobian[index])

    def put_(self, index: torch.Tensor, part: _Evaluation) -> None:
        self.residual[index], self.jacobian[index] = part.residual, part.jacobian


@dataclass(frozen=True)
class _PositionIK:
    """The `least_squares.LeastSquares` of end_effector(q) = target for N (target, seed) rows."""

    robot: Robot
    target: torch.Tensor

    def take(self, index: torch.Tensor) -> _PositionIK:
        return _PositionIK(self.robot, self.target[index])

    def linearize(self, q: torch.Tensor) -> _Evaluation:
        state = self.robot.kinematics(q)
        return _Evaluation(state.position - self.target, state.jacobian)

    def project(self, q: torch.Tensor) -> torch.Tensor:
        robot = self.robot
        lower, upper, free = (x.to(q.device) for x in (robot.lower, robot.upper, robot.continuous))
        return torch.where(free, robot.wrap(q), torch.minimum(torch.maximum(q, lower), upper))

    def free(self, q: torch.Tensor, residual: torch.Tensor, jacobian: torch.Tensor) -> None:
        return None

    def weight(self, free: None) -> None:
        return None


def damped_least_squares(
    robot: Robot, target: torch.Tensor, q0: torch.Tensor, max_iter: int = 200, tol: float = 1e-12
) -> tuple[torch.Tensor, torch.Tensor]:
    """Solve end_effector(q) = target from seeds q0, keeping q inside the joint limits.

    The damping starts at 1e-2 (absolute) for every row, so near a solution the steps become
    Gauss-Newton and converge quadratically to |end_effector(q) - target| <= tol.

    Args:
        target: (..., workspace_dim); q0: (..., dof); the batch shapes broadcast.
    Returns:
        q (..., dof), converged bool (...).
    """
    shape = broadcast_shapes(target.shape[:-1], q0.shape[:-1])
    problem = _PositionIK(robot, target.expand(*shape, target.shape[-1]).reshape(-1, target.shape[-1]))
    q = problem.project(q0.expand(*shape, robot.dof).reshape(-1, robot.dof).clone())
    q, _, converged = levenberg_marquardt(
        problem,
        q,
        problem.linearize(q),
        max_iter=max_iter,
        damping=1e-2,
        tol=tol,
        norm=2,
        relative=False,
        max_damping=1e6,
    )
    return q.reshape(*shape, robot.dof), converged.reshape(shape)
