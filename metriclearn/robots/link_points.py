"""The robot's link points (`Robot.points`) and their Jacobians, in closed form.

The collision constraints of the projection (`metriclearn.constraints.clearance`) need every capsule end
and its derivative in q at each SQP iterate. For a revolute joint i with world axis z_i
through origin o_i, a point p carried by the links after joint i moves as

    dp/dq_i = z_i x (p - o_i),

and not at all with the joints after it. Point frame f of the chain (`Robot.point_frames`) is
the base for f = 0, joint f's origin for 1 <= f <= dof (moved by joints 1 .. f - 1) and the end
effector for f = dof + 1 (moved by every joint). Checked against autograd through the
pytorch-kinematics chain in the tests.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("jaco7")
>>> links = link_points(arm, torch.zeros(7, dtype=torch.float64))
>>> links.points.shape, links.jacobian.shape
(torch.Size([9, 3]), torch.Size([9, 3, 7]))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.kinematics import ChainKinematics, EndEffectorState, _cross

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = ["LinkPoints", "link_points", "frame_points"]


@dataclass(frozen=True)
class LinkPoints:
    """points (..., P, k), jacobian (..., P, k, dof); for second derivatives the world joint
    axes (..., dof, 3) of a 3-D chain, or for a planar one lever (..., P, dof, k) = p - o_i
    (zero for joints that do not move the point)."""

    points: torch.Tensor
    jacobian: torch.Tensor | None
    axes: torch.Tensor | None
    lever: torch.Tensor | None

    def state(self, point: int) -> EndEffectorState:
        """Point `point`'s position, Jacobian and curvature data as an `EndEffectorState` (e.g. the
        end effector's, `Robot.end_effector_point`: a task constraint then need not compute it again)."""
        lever = None if self.lever is None else self.lever[..., point, :, :]
        return EndEffectorState(self.points[..., point, :], self.jacobian[..., point, :, :], self.axes, lever)

    def curvature(self, rows: torch.Tensor, point: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """sum_k w_k d2 p_k / dq2 of point `point` (M,) of configurations `rows` (M,) of a flat
        batch, weights (M, k): (M, dof, dof) (`EndEffectorState.weighted_hessian`)."""
        state = EndEffectorState(
            self.points[rows, point],
            self.jacobian[rows, point],
            None if self.axes is None else self.axes[rows],
            None if self.lever is None else self.lever[rows, point],
        )
        return state.weighted_hessian(weights)


def link_points(robot: Robot, q: torch.Tensor, jacobian: bool = True) -> LinkPoints:
    """Link points in `Robot.points`' order, their Jacobians and what their curvature needs
    (without `jacobian`: the points only, the other fields None)."""
    return frame_points(robot, q, robot.point_frames, None, jacobian)


def frame_points(
    robot: Robot, q: torch.Tensor, frames: torch.Tensor, offsets: torch.Tensor | None, jacobian: bool = True
) -> LinkPoints:
    """Points fixed in chain frames `frames` (P,) (`Robot.frame_names` indices) at `offsets` (P, k)
    in those frames (None: their origins), as `link_points` gives `Robot.points`.

    A point of link f (1 <= f <= dof) moves with joints 1 .. f (its frame turns with joint f; the
    frame's origin, on joint f's axis, does not move with it); the base's (f = 0) with none; the
    end effector's frame (f = dof + 1) takes its origin only.
    """
    kin, dof, batch = robot.kinematics, robot.dof, q.shape[:-1]
    frames = frames.to(q.device)
    if isinstance(kin, ChainKinematics):
        *joints, (tip, _) = kin.frames(q, turned=True)
        origins = torch.stack([o.expand(*batch, 3) for o, _, _ in joints], dim=-2)  # (..., dof, 3)
        axes = torch.stack([z.expand(*batch, 3) for _, (_, _, z), _ in joints], dim=-2)
        columns = [torch.stack([x, y, z.expand_as(x)], dim=-2) for _, _, (x, y, z) in joints]
        tip = tip.expand(*batch, 3)
    else:
        lx, ly = kin.link_vectors(q)
        chain = torch.stack([lx.cumsum(-1), ly.cumsum(-1)], dim=-1)  # o_1 .. o_dof, tip
        origins, tip, axes = chain[..., :dof, :], chain[..., dof, :], None
        theta = torch.cumsum(q + kin.yaw.to(q.device), dim=-1)
        c, s = torch.cos(theta), torch.sin(theta)
        columns = list(torch.stack([torch.stack([c, s], -1), torch.stack([-s, c], -1)], dim=-2).unbind(-3))
    base = torch.zeros_like(tip)
    every = torch.cat([base.unsqueeze(-2), origins, tip.unsqueeze(-2)], dim=-2)  # frame f -> row f
    points = every[..., frames, :]
    if offsets is not None:
        offsets = offsets.to(device=q.device, dtype=q.dtype)
        if bool((offsets[frames == dof + 1] != 0).any()):
            raise MetricLearnError(f"{robot.name}: a point in the end effector's frame has an offset; expected none")
        eye = torch.eye(tip.shape[-1], dtype=q.dtype, device=q.device).expand(*batch, -1, -1)
        rotations = torch.stack([eye, *columns, eye], dim=-3)  # (..., dof + 2, k, k): rows are the frame's axes
        points = points + (offsets.unsqueeze(-1) * rotations[..., frames, :, :]).sum(-2)
    if not jacobian:
        return LinkPoints(points, None, None, None)
    lever = points.unsqueeze(-2) - origins.unsqueeze(-3)  # (..., P, dof, k)
    if axes is None:
        turned = torch.stack([-lever[..., 1], lever[..., 0]], dim=-1)  # z x v in the plane
    else:
        turned = _cross(axes.unsqueeze(-3).expand_as(lever), lever)
    # Joint i (0-based) moves a point of frame f when i < f (every joint for the tip); at the
    # origin of frame f, joint f's column is z x 0 = 0.
    moved_by = frames.clamp_max(dof)
    mask = (torch.arange(dof, device=q.device) < moved_by.unsqueeze(-1)).unsqueeze(-1).to(turned.dtype)  # (P, dof, 1)
    jacobian = (turned * mask).transpose(-1, -2)
    return LinkPoints(points, jacobian, axes, lever * mask if axes is None else None)
