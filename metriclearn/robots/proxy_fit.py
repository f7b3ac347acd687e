"""Fitting a `CollisionProxy` to a robot's link meshes (offline: `scripts/fit_collision_proxy.py`).

Each part (`PARTS`: a chain link's own meshes, or some of the fingers fixed to the hand) is
covered by a few capsules fixed in its chain link's frame. The part's triangles are split among
its capsules, and each capsule's radius is the largest distance from its segment of the
vertices of the triangles it holds. A capsule is convex, so a triangle whose three vertices it
contains lies inside it: the proxy contains every triangle of the mesh, not only its vertices.

A capsule's segment minimises its volume (pi r^2 L + 4/3 pi r^3, r the largest distance of its
vertices) by Nelder-Mead from the vertices' principal axis; the triangles are split first in
equal slabs along the part's principal axis, then given to the capsule that needs the least
growth to hold them, a few rounds (the split of least total volume is kept). Ends are rounded
to 0.01 mm and radii rounded up to 0.1 mm, after the radius is measured from the rounded ends.
Everything is deterministic.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from metriclearn.robots.link_meshes import Fingers, fixed_transform, robot_meshes
from metriclearn.robots.robot import Robot

__all__ = [
    "Part",
    "PARTS",
    "FittedCapsule",
    "link_frame_meshes",
    "segment_distances",
    "fit_capsule",
    "fit_proxy",
    "proxy_data",
]

ROUNDS = 6


@dataclass(frozen=True)
class Part:
    """Meshed links (`fnmatch` patterns) held by `count` capsules of chain link `link`."""

    link: str
    meshes: tuple[str, ...]
    count: int


def _arm(hand: tuple[Part, ...]) -> tuple[Part, ...]:
    counts = {"base_link": 1, "joint_1_link": 1, "joint_2_link": 2, "joint_3_link": 2, "joint_4_link": 2}
    counts |= {"joint_5_link": 1, "joint_6_link": 1}
    return tuple(Part(link, (link,), n) for link, n in counts.items()) + hand


#: The parts and capsule counts per gripper state: the closed fingers meet on the hand's axis and
#: share its capsules; the open ones spread, one capsule each.
PARTS = {
    Fingers.NONE: _arm((Part("joint_7_link", ("joint_7_link",), 2),)),
    Fingers.CLOSED: _arm((Part("joint_7_link", ("joint_7_link", "finger_*"), 3),)),
    Fingers.OPEN: _arm(
        (Part("joint_7_link", ("joint_7_link",), 2),)
        + tuple(Part("joint_7_link", (f"finger_{n}_link", f"finger_tip_{n}_link"), 1) for n in (1, 2, 3))
    ),
}


@dataclass(frozen=True)
class FittedCapsule:
    """A capsule in chain link `link`'s frame: ends a, b (3,) and radius."""

    link: str
    a: np.ndarray
    b: np.ndarray
    radius: float


