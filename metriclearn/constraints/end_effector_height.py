"""`EndEffectorHeight`: the end effector at a height (the paper's Fig. 2 task)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from metriclearn.constraints.constraint import Constraint, Linearization, as_parameter
from metriclearn.robots import Robot
from metriclearn.robots.kinematics import EndEffectorState

__all__ = ["EndEffectorHeight"]


@dataclass(frozen=True, eq=False)
class EndEffectorHeight(Constraint):
    """c(q) = end_effector(q)[up] - height, one residual entry.

    "Up" is the workspace's last axis: z for jaco7 (metres above the base), y for planar3 (the
    arm moves in the x-y plane, so its height is the y coordinate).

    Args:
        height: (...,) in metres.

    >>> from metriclearn import robots
    >>> arm = robots.load("planar3")
    >>> EndEffectorHeight(0.5).residual(arm, torch.tensor([0.0, 3.14159265358979, 3.14159265358979], dtype=torch.float64))
    tensor([-0.5000], dtype=torch.float64)
    """

    height: torch.Tensor
    name: ClassVar[str] = "end_effector_height"
    event_dims: ClassVar[dict[str, int]] = {"height": 0}

    def __post_init__(self):
        object.__setattr__(
            self, "height", as_parameter(self.height, f"{self.name}: height", "0.5 or a (...,) tensor of heights")
        )

    def check(self, robot: Robot) -> None:
        """Every robot has an up axis; nothing to check."""

    def size(self, robot: Robot) -> int:
        return 1

    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        state = robot.kinematics(q, second_order) if kinematics is None else kinematics
        up = robot.workspace_dim - 1
        residual = state.position[..., up : up + 1] - self.height.unsqueeze(-1)
        selector = torch.eye(robot.workspace_dim, dtype=q.dtype, device=q.device)[up : up + 1] if second_order else None
        return Linearization(residual, state.jacobian[..., up : up + 1, :], state if second_order else None, selector)
