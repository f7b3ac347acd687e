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

__all__ = ["JointSpec", "Origin", "origin_matrix", "matrix_origin"]

#: A URDF origin: (xyz, rpy).
Origin = tuple[tuple[float, float, float], tuple[float, float, float]]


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


def matrix_origin(transform: torch.Tensor) -> Origin:
    """The URDF origin (xyz, rpy) of a (4, 4) rigid transform, the inverse of `origin_matrix` (pitch in (-pi/2, pi/2)).

    >>> xyz, rpy = matrix_origin(origin_matrix((0.1, 0.2, 0.3), (0.4, -0.5, 0.6)))
    >>> [round(v, 12) for v in xyz + rpy]
    [0.1, 0.2, 0.3, 0.4, -0.5, 0.6]
    """
    m = transform.tolist()
    roll = math.atan2(m[2][1], m[2][2])
    pitch = math.atan2(-m[2][0], math.hypot(m[2][1], m[2][2]))
    yaw = math.atan2(m[1][0], m[0][0])
    return (m[0][3], m[1][3], m[2][3]), (roll, pitch, yaw)
