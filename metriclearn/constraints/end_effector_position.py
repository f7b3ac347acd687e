"""`EndEffectorPosition`: the end effector at a target point (the paper's reaching tasks)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from metriclearn.constraints.constraint import Constraint, Linearization, Placement, as_parameter
from metriclearn.errors import MetricLearnError
from metriclearn.robots import Robot
from metriclearn.robots.kinematics import EndEffectorState
from metriclearn.robots.subchain_ik import SubchainIK, subchain_iks

__all__ = ["EndEffectorPosition"]


@dataclass(frozen=True, eq=False)
class EndEffectorPosition(Constraint):
    """c(q) = end_effector(q) - target: 2-D for planar3, 3-D for jaco7.

    Args:
        target: (..., workspace_dim) in metres; leading dimensions batch problems.

    >>> from metriclearn import robots
    >>> arm = robots.load("planar3")
    >>> c = EndEffectorPosition([1.0, 0.5])
    >>> c.residual(arm, torch.tensor([0.0, 3.14159265358979, 3.14159265358979], dtype=torch.float64))
    tensor([ 1.4000, -0.5000], dtype=torch.float64)
    """

    target: torch.Tensor
    name: ClassVar[str] = "end_effector_position"
    event_dims: ClassVar[dict[str, int]] = {"target": 1}

    def __post_init__(self):
        target = as_parameter(self.target, f"{self.name}: target", "[1.0, 0.5] (planar3) or [0.3, 0.2, 0.5] (jaco7)")
        if target.ndim == 0:
            raise MetricLearnError(
                f"{self.name}: target = {self.target!r} is a scalar; expected a point (..., 2) or (..., 3)"
            )
        object.__setattr__(self, "target", target)

    def check(self, robot: Robot) -> None:
        k = robot.workspace_dim
        if self.target.shape[-1] != k:
            axes = "(x, y)" if k == 2 else "(x, y, z)"
            raise MetricLearnError(
                f"{self.name}: target has shape {tuple(self.target.shape)}; expected (..., {k}) for {robot.name}'s {axes} workspace"
            )

    def size(self, robot: Robot) -> int:
        return robot.workspace_dim

    def position_target(self) -> torch.Tensor:
        return self.target

    def placements(self, robot: Robot) -> list[Placement]:
        """The robot's closed-form subchain IKs, longest lever first (jaco7: joints 2-4, then 4-6)."""
        return [Placement(ik.joints, _nearest_on(ik)) for ik in subchain_iks(robot)]

    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        state = robot.kinematics(q, second_order) if kinematics is None else kinematics
        selector = torch.eye(robot.workspace_dim, dtype=q.dtype, device=q.device) if second_order else None
        return Linearization(state.position - self.target, state.jacobian, state if second_order else None, selector)


def _nearest_on(ik: SubchainIK):
    def place(q: torch.Tensor, constraint: EndEffectorPosition) -> tuple[torch.Tensor, torch.Tensor]:
        return ik.nearest(q, constraint.target)

    return place
