"""`JointValue`: one joint at a given angle (the paper's Fig. 1: the elbow at 90 degrees)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from metriclearn.constraints.constraint import Constraint, Linearization, as_parameter
from metriclearn.errors import MetricLearnError
from metriclearn.robots import Robot, wrap_angle
from metriclearn.robots.kinematics import EndEffectorState

__all__ = ["JointValue"]


@dataclass(frozen=True, eq=False)
class JointValue(Constraint):
    """c(q) = q[joint] - value; for a continuous joint the difference is wrapped to (-pi, pi].

    Args:
        joint: an index into the robot's joints or one of `robot.joint_names`.
        value: (...,) radians in the robot's convention (planar3: pi = straight).

    >>> from metriclearn import robots
    >>> arm = robots.load("planar3")
    >>> JointValue("elbow", 3.14159265358979 / 2).residual(arm, torch.full((3,), 3.14159265358979, dtype=torch.float64))
    tensor([1.5708], dtype=torch.float64)
    """

    joint: int | str
    value: torch.Tensor
    name: ClassVar[str] = "joint_value"
    event_dims: ClassVar[dict[str, int]] = {"value": 0}

    def __post_init__(self):
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, str)):
            raise MetricLearnError(f"{self.name}: joint = {self.joint!r}; expected a joint index (int) or name (str)")
        object.__setattr__(
            self, "value", as_parameter(self.value, f"{self.name}: value", "1.5708 or a (...,) tensor of angles")
        )

    def index(self, robot: Robot) -> int:
        """The joint's index in `robot`."""
        if isinstance(self.joint, str):
            if self.joint not in robot.joint_names:
                raise MetricLearnError(
                    f"{self.name}: unknown joint {self.joint!r} for {robot.name}; expected one of {list(robot.joint_names)} or an index 0..{robot.dof - 1}"
                )
            return robot.joint_names.index(self.joint)
        if not 0 <= self.joint < robot.dof:
            raise MetricLearnError(
                f"{self.name}: joint index {self.joint} out of range for {robot.name}; expected 0..{robot.dof - 1} or one of {list(robot.joint_names)}"
            )
        return self.joint

    def check(self, robot: Robot) -> None:
        self.index(robot)

    def size(self, robot: Robot) -> int:
        return 1

    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        j = self.index(robot)
        difference = q[..., j] - self.value
        if bool(robot.continuous[j]):
            difference = wrap_angle(difference)
        jacobian = torch.zeros(robot.dof, dtype=q.dtype, device=q.device)
        jacobian[j] = 1.0
        jacobian = jacobian.expand(*difference.shape, 1, robot.dof)
        return Linearization(difference.unsqueeze(-1), jacobian)
