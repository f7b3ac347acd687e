"""Closed-form batched end-effector kinematics to second order, from a robot's joint table.

The projection solver evaluates positions, Jacobians and Lagrangian Hessians of millions of
configurations; pytorch-kinematics' general path (`Robot.end_effector`, `Robot.jacobian`, the
reference these closed forms are tested against) is several times slower per configuration.
`kinematics(robot)` (= `Robot.kinematics`) is built once per robot definition.

For a revolute joint i with world axis z_i through origin o_i and end effector p:
    dp/dq_i = z_i x (p - o_i),    d2p/dq_i dq_j = z_i x (z_j x (p - o_j))  for i <= j.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.cache import RobotCache
from metriclearn.robots.joints import origin_matrix

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = [
    "EndEffectorState",
    "ChainKinematics",
    "PlanarKinematics",
    "kinematics",
    "serial_joints",
    "coefficients",
    "combine",
]


@dataclass(frozen=True)
class EndEffectorState:
    """Position, Jacobian and what the second derivatives need, at a batch of configurations.

    position (..., k), jacobian (..., k, dof); for a 3-D chain `axes` (..., dof, 3), the world
    joint axes (None unless second order was asked for); for a planar chain, whose axes are all
    z, `lever` (..., dof, k) = p - o_i instead. The solver gathers and scatters states row by
    row, so they carry only what `weighted_hessian` reads.
    """

    position: torch.Tensor
    jacobian: torch.Tensor
    axes: torch.Tensor | None
    lever: torch.Tensor | None

    def take(self, index: torch.Tensor) -> EndEffectorState:
        """Rows `index` of a flat state."""
        return EndEffectorState(*(None if x is None else x[index] for x in self._fields()))

    def owned(self) -> EndEffectorState:
        """A copy whose tensors may be written in place (see `put_`)."""
        return EndEffectorState(*(None if x is None else x.clone() for x in self._fields()))

    def put_(self, index: torch.Tensor, part: EndEffectorState) -> None:
        """Write `part` into rows `index`, in place."""
        for mine, theirs in zip(self._fields(), part._fields()):
            if mine is not None:
                mine[index] = theirs

    def _fields(self) -> tuple:
        return (self.position, self.jacobian, self.axes, self.lever)

    def weighted_hessian(self, weights: torch.Tensor) -> torch.Tensor:
        """sum_k w_k d2 p_k / dq dq: weights (..., k) -> (..., dof, dof), symmetric.

        >>> from metriclearn import robots
        >>> q = torch.tensor([0.0, 3.0, 3.0], dtype=torch.float64)
        >>> state = kinematics(robots.load("planar3"))(q, second_order=True)
        >>> state.weighted_hessian(torch.tensor([1.0, 0.0], dtype=torch.float64)).shape   # d2 x / dq2
        torch.Size([3, 3])
        """
        if self.axes is None:
            # Planar: z x (z x v) = -v, so entry (i, j) is -w . lever_max(i, j).
            s = -(self.lever * weights.unsqueeze(-2)).sum(-1)
            dof = s.shape[-1]
            upper = torch.arange(dof, device=s.device)
            index = torch.maximum(upper[:, None], upper[None, :])
            return s[..., index]
        # w . (z_i x W_j) = W_j . (w x z_i) with W_j = z_j x lever_j, the Jacobian's column j.
        u = _cross(weights.unsqueeze(-2).expand_as(self.axes), self.axes)
        g = u @ self.jacobian
        upper = torch.triu(g)
        return upper + torch.triu(g, 1).transpose(-1, -2)


def serial_joints(robot: Robot) -> tuple[list[torch.Tensor], torch.Tensor]:
    """The joint origins in chain order and the fixed end-effector origin, all (4, 4), from the joint table."""
    return [origin_matrix(spec.xyz, spec.rpy) for spec in robot.joints], origin_matrix(*robot.end_effector_origin)


class ChainKinematics:
    """Serial chain of revolute joints about their local z axes, in 3-D.

    A frame is kept as its three world columns; a fixed joint origin combines them with
    constant coefficients (zero terms skipped, unit ones added without a product) and a joint
    angle rotates the first two. Batched 3x3 products would cost several times more.

    >>> from metriclearn import robots
    >>> kin = ChainKinematics(robots.load("jaco7"))
    >>> kin(torch.zeros(5, 7, dtype=torch.float64)).position.shape
    torch.Size([5, 3])
    """

    def __init__(self, robot: Robot):
        if robot.workspace_dim != 3:
            raise MetricLearnError(
                f"{robot.name}: ChainKinematics is 3-D; this workspace has {robot.workspace_dim} dimensions"
            )
        moving, tip = serial_joints(robot)
        # Per joint: each new column and the offset as coefficients of the parent frame's columns.
        self.rotations = [[coefficients(m[:3, k]) for k in range(3)] for m in moving]
        self.offsets = [coefficients(m[:3, 3]) for m in moving]
        self.tip = coefficients(tip[:3, 3])

    def __call__(self, q: torch.Tensor, second_order: bool = False) -> EndEffectorState:
        """q (..., dof) -> EndEffectorState (axes kept only for second_order)."""
        batch = q.shape[:-1]
        *joints, (tip, _) = self.frames(q)
        axes = torch.stack([z.expand(*batch, 3) for _, (_, _, z) in joints], dim=-2)
        origins = torch.stack([origin.expand(*batch, 3) for origin, _ in joints], dim=-2)
        tip = tip.expand(*batch, 3)
        lever = tip.unsqueeze(-2) - origins
        return EndEffectorState(tip, _cross(axes, lever).transpose(-1, -2), axes if second_order else None, None)

    def position(self, q: torch.Tensor) -> torch.Tensor:
        """The end effector's position alone, without the Jacobian: q (..., dof) -> (..., 3)."""
        *_, (tip, _) = self.frames(q)
        return tip.expand(*q.shape[:-1], 3)

    def frames(self, q: torch.Tensor, turned: bool = False) -> Iterator[tuple]:
        """Each joint's world origin and frame columns (x, y, z) before its rotation, then the tip's
        (origin, columns); with `turned`, each joint's also with its columns after its rotation
        (origin, before, after).

        Lazy: a caller that needs only the first joints' frames stops early. Tensors (..., 3),
        or (3,) where the frame does not depend on q yet (broadcasting batches them).
        """
        eye = torch.eye(3, dtype=q.dtype, device=q.device)
        columns = (eye[0], eye[1], eye[2])  # the base frame
        position = torch.zeros(3, dtype=q.dtype, device=q.device)
        cos, sin = torch.cos(q).unsqueeze(-1), torch.sin(q).unsqueeze(-1)
        for i, (rotation, offset) in enumerate(zip(self.rotations, self.offsets)):
            position = position + combine(columns, offset)
            x, y, z = (combine(columns, column) for column in rotation)
            if turned:
                columns = _turn((x, y, z), cos[..., i, :], sin[..., i, :])
                yield position, (x, y, z), columns
            else:
                yield position, (x, y, z)
                columns = _turn((x, y, z), cos[..., i, :], sin[..., i, :])
        yield position + combine(columns, self.tip), columns


