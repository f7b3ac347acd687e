"""Closed-form position IK of three consecutive joints, the others held (jaco7's joints 2-4 and 4-6).

Where joint a + 1's axis meets joint a's axis at a right angle, at a point P (jaco7: joints 2
and 3 at the shoulder, joints 4 and 5 at the wrist), the end effector's distance from P
depends on joints a + 2 onwards only. With every joint but a, a + 1, a + 2 held, the position
IK is then solved in closed form, with up to four solutions:

- joint a + 2 from |p - P| = |t - P|, an equation A cos q + B sin q = E (two roots);
- joints a + 1 and a from rotating the resulting vector onto t - P about two perpendicular
  intersecting axes (Paden-Kahan subproblem 2: two solutions).

The projection solver uses it to put starts and trial points exactly onto a position target
in one evaluation, where Newton's method needs several evaluations of the kinematics
(`EndEffectorPosition.place`). `subchain_iks(robot)` is built once per robot definition.

>>> from metriclearn import robots
>>> [ik.joints for ik in subchain_iks(robots.load("jaco7"))], subchain_iks(robots.load("planar3"))
([(1, 2, 3), (3, 4, 5)], [])
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.cache import RobotCache
from metriclearn.robots.kinematics import ChainKinematics, coefficients, combine, kinematics, serial_joints

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = ["SubchainIK", "subchain_iks"]

#: Tolerance of the geometric conditions read from the URDF (metres, or cosines).
GEOMETRY_TOL = 1e-12
#: `subchain_iks` keeps the triples whose joint a + 2 moves the end effector's distance from P
#: with a lever at least this fraction of the best triple's. jaco7's joints (1, 2, 3) have a
#: lever of 0.41 m and (3, 4, 5) of 0.31 m; (2, 3, 4) and (0, 1, 2) have 0.011 m and 0.0016 m,
#: and from uniform configurations their distance equation rarely has a root: not worth an
#: evaluation.
LEVER_FRACTION = 0.1


class SubchainIK:
    """Position IK of joints (a, a + 1, a + 2) of a serial chain with the others held.

    `joints` = (a, a + 1, a + 2), 0-based. Raises MetricLearnError if the chain lacks the structure
    (`subchain_iks` finds the triples that have it).

    >>> from metriclearn import robots
    >>> arm = robots.load("jaco7")
    >>> ik = SubchainIK(arm, 1)
    >>> q = torch.tensor([[0.3, 2.5, -0.4, 2.0, 0.7, 3.5, 0.0]], dtype=torch.float64)
    >>> moved, found = ik.nearest(q + 0.01, arm.end_effector(q))   # joints 2-4 back onto the target
    >>> bool(found), (moved - (q + 0.01)).abs().amax(-1) > 0.0, float((arm.end_effector(moved) - arm.end_effector(q)).norm()) < 1e-12
    (True, tensor([True]), True)
    """

    def __init__(self, robot: Robot, a: int):
        moving, tip = serial_joints(robot)
        if not 0 <= a <= len(moving) - 3:
            raise MetricLearnError(f"{robot.name}: joint {a} has no two joints after it")
        inner, outer = moving[a + 1], moving[a + 2]
        k, offset = inner[:3, 2], inner[:3, 3]
        # In joint a's frame: joint a + 1's axis k must be perpendicular to e_z and meet it at
        # P = mu e_z; joint a + 1's origin then lies at mu e_z + lam k.
        if abs(float(k[2])) > GEOMETRY_TOL or abs(float(offset[0] * k[1] - offset[1] * k[0])) > GEOMETRY_TOL:
            raise MetricLearnError(
                f"{robot.name}: joint {a + 1}'s axis does not meet joint {a}'s axis at a right angle"
            )
        e_z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
        self.mu = float(offset[2])
        # w = h + R_outer Rz(q_{a+2}) s: the end effector from P in joint a + 1's rotated frame.
        h = outer[:3, 3] + float(offset @ k) * e_z
        g = outer[:3, :3].T @ h
        if float(g[:2].norm()) <= GEOMETRY_TOL:
            raise MetricLearnError(
                f"{robot.name}: joint {a + 2} does not change the end effector's distance from joint {a}'s axis"
            )
        self.robot, self.joints = robot, (a, a + 1, a + 2)
        self.kinematics = kinematics(robot)
        self.k, self.m = coefficients(k), coefficients(torch.linalg.cross(e_z, k))
        self.inner = _rows(inner[:3, :3])
        self.h, self.h2, self.g = coefficients(h), float(h @ h), coefficients(g)
        #: How strongly joint a + 2 changes that distance (metres): the better conditioned, the larger.
        self.lever = float(g[:2].norm())
        self.outer = _rows(outer[:3, :3])
        # The end effector in joint a + 2's rotated frame, built backwards from the tip.
        self.suffix = [(coefficients(m[:3, 3]), _rows(m[:3, :3])) for m in moving[a + 3 :]]
        self.tip = coefficients(tip[:3, 3])

    def nearest(self, q: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q (N, dof) with `joints` moved to the solution on q's branches: found (N,) where it exists.

        The branches are those of q's own joint values: the root of joint a + 2 on the same
        side of the equation's phase, and the shoulder solution on the same side of the plane
        that joint a + 1's rotation sweeps (the nearest solution unless q lies near a branch
        point). Each joint changes by its wrapped difference, so the result is the
        representative closest to q.
        """
        a, b, c = self.joints
        d, s, phase, spread, reach = self._distance_equation(q, target)
        elbow = phase + torch.copysign(spread, _turn(q[:, c] - phase))
        x = self._shoulder_vector(elbow, s)
        # The side of joint a + 1's rotation that q's value of it puts the end effector on.
        cos, sin = torch.cos(q[:, b]), torch.sin(q[:, b])
        side = torch.where(combine(x, self.m) * cos - x[2] * sin >= 0, 1.0, -1.0)
        outer, inner, meets = self._shoulder(d, s, elbow, side, x)
        moved = q.clone()
        for joint, value in zip(self.joints, (outer, inner, elbow)):
            moved[:, joint] = q[:, joint] + _turn(value - q[:, joint])
        return moved, reach & meets

    def _distance_equation(self, q: torch.Tensor, target: torch.Tensor) -> tuple:
        """t - P in joint a's frame (3 x (N,)), the end effector in joint a + 2's (3 x (N,)), and
        joint a + 2's roots phase +- spread of A cos + B sin = E, which exist where `reach` (N,)."""
        a = self.joints[0]
        origin, frame = next(itertools.islice(self.kinematics.frames(q), a, None))
        to_target = target - origin
        ones = to_target.new_ones(3)
        d = [(column * to_target) @ ones for column in frame]  # @ ones: cheaper than torch's sum over 3 entries
        d[2] = d[2] - self.mu
        s = self._suffix(q)
        gx, gy, gz = self.g
        cos_part, sin_part = gx * s[0] + gy * s[1], gy * s[0] - gx * s[1]
        rhs = (
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - self.h2 - (s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        ) / 2 - gz * s[2]
        ratio = rhs / torch.hypot(cos_part, sin_part)
        return d, s, torch.atan2(sin_part, cos_part), torch.acos(ratio), ratio.abs() <= 1.0

    def _shoulder(self, d: list, s: list, elbow: torch.Tensor, side: torch.Tensor, x: list | None = None) -> tuple:
        """Joints a and a + 1 rotating x onto t - P, on `side` (+-1, (N,)): values and whether they exist.

        c = kx k + d_z e_z + side gamma m is where joint a + 1 must turn x to; joint a then turns c onto d.
        """
        x = self._shoulder_vector(elbow, s) if x is None else x
        kx, xm, xz = combine(x, self.k), combine(x, self.m), x[2]
        gamma2 = d[0] * d[0] + d[1] * d[1] - kx * kx
        sg = side * gamma2.clamp_min(0.0).sqrt()
        inner = torch.atan2(d[2] * xm - sg * xz, d[2] * xz + sg * xm)
        cx, cy = kx * self.k[0] + sg * self.m[0], kx * self.k[1] + sg * self.m[1]
        outer = torch.atan2(cx * d[1] - cy * d[0], cx * d[0] + cy * d[1])
        return outer, inner, gamma2 >= 0

    def _suffix(self, q: torch.Tensor) -> list[torch.Tensor]:
        """The end effector in joint a + 2's rotated frame: components (N,) each."""
        v = [torch.full_like(q[:, 0], value) for value in self.tip]
        for j, (offset, rows) in zip(range(q.shape[-1] - 1, self.joints[2], -1), reversed(self.suffix)):
            v = _transform(offset, rows, _rotate_z(q[:, j], v))
        return v

    def _shoulder_vector(self, elbow: torch.Tensor, s: list[torch.Tensor]) -> list[torch.Tensor]:
        """x = R_inner w: the end effector from P in joint a's rotated frame, joint a + 1 at zero."""
        w = _transform(self.h, self.outer, _rotate_z(elbow, s))
        return [combine(w, row) for row in self.inner]


def _turn(x: torch.Tensor) -> torch.Tensor:
    """x - 2 pi k nearest zero (in [-pi, pi]): the shortest turn; cheaper than `wrap_angle`'s remainder."""
    return x - (2 * math.pi) * torch.round(x / (2 * math.pi))


def _rows(matrix: torch.Tensor) -> list[tuple[float, float, float]]:
    return [coefficients(row) for row in matrix]


def _rotate_z(angle: torch.Tensor, v: list[torch.Tensor]) -> list[torch.Tensor]:
    c, s = torch.cos(angle), torch.sin(angle)
    return [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]


def _transform(offset: tuple[float, ...], rows: list[tuple[float, ...]], v: list[torch.Tensor]) -> list[torch.Tensor]:
    """offset + R v with R given by its rows of coefficients."""
    return [combine(v, row) + o if o else combine(v, row) for o, row in zip(offset, rows)]


def _find(robot: Robot) -> list[SubchainIK]:
    found = []
    if isinstance(kinematics(robot), ChainKinematics):
        for a in range(robot.dof - 2):
            try:
                found.append(SubchainIK(robot, a))
            except MetricLearnError:
                continue
    longest = max((ik.lever for ik in found), default=0.0)
    return sorted((ik for ik in found if ik.lever >= LEVER_FRACTION * longest), key=lambda ik: -ik.lever)


#: The closed-form IKs of the robot's joint triples that have the structure, longest lever first.
#: Triples whose lever is below LEVER_FRACTION of the longest are left out; planar chains
#: (parallel axes) and chains without such a triple get none. Built once per robot definition.
subchain_iks: RobotCache[list[SubchainIK]] = RobotCache(_find)