def link_frame_meshes(robot: Robot) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each meshed link's (vertices (V, 3), faces (F, 3)) in its chain link's frame (a finger's in the hand's)."""
    by_name = {link.link: link for link in robot.mesh_links}
    out = {}
    for mesh in robot_meshes(robot):
        link, transform = by_name[mesh.link], np.eye(4)
        while link.parent is not None:
            transform = fixed_transform(link.origins).numpy() @ transform
            link = by_name[link.parent]
        vertices = mesh.vertices.numpy() @ transform[:3, :3].T + transform[:3, 3]
        out[mesh.link] = (vertices, mesh.faces.numpy())
    return out


def segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of points (n, 3) from the segment a-b."""
    u = b - a
    t = np.clip((points - a) @ u / max(float(u @ u), 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - a - t[:, None] * u, axis=-1)


def _volume(x: np.ndarray, points: np.ndarray) -> float:
    a, b = x[:3], x[3:]
    r = segment_distances(points, a, b).max()
    return float(np.pi * r**2 * np.linalg.norm(b - a) + 4.0 / 3.0 * np.pi * r**3)


def _axis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    center = points.mean(0)
    _, _, vt = np.linalg.svd(points - center, full_matrices=False)
    return center, vt[0]


def fit_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The segment (a, b) of the least-volume capsule around points (n, 3), from their principal axis."""
    center, axis = _axis(points)
    t = (points - center) @ axis
    r = np.linalg.norm(points - center - t[:, None] * axis, axis=-1).max()
    low, high = t.min() + r, t.max() - r
    if low > high:
        low = high = (t.min() + t.max()) / 2
    start = np.concatenate([center + low * axis, center + high * axis])
    best = minimize(
        _volume, start, args=(points,), method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-7, "fatol": 1e-12}
    )
    x = best.x if best.fun <= _volume(start, points) else start
    return x[:3], x[3:]


def _rounded(link: str, vertices: np.ndarray, a: np.ndarray, b: np.ndarray) -> FittedCapsule:
    a, b = np.round(a, 5), np.round(b, 5)
    radius = float(np.ceil(segment_distances(vertices, a, b).max() * 1e4 + 1e-9) / 1e4)
    return FittedCapsule(link, a, b, radius)


def _fit_part(link: str, vertices: np.ndarray, faces: np.ndarray, count: int) -> list[FittedCapsule]:
    """`count` capsules holding every triangle (faces (F, 3) into vertices (V, 3)) whole."""
    corners = vertices[faces]  # (F, 3, 3)
    center, axis = _axis(vertices)
    along = (corners.mean(1) - center) @ axis
    edges = np.linspace(along.min(), along.max(), count + 1)
    group = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, count - 1)
    best, best_volume = None, np.inf
    for _ in range(ROUNDS):
        groups = [np.unique(faces[group == c]) for c in range(count)]
        if any(len(g) == 0 for g in groups):
            break
        segments = [fit_capsule(vertices[g]) for g in groups]
        capsules = [_rounded(link, vertices[g], a, b) for g, (a, b) in zip(groups, segments)]
        volume = sum(np.pi * c.radius**2 * np.linalg.norm(c.b - c.a) + 4 / 3 * np.pi * c.radius**3 for c in capsules)
        if volume < best_volume:
            best, best_volume = capsules, volume
        # Each triangle to the capsule it needs least growth of.
        need = np.stack(
            [segment_distances(corners.reshape(-1, 3), c.a, c.b).reshape(-1, 3).max(-1) - c.radius for c in capsules]
        )
        group = need.argmin(0)
    return best


def fit_proxy(robot: Robot) -> list[FittedCapsule]:
    """The capsules of `robot`'s proxy for its gripper state (`PARTS`), in part order."""
    meshes = link_frame_meshes(robot)
    capsules = []
    for part in PARTS[robot.fingers]:
        names = [name for name in meshes if any(fnmatch.fnmatchcase(name, p) for p in part.meshes)]
        vertices, faces, offset = [], [], 0
        for name in names:
            v, f = meshes[name]
            vertices.append(v)
            faces.append(f + offset)
            offset += len(v)
        capsules += _fit_part(part.link, np.vstack(vertices), np.vstack(faces), part.count)
    return capsules


def proxy_data(robot: Robot) -> dict:
    """`fit_proxy`'s capsules as `collision_proxy.load_proxy` reads them: two points per capsule."""
    capsules = fit_proxy(robot)
    points = [{"link": c.link, "xyz": [float(x) for x in end]} for c in capsules for end in (c.a, c.b)]
    return {
        "robot": robot.name,
        "fingers": str(robot.fingers),
        "written_by": "scripts/fit_collision_proxy.py",
        "points": points,
        "capsules": [{"ends": [2 * i, 2 * i + 1], "radius": c.radius} for i, c in enumerate(capsules)],
    }