def _turn(columns: tuple[torch.Tensor, ...], c: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """A frame's columns (x, y, z) turned about its z by the angle of cosine c and sine s."""
    x, y, z = columns
    return (x * c + y * s, y * c - x * s, z)


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a x b along the last dimension, componentwise (cheaper than torch.linalg.cross on (N, 7, 3))."""
    ax, ay, az = a.unbind(-1)
    bx, by, bz = b.unbind(-1)
    return torch.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], dim=-1)


def coefficients(vector: torch.Tensor) -> tuple[float, float, float]:
    """A constant vector's entries as Python floats (for `combine`), with the ~6e-17 that cos(pi/2) leaves in a URDF's rpy made exactly zero."""
    return tuple(0.0 if abs(v) < 1e-15 else v for v in vector.tolist())


def combine(columns: tuple[torch.Tensor, ...], weights: tuple[float, ...]) -> torch.Tensor:
    """sum_k weights[k] * columns[k], skipping zeros and multiplying only by non-units (URDF frames are mostly axis-aligned)."""
    total = None
    for column, a in zip(columns, weights):
        if a == 0.0:
            continue
        term = column if a == 1.0 else -column if a == -1.0 else a * column
        total = term if total is None else total + term
    return torch.zeros_like(columns[0]) if total is None else total


class PlanarKinematics:
    """Serial chain of revolute joints about z whose origins all lie in the x-y plane.

    The joint angles add up: the frame after joint i points along theta_i = sum (yaw_k + q_k).

    >>> import math
    >>> from metriclearn import robots
    >>> kin = PlanarKinematics(robots.load("planar3"))
    >>> kin(torch.tensor([0.0, math.pi, math.pi], dtype=torch.float64)).position   # straight along x
    tensor([2.4000, 0.0000], dtype=torch.float64)
    """

    def __init__(self, robot: Robot):
        moving, tip = serial_joints(robot)
        if not all(_is_planar(m) for m in moving + [tip]):
            raise MetricLearnError(f"{robot.name}: joint origins leave the x-y plane; use ChainKinematics")
        self.yaw = torch.tensor([float(torch.atan2(m[1, 0], m[0, 0])) for m in moving], dtype=torch.float64)
        # Link vectors in the frame they hang from: joint 1's origin from the base, then each
        # joint's origin (and finally the tip) from the previous joint frame.
        self.links = torch.stack([m[:2, 3] for m in moving] + [tip[:2, 3]])

    def __call__(self, q: torch.Tensor, second_order: bool = False) -> EndEffectorState:
        """q (..., dof) -> EndEffectorState (planar states need no axes for second order)."""
        lx, ly = self.link_vectors(q)
        # lever_i = p - o_i = sum of the links after joint i's origin.
        lever_x = lx.flip(-1).cumsum(-1).flip(-1)[..., 1:]
        lever_y = ly.flip(-1).cumsum(-1).flip(-1)[..., 1:]
        position = torch.stack([lx.sum(-1), ly.sum(-1)], dim=-1)
        jacobian = torch.stack([-lever_y, lever_x], dim=-2)
        return EndEffectorState(position, jacobian, None, torch.stack([lever_x, lever_y], dim=-1))

    def position(self, q: torch.Tensor) -> torch.Tensor:
        """The end effector's position alone, without the Jacobian: q (..., dof) -> (..., 2)."""
        lx, ly = self.link_vectors(q)
        return torch.stack([lx.sum(-1), ly.sum(-1)], dim=-1)

    def link_vectors(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The links in the world frame, base to joint 1's origin first, the last ending at the tip:
        x and y components (..., dof + 1) each (their running sums are the joint origins and the tip)."""
        theta = torch.cumsum(q + self.yaw.to(q.device), dim=-1)
        c, s = torch.cos(theta), torch.sin(theta)
        links = self.links.to(q.device)
        # The first link hangs from the unrotated base; link i + 1 from the frame after joint i.
        lx = torch.cat([links[0, 0].expand(*q.shape[:-1], 1), c * links[1:, 0] - s * links[1:, 1]], dim=-1)
        ly = torch.cat([links[0, 1].expand(*q.shape[:-1], 1), s * links[1:, 0] + c * links[1:, 1]], dim=-1)
        return lx, ly


def _is_planar(origin: torch.Tensor) -> bool:
    return bool(
        origin[2, 3] == 0
        and torch.allclose(origin[2, :3], torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), atol=1e-15)
    )


def _build(robot: Robot) -> ChainKinematics | PlanarKinematics:
    return PlanarKinematics(robot) if robot.workspace_dim == 2 else ChainKinematics(robot)


#: The robot's closed-form kinematics (planar for 2-D workspaces), built once per robot definition.
kinematics: RobotCache[ChainKinematics | PlanarKinematics] = RobotCache(_build)
