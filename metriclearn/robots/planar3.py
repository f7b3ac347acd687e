"""The planar 3-DOF arm of the paper: shoulder absolute, elbow and wrist relative, pi = straight."""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.joints import JointSpec
from metriclearn.robots.robot import Robot, wrap_angle

__all__ = [
    "PlanarArm",
    "planar3",
    "DEFAULT_LINK_LENGTHS",
    "ELBOW_LIMITS",
    "WRIST_LIMITS",
    "ArcEnd",
    "COS_ROUNDOFF",
]

DEFAULT_LINK_LENGTHS = (1.0, 0.9, 0.5)
#: The elbow may fold to within 10 degrees of either side; the wrist bends at most 120 degrees.
ELBOW_LIMITS = (math.pi / 18, 2 * math.pi - math.pi / 18)
WRIST_LIMITS = (math.pi / 3, 5 * math.pi / 3)
#: Half the clearance kept between the upper arm and the hand.
LINK_RADIUS = 0.025


class ArcEnd(IntEnum):
    """How an arc of the solution curve ends (`PlanarArm.hand_angle_arcs`)."""

    #: at an elbow limit
    LIMIT = 0
    #: where the two elbow branches meet (the elbow straight)
    JUNCTION = 1
    #: where psi reaches 0 or pi and the arc goes on as the other side's
    CONTINUATION = 2


#: How far past +-1 a cosine of the reachability tests may lie from round-off alone. A target
#: at full reach (the arm straight) computes cosines of 1 + a few 1e-16; read as out of reach,
#: it had no solution curve at all. Clamping such a cosine moves the wrist by at most
#: l1 l2 COS_ROUNDOFF / |wrist| (< 1e-13 m).
COS_ROUNDOFF = 1e-13


