"""Write serial-chain URDFs from a table of joints, and read the exact origins back.

The project writes its own URDFs so that the shipped files and the float64 origins used for
kinematics come from one table of numbers.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import torch

__all__ = ["JointSpec", "serial_chain_urdf", "origins_from_urdf", "origin_matrix"]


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


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)


def serial_chain_urdf(
    robot_name: str,
    joints: list[JointSpec],
    end_effector: tuple[tuple[float, float, float], tuple[float, float, float]],
) -> str:
    """A URDF string: base_link -> one link per joint -> a fixed `end_effector` link.

    Continuous joints carry explicit `lower`/`upper` attributes: pytorch-kinematics reads a
    limit tag without them as (0, 0), and no tag at all as (-inf, inf).
    """
    root = ET.Element("robot", name=robot_name)
    ET.SubElement(root, "link", name="base_link")
    parent = "base_link"
    for spec in joints:
        child = f"{spec.name}_link"
        ET.SubElement(root, "link", name=child)
        joint = ET.SubElement(root, "joint", name=spec.name, type="continuous" if spec.continuous else "revolute")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_fmt(spec.xyz), rpy=_fmt(spec.rpy))
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=repr(spec.lower), upper=repr(spec.upper), effort="30", velocity="1")
        parent = child
    ET.SubElement(root, "link", name="end_effector")
    fixed = ET.SubElement(root, "joint", name="end_effector_joint", type="fixed")
    ET.SubElement(fixed, "parent", link=parent)
    ET.SubElement(fixed, "child", link="end_effector")
    ET.SubElement(fixed, "origin", xyz=_fmt(end_effector[0]), rpy=_fmt(end_effector[1]))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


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


def origins_from_urdf(urdf: str) -> dict[str, torch.Tensor]:
    """Child link name -> float64 (4, 4) joint origin, parsed at full precision."""
    origins = {}
    for joint in ET.fromstring(urdf).iter("joint"):
        origin = joint.find("origin")
        xyz = tuple(float(v) for v in origin.get("xyz", "0 0 0").split())
        rpy = tuple(float(v) for v in origin.get("rpy", "0 0 0").split())
        origins[joint.find("child").get("link")] = origin_matrix(xyz, rpy)
    return origins
