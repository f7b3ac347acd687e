"""The planar 3-DOF arm of the paper: shoulder absolute, elbow and wrist relative, pi = straight."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.robot import Robot, wrap_angle
from metriclearn.robots.joints import JointSpec

__all__ = ["PlanarArm", "planar3", "DEFAULT_LINK_LENGTHS", "ELBOW_LIMITS", "WRIST_LIMITS"]

DEFAULT_LINK_LENGTHS = (1.0, 0.9, 0.5)
#: The elbow may fold to within 10 degrees of either side; the wrist bends at most 120 degrees.
ELBOW_LIMITS = (math.pi / 18, 2 * math.pi - math.pi / 18)
WRIST_LIMITS = (math.pi / 3, 5 * math.pi / 3)
#: Half the clearance kept between the upper arm and the hand.
LINK_RADIUS = 0.025


class PlanarArm(Robot):
    """Three revolute joints about z in the x-y plane.

    q = (shoulder, elbow, wrist): the shoulder is the first link's absolute angle (a full turn,
    continuous); the elbow and wrist are relative, pi meaning straight, elbow < pi the paper's
    "left arm" branch. Link lengths default to `DEFAULT_LINK_LENGTHS`.

    >>> arm = planar3()
    >>> arm.end_effector(torch.tensor([0.0, math.pi, math.pi], dtype=torch.float64))
    tensor([2.4000, 0.0000], dtype=torch.float64)
    """

    def __init__(self, link_lengths: Sequence[float] = DEFAULT_LINK_LENGTHS):
        lengths = tuple(float(x) for x in link_lengths)
        if len(lengths) != 3 or not all(math.isfinite(x) and x > 0 for x in lengths):
            raise MetricLearnError(f"planar3: link_lengths={tuple(link_lengths)!r}; expected three positive lengths")
        self.link_lengths = lengths
        l1, l2, l3 = lengths
        joints = [
            JointSpec("shoulder", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), -math.pi, math.pi, continuous=True),
            # The yaw of -pi makes q = pi the straight configuration, as in the paper.
            JointSpec("elbow", (l1, 0.0, 0.0), (0.0, 0.0, -math.pi), *ELBOW_LIMITS),
            JointSpec("wrist", (l2, 0.0, 0.0), (0.0, 0.0, -math.pi), *WRIST_LIMITS),
        ]
        radius = LINK_RADIUS
        super().__init__(
            "planar3",
            joints,
            end_effector=((l3, 0.0, 0.0), (0.0, 0.0, 0.0)),
            workspace_dim=2,
            capsules=[(0, 1, radius), (1, 2, radius), (2, 3, radius)],
            collision_pairs=[(0, 2)],
            point_frames=[1, 2, 3, 4],
        )

    def ik_curve(self, target: torch.Tensor, phi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The solution set of end_effector(q) = target, parameterised by the hand's angle.

        For a hand angle phi (the third link's absolute direction) the wrist point is fixed,
        and two-link inverse kinematics gives the two elbow branches.

        Args:
            target: (..., 2); phi: (...,); the batch shapes broadcast.
        Returns:
            q (..., 2, 3) with branch 0 elbow < pi and branch 1 elbow > pi, and valid (..., 2):
            the wrist point is reachable and q lies within the joint limits. Entries that are
            not valid hold finite but meaningless numbers.
        """
        target = self._check(target, "target", 2)
        l1, l2, l3 = self.link_lengths
        target, phi = torch.broadcast_tensors(target, phi.unsqueeze(-1))
        phi = phi[..., 0]
        wx = target[..., 0] - l3 * torch.cos(phi)
        wy = target[..., 1] - l3 * torch.sin(phi)
        cos_bend = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        reachable = cos_bend.abs() <= 1.0
        bend = torch.acos(cos_bend.clamp(-1.0, 1.0))  # the clamp only feeds acos; `reachable` reports
        branches = []
        for beta in (-bend, bend):  # elbow = pi + beta: beta < 0 is the elbow < pi branch
            theta1 = torch.atan2(wy, wx) - torch.atan2(l2 * torch.sin(beta), l1 + l2 * torch.cos(beta))
            theta2 = theta1 + beta
            q = torch.stack([wrap_angle(theta1), math.pi + beta, math.pi + wrap_angle(phi - theta2)], dim=-1)
            branches.append(q)
        q = torch.stack(branches, dim=-2)
        valid = reachable.unsqueeze(-1) & self.within_limits(q)
        return q, valid


def planar3(link_lengths: Sequence[float] = DEFAULT_LINK_LENGTHS) -> PlanarArm:
    """The planar 3-DOF arm (see `PlanarArm`)."""
    return PlanarArm(link_lengths)
