"""Per-problem bounds on the difference z = q - q_start, and the moves that respect them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from metriclearn.robots import Robot, wrap_angle
from metriclearn.robots.branch import branch_bounds

__all__ = ["Box", "PERIODIC_MARGIN"]

#: How far inside -pi a periodic difference's lower bound lies (radians).
PERIODIC_MARGIN = 1e-11


@dataclass(frozen=True)
class Box:
    """lower <= z <= upper, (N, d) each.

    A limited joint's bounds are its limits minus the start; a continuous joint's are -pi and
    pi, the range of its wrapped difference (-pi a hair inside, since it wraps to +pi), so that
    the cost z^T M z is one smooth quadratic over the box (the wrapped cost jumps at a
    half-turn for a correlated M).

    >>> from metriclearn import robots
    >>> box = Box.around(robots.load("planar3"), torch.zeros(1, 3, dtype=torch.float64))
    >>> box.upper    # pi for the continuous shoulder, the elbow's and wrist's upper limits
    tensor([[3.1416, 6.1087, 5.2360]], dtype=torch.float64)
    """

    lower: torch.Tensor
    upper: torch.Tensor
    periodic: torch.Tensor

    @staticmethod
    def around(robot: Robot, q_start: torch.Tensor, keep_branch: bool = False) -> Box:
        """The box of z for starts q_start (N, d); `periodic` (d,) marks the continuous joints.

        With `keep_branch` the elbow's bounds are those of the start's branch (`branch_bounds`).
        """
        periodic = robot.continuous.to(q_start.device)
        limits = (
            branch_bounds(robot, q_start)
            if keep_branch
            else (robot.lower.to(q_start.device), robot.upper.to(q_start.device))
        )
        # -pi itself wraps to +pi, the other sheet: the lower bound stays a hair inside.
        lower = torch.where(periodic, -math.pi + PERIODIC_MARGIN, limits[0] - q_start)
        upper = torch.where(periodic, math.pi, limits[1] - q_start)
        return Box(lower, upper, periodic)

    def take(self, index: torch.Tensor) -> Box:
        return Box(self.lower[index], self.upper[index], self.periodic)

    def wrap(self, z: torch.Tensor) -> torch.Tensor:
        """z with the periodic entries wrapped back into (-pi, pi] (the same configuration)."""
        return torch.where(self.periodic, wrap_angle(z), z)

    def clamp(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """z clamped into the box, and which entries were moved: ((N, d), bool (N, d))."""
        clamped = torch.minimum(torch.maximum(z, self.lower), self.upper)
        return clamped, clamped != z

    def at_bound(self, z: torch.Tensor) -> torch.Tensor:
        """Which entries sit on a bound: bool (N, d)."""
        return (z <= self.lower) | (z >= self.upper)

    def at_upper(self, z: torch.Tensor) -> torch.Tensor:
        """Whether the nearer bound is the upper one: bool (N, d)."""
        return z - self.lower > self.upper - z

    def pushed_out(self, z: torch.Tensor, descent: torch.Tensor) -> torch.Tensor:
        """Entries on a bound that the descent direction (N, d) points out of the box: held there, bool (N, d)."""
        return self.at_bound(z) & torch.where(self.at_upper(z), descent > 0, descent < 0)

    def step_to_boundary(
        self, z: torch.Tensor, dz: torch.Tensor, free: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The largest alpha <= 1 keeping z + alpha dz in the box along the free entries.

        Returns alpha (N,) and the blocking entry (bool (N, d), empty where alpha = 1).
        """
        moving = free & (dz != 0)
        room = torch.where(dz > 0, self.upper - z, self.lower - z)
        ratio = torch.where(moving, room / torch.where(moving, dz, 1.0), torch.inf).clamp_min(0.0)
        alpha, first = ratio.min(-1)
        alpha = alpha.clamp_max(1.0)
        blocking = torch.zeros_like(free)
        blocked = (alpha < 1.0).nonzero().squeeze(-1)
        blocking[blocked, first[blocked]] = True
        return alpha, blocking

    def snap(self, z: torch.Tensor, entries: torch.Tensor) -> torch.Tensor:
        """z with `entries` (bool (N, d)) set exactly to their nearer bound."""
        return torch.where(entries, torch.where(self.at_upper(z), self.upper, self.lower), z)