class PlanarArm(Robot):
    """Three revolute joints about z in the x-y plane.

    q = (shoulder, elbow, wrist): the shoulder is the first link's absolute angle (a full turn,
    continuous, its differences wrapped to (-pi, pi]); the elbow and wrist are relative, pi
    meaning straight, elbow < pi the paper's "left arm" branch. Link lengths default to
    `DEFAULT_LINK_LENGTHS`. `shoulder_limits=(lower, upper)`, within [-pi, pi], makes the shoulder
    a limited joint instead: the paper's arm appears to be one ("avoids joint limits in all 3
    joints"); ``robots.load("planar3", shoulder_limits=...)`` or a dataset's
    ``robot_options: {shoulder_limits: [lower, upper]}`` builds it.

    >>> arm = planar3()
    >>> arm.end_effector(torch.tensor([0.0, math.pi, math.pi], dtype=torch.float64))
    tensor([2.4000, 0.0000], dtype=torch.float64)
    """

    def __init__(
        self, link_lengths: Sequence[float] = DEFAULT_LINK_LENGTHS, shoulder_limits: Sequence[float] | None = None
    ):
        lengths = tuple(float(x) for x in link_lengths)
        if len(lengths) != 3 or not all(math.isfinite(x) and x > 0 for x in lengths):
            raise MetricLearnError(f"planar3: link_lengths={tuple(link_lengths)!r}; expected three positive lengths")
        self.link_lengths = lengths
        self.shoulder_limits = None if shoulder_limits is None else _shoulder_limits(shoulder_limits)
        l1, l2, l3 = lengths
        shoulder = (-math.pi, math.pi, True) if self.shoulder_limits is None else (*self.shoulder_limits, False)
        joints = [
            JointSpec("shoulder", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), shoulder[0], shoulder[1], continuous=shoulder[2]),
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
        and two-link inverse kinematics gives the two elbow branches (the wrist point, its bend
        and its direction are shared by them).

        Args:
            target: (..., 2); phi: (...,); the batch shapes broadcast.
        Returns:
            q (..., 2, 3) with branch 0 elbow < pi and branch 1 elbow > pi, and valid (..., 2):
            the wrist point is reachable and q lies within the joint limits. Entries that are
            not valid hold finite but meaningless numbers.

        >>> arm = planar3()
        >>> target = torch.tensor([1.9, 0.0], dtype=torch.float64)
        >>> q, valid = arm.ik_curve(target, torch.tensor(0.0, dtype=torch.float64))   # the hand along +x
        >>> q.round(decimals=4), valid                                                # elbow bent right, left
        (tensor([[ 0.6953,  1.6542,  3.9337],
                [-0.6953,  4.6290,  2.3495]], dtype=torch.float64), tensor([True, True]))
        >>> bool((arm.end_effector(q) - target).norm(dim=-1).max() < 1e-12)
        True
        """
        target = self.validated(target, "target", 2)
        l1, l2, l3 = self.link_lengths
        wx = target[..., 0] - l3 * torch.cos(phi)
        wy = target[..., 1] - l3 * torch.sin(phi)
        cos_bend = (wx * wx + wy * wy - (l1 * l1 + l2 * l2)) / (2 * l1 * l2)
        reachable = cos_bend.abs() <= 1.0 + COS_ROUNDOFF
        cos_bend = cos_bend.clamp(-1.0, 1.0)  # feeds acos only; `reachable` reports
        bend = torch.acos(cos_bend)
        toward = torch.atan2(wy, wx)
        offset = torch.atan2(l2 * torch.sin(bend), l1 + l2 * cos_bend)
        sign = torch.tensor([-1.0, 1.0], dtype=bend.dtype, device=bend.device)  # elbow = pi + sign * bend
        shoulder = toward.unsqueeze(-1) - sign * offset.unsqueeze(-1)
        beta = sign * bend.unsqueeze(-1)
        q = torch.stack(
            [wrap_angle(shoulder), math.pi + beta, math.pi + wrap_angle(phi.unsqueeze(-1) - shoulder - beta)], dim=-1
        )
        return q, reachable.unsqueeze(-1) & self.within_limits(q)

    def hand_angle_arcs(self, target: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Where the wrist point of `ik_curve` is reachable with the elbow within its limits.

        |target - l3 u(phi)|^2 = r^2 + l3^2 - 2 l3 r cos(psi), psi = phi - atan2(target), must lie
        between the squared wrist distances that the elbow's limits allow, so the hand angle
        reaches atan2(target) +- psi for psi in [psi_lo, psi_hi]: four arcs, two sides times two
        elbow branches. An arc ends (`ArcEnd`) where the branches meet (the elbow straight,
        JUNCTION), at an elbow limit (LIMIT), or where psi reaches 0 or pi and the arc goes on as
        the other side's (CONTINUATION).

        Args:
            target: (N, 2).
        Returns:
            psi_lo, psi_hi, reachable and the end types lo_end, hi_end (`ArcEnd` values), each (N,).

        >>> psi_lo, psi_hi, reachable, lo_end, hi_end = planar3().hand_angle_arcs(torch.tensor([[1.9, 0.0]], dtype=torch.float64))
        >>> bool(reachable), lo_end.item() == ArcEnd.CONTINUATION, hi_end.item() == ArcEnd.JUNCTION
        (True, True, True)
        """
        l1, l2, l3 = self.link_lengths
        lower, upper = float(self.lower[1]), float(self.upper[1])
        # The elbow bend |elbow - pi| allowed by the limits, and the wrist distances it gives.
        bend_min = 0.0 if lower <= math.pi <= upper else min(abs(lower - math.pi), abs(upper - math.pi))
        bend_max = min(math.pi, max(abs(lower - math.pi), abs(upper - math.pi)))
        wrist_far2 = l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(bend_min)
        wrist_near2 = l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(bend_max)
        r = target.norm(dim=-1)
        denominator = (2 * l3 * r).clamp_min(1e-300)
        cos_min = (r * r + l3 * l3 - wrist_far2) / denominator
        cos_max = (r * r + l3 * l3 - wrist_near2) / denominator
        reachable = (cos_min <= 1.0 + COS_ROUNDOFF) & (cos_max >= -1.0 - COS_ROUNDOFF)
        continuation, junction, limit = ArcEnd.CONTINUATION, ArcEnd.JUNCTION, ArcEnd.LIMIT
        lo_end = torch.where(cos_max >= 1.0, continuation, junction if bend_max == math.pi else limit)
        hi_end = torch.where(cos_min <= -1.0, continuation, junction if bend_min == 0.0 else limit)
        return torch.acos(cos_max.clamp(-1.0, 1.0)), torch.acos(cos_min.clamp(-1.0, 1.0)), reachable, lo_end, hi_end

    def stretched(self, target: torch.Tensor) -> torch.Tensor:
        """The arm straight and pointing at `target` (..., 2): q (..., 3).

        For a target beyond `reach` (l1 + l2 + l3) it is the one configuration that comes
        closest: every other end-effector position lies inside the circle of radius `reach`, and
        of its points the one toward the target is nearest to it (residual |target| - reach).

        >>> q = planar3().stretched(torch.tensor([3.0, 3.0], dtype=torch.float64))
        >>> q / math.pi
        tensor([0.2500, 1.0000, 1.0000], dtype=torch.float64)
        """
        target = self.validated(target, "target", 2)
        heading = torch.atan2(target[..., 1], target[..., 0])
        return torch.stack([heading, torch.full_like(heading, math.pi), torch.full_like(heading, math.pi)], dim=-1)


def _shoulder_limits(limits: Sequence[float]) -> tuple[float, float]:
    try:
        lower, upper = (float(x) for x in limits)
    except (TypeError, ValueError):
        lower = upper = math.nan
    if not -math.pi <= lower < upper <= math.pi:
        raise MetricLearnError(
            f"planar3: shoulder_limits={limits!r}; expected [lower, upper] with -pi <= lower < upper <= pi (radians)"
        )
    return lower, upper


def planar3(
    link_lengths: Sequence[float] = DEFAULT_LINK_LENGTHS, shoulder_limits: Sequence[float] | None = None
) -> PlanarArm:
    """The planar 3-DOF arm (see `PlanarArm`); `shoulder_limits` makes its shoulder a limited joint.

    >>> arm = planar3(shoulder_limits=(-math.pi / 2, math.pi / 2))
    >>> bool(arm.continuous[0]), arm.lower[0].item() == -math.pi / 2
    (False, True)
    """
    return PlanarArm(link_lengths, shoulder_limits)
