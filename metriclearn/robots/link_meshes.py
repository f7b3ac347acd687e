"""The robot's link meshes (Kinova's, vendored by `kinova_files`) and where they are for a configuration.

A robot built with meshes (jaco7) lists its `MeshedLink`s: the chain's links (the base and the
seven joint links, each Kinova's link mesh with its actuator's ring) and, per the gripper state
`Fingers`, the three fingers' proximal and distal links, fixed to the hand at the state's joint
angles. `robot_meshes` reads them as `LinkMesh`es (vertices in the link's own frame); `posed_vertices`
places them with the robot's own forward kinematics (`Robot.frame_transforms`). The fingers add
links to `Robot.urdf`, to these meshes and to the hand's capsules of the collision proxy
(`Robot.proxy`, fitted per state): the chain, its degrees of freedom and the drawings' capsules
(`Robot.points`, `Robot.capsules`) are the same in every state.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("jaco7", fingers="open")
>>> [mesh.link for mesh in robot_meshes(arm)][:3], len(robot_meshes(arm))
(['base_link', 'joint_1_link', 'joint_2_link'], 14)
>>> posed = posed_vertices(arm, torch.zeros(5, 7, dtype=torch.float64))
>>> tip = posed["finger_tip_1_link"]
>>> tip.shape[0], tip.shape[-1], tip.dtype
(5, 3, torch.float64)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots.joints import Origin, origin_matrix
from metriclearn.robots.kinova_files import MESH_FOLDER
from metriclearn.robots.stl import read_stl

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = [
    "Fingers",
    "MeshedLink",
    "LinkMesh",
    "mesh_file",
    "robot_meshes",
    "posed_vertices",
    "fixed_transform",
    "link_transforms",
]


class Fingers(str, Enum):
    """The gripper's state (a string enum, as StrEnum on Python 3.11): no fingers, closed, or open.

    The joint angles of each state are `jaco7.FINGER_ANGLES`.
    """

    NONE = "none"
    CLOSED = "closed"
    OPEN = "open"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class MeshedLink:
    """A link that carries meshes: a link of the chain (`parent` None), or one fixed to `parent`.

    `meshes` name vendored files (`mesh_file`), in the link's frame; `origins` place a fixed link's
    frame in its parent's, (xyz, rpy) pairs composed in order (a finger's mounting, then its angle about z).
    """

    link: str
    meshes: tuple[str, ...]
    parent: str | None = None
    origins: tuple[Origin, ...] = ()


@dataclass(frozen=True)
class LinkMesh:
    """One link's mesh: vertices (V, 3) float64 in the link's frame and triangles (F, 3) int64 into them."""

    link: str
    vertices: torch.Tensor
    faces: torch.Tensor


def mesh_file(name: str):
    """The path of the vendored mesh `name` (binary STL)."""
    return MESH_FOLDER / f"{name}.stl"


@cache
def _read(name: str) -> tuple[np.ndarray, np.ndarray]:
    path = mesh_file(name)
    if not path.is_file():
        raise MetricLearnError(
            f"mesh {name!r}: no file {path}; expected the vendored meshes (scripts/vendor_kinova.py)"
        )
    return read_stl(path.read_bytes(), str(path))


def _merged(link: MeshedLink) -> LinkMesh:
    vertices, faces, offset = [], [], 0
    for name in link.meshes:
        v, f = _read(name)
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return LinkMesh(link.link, torch.from_numpy(np.vstack(vertices)), torch.from_numpy(np.vstack(faces)))


def robot_meshes(robot: Robot) -> tuple[LinkMesh, ...]:
    """The robot's link meshes, in `robot.mesh_links` order (fingers per `robot.fingers`)."""
    if not robot.mesh_links:
        raise MetricLearnError(f"robot {robot.name!r} has no meshes; expected a robot built with them (jaco7)")
    return tuple(_merged(link) for link in robot.mesh_links)


def fixed_transform(origins: tuple[Origin, ...]) -> torch.Tensor:
    """The float64 (4, 4) product of URDF origins, in order."""
    transform = torch.eye(4, dtype=torch.float64)
    for xyz, rpy in origins:
        transform = transform @ origin_matrix(xyz, rpy)
    return transform


def link_transforms(robot: Robot, q: torch.Tensor) -> dict[str, torch.Tensor]:
    """Each meshed link's frame in the base frame: (..., 4, 4) per link name."""
    frames = robot.frame_transforms(q)
    names = robot.frame_names
    placed: dict[str, torch.Tensor] = {}
    for link in robot.mesh_links:
        if link.parent is None:
            placed[link.link] = frames[..., names.index(link.link), :, :]
        else:
            placed[link.link] = placed[link.parent] @ fixed_transform(link.origins).to(frames.device)
    return placed


def posed_vertices(robot: Robot, q: torch.Tensor) -> dict[str, torch.Tensor]:
    """The meshes' vertices in the base frame for configurations q (..., dof): (..., V, 3) float64 per link."""
    transforms = link_transforms(robot, q)
    posed = {}
    for mesh in robot_meshes(robot):
        transform = transforms[mesh.link]
        vertices = mesh.vertices.to(transform.device)
        posed[mesh.link] = vertices @ transform[..., :3, :3].transpose(-1, -2) + transform[..., None, :3, 3]
    return posed
