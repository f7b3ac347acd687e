"""The joint table a robot is defined by: one revolute joint about its local z axis per row.

The project's URDFs (`urdf_writer`), its pytorch-kinematics chains (`chain`) and its closed-form
kinematics (`kinematics`) are all built from the same table of numbers, so they cannot disagree.

>>> spec = JointSpec("elbow", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1, 6.0)
>>> origin_matrix(spec.xyz, spec.rpy)[:3, 3]
tensor([1., 0., 0.], dtype=torch.float64)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

__all__ = ["JointSpec", "origin_matrix"]


@dataclass(frozen=True)
class JointSpec:
    """One revolute joint about its local z axis.

    `xyz`/`rpy` place the joint frame in its parent's frame (URDF convention, rpy = fixed-axis
    x-y-z). `lower`/`upper` are the limits; for a continuous joint they are the wrap range.
    """

    name: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    lower: float
    upper: float
    continuous: bool = False


def origin_matrix(xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> torch.Tensor:
    """The float64 (4, 4) transform of a URDF origin: T = [Rz(y) Ry(p) Rx(r) | xyz]."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return torch.tensor(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, xyz[0]],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, xyz[1]],
            [-sp, cp * sr, cp * cr, xyz[2]],
            [0.0, 0.0, 0.0, 1.0],
        ],
        dtype=torch.float64,
    )
