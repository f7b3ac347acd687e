"""`Scene`: what a robot's goal must stay clear of — the base plane and obstacles.

A scene holds spheres and boxes (axis-aligned or oriented) in the robot's base frame, 3-D for
jaco7 and 2-D (circles, rectangles) for planar3, and whether the base plane bounds the
workspace (`floor`: every capsule surface at or above it, z >= 0 for the table-mounted jaco7; the
"up" axis y for planar3). The robot is its capsules (`Robot.capsules`); `metriclearn.constraints.clearance`
(with the distances of `metriclearn.geometry.obstacle_distances`) turns a robot and a scene into the inequality constraints that the question filters and the
projection share. A scene is stored with a dataset under `scene:` in metadata.yaml
(`Scene.to_dict` / `Scene.from_dict`), and `SCENES` names the shipped ones: `bookshelf`, the
paper's 7-DOF set-up ("reach for a book in the shelf"), and `table`, the base plane alone.

>>> scene = SCENES["bookshelf"]()
>>> [o.name for o in scene.obstacles][:3], scene.floor
(['shelf bottom', 'shelf board 1', 'shelf board 2'], True)
>>> Scene.from_dict(scene.to_dict()) == scene
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.obstacle_distances import box_local

__all__ = [
    "Sphere",
    "Box",
    "Scene",
    "SCENES",
    "ROBOT_SCENES",
    "robot_scene",
    "dataset_scene",
    "bookshelf",
    "table",
    "BOOKSHELF_BOOKS",
]


@dataclass(frozen=True)
class Sphere:
    """A ball (a disc in 2-D): center (k,) metres, radius > 0."""

    center: tuple[float, ...]
    radius: float
    name: str = "sphere"


@dataclass(frozen=True)
class Box:
    """A box: center (k,), half_extents (k,) > 0, rotation (k, k) from box to base frame (rows).

    Axis-aligned by default; `Box.oriented(center, half_extents, rpy=... | angle=...)` builds a
    rotated one from roll-pitch-yaw (3-D) or an angle (2-D).
    """

    center: tuple[float, ...]
    half_extents: tuple[float, ...]
    rotation: tuple[tuple[float, ...], ...] | None = None
    name: str = "box"

    def matrix(self) -> tuple[tuple[float, ...], ...]:
        """The rotation from box to base frame, (k, k) rows (the identity when axis-aligned)."""
        k = len(self.center)
        return self.rotation or tuple(tuple(float(i == j) for j in range(k)) for i in range(k))

    def signed_distance(self, p: torch.Tensor) -> torch.Tensor:
        """Signed distance of points p (..., k) to the surface (negative inside)."""
        local = (p - p.new_tensor(self.center)) @ p.new_tensor(self.matrix())
        return box_local(local, p.new_tensor(self.half_extents))[0]

    @staticmethod
    def oriented(center, half_extents, *, rpy=None, angle=None, name: str = "box") -> Box:
        """A box rotated by roll-pitch-yaw (3-D, radians, fixed axes x, y, z) or an angle (2-D)."""
        if angle is not None:
            c, s = math.cos(angle), math.sin(angle)
            rotation = ((c, -s), (s, c))
        elif rpy is not None:
            r, p, y = rpy
            cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
            rotation = (
                (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
                (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
                (-sp, cp * sr, cp * cr),
            )
        else:
            rotation = None
        return Box(tuple(map(float, center)), tuple(map(float, half_extents)), rotation, name)


Obstacle = Sphere | Box


@dataclass(frozen=True)
class Scene:
    """The base plane (`floor`) and obstacles, in the robot's base frame; `name` for the record."""

    obstacles: tuple[Obstacle, ...] = ()
    floor: bool = False
    name: str | None = None
    #: Points of interest drawn with the scene (e.g. the books of the bookshelf), never obstacles.
    targets: tuple[tuple[float, ...], ...] = field(default=(), compare=True)

    def check(self, dim: int, where: str = "scene") -> None:
        """MetricLearnError unless every obstacle is `dim`-dimensional with positive sizes."""
        for i, obstacle in enumerate(self.obstacles):
            label = f"{where}: obstacles[{i}] ({obstacle.name!r})"
            sizes = (obstacle.radius,) if isinstance(obstacle, Sphere) else obstacle.half_extents
            if len(obstacle.center) != dim or (isinstance(obstacle, Box) and len(obstacle.half_extents) != dim):
                raise MetricLearnError(
                    f"{label} is {len(obstacle.center)}-D; expected {dim}-D for this robot's workspace"
                )
            if not all(math.isfinite(x) for x in (*obstacle.center, *sizes)) or min(sizes) <= 0:
                raise MetricLearnError(
                    f"{label} has center {obstacle.center} and sizes {sizes}; expected finite values, sizes > 0"
                )

    def to_dict(self) -> dict:
        """The YAML form (metadata.yaml's `scene:`)."""
        obstacles = []
        for o in self.obstacles:
            if isinstance(o, Sphere):
                obstacles.append({"sphere": {"name": o.name, "center": list(o.center), "radius": o.radius}})
            else:
                entry = {"name": o.name, "center": list(o.center), "half_extents": list(o.half_extents)}
                if o.rotation is not None:
                    entry["rotation"] = [list(row) for row in o.rotation]
                obstacles.append({"box": entry})
        out = {"name": self.name, "floor": self.floor, "obstacles": obstacles}
        if self.targets:
            out["targets"] = [list(t) for t in self.targets]
        return out

    @staticmethod
    def from_dict(value: Mapping, where: str = "scene") -> Scene:
        """A scene from its YAML form, or a registered name (`SCENES`); MetricLearnError names the bad key."""
        if isinstance(value, str):
            if value not in SCENES:
                raise MetricLearnError(
                    f"{where}: unknown scene {value!r}; expected one of {sorted(SCENES)} or a mapping"
                )
            return SCENES[value]()
        if not isinstance(value, Mapping):
            raise MetricLearnError(f"{where} = {value!r}; expected a scene name or a mapping with floor and obstacles")
        unknown = sorted(set(value) - {"name", "floor", "obstacles", "targets"})
        if unknown:
            raise MetricLearnError(f"{where}: unknown keys {unknown}; expected name, floor, obstacles, targets")
        floor = value.get("floor", False)
        if not isinstance(floor, bool):
            raise MetricLearnError(f"{where}.floor = {floor!r}; expected true or false")
        obstacles = [_obstacle(o, f"{where}.obstacles[{i}]") for i, o in enumerate(value.get("obstacles") or [])]
        targets = tuple(tuple(_numbers(t, f"{where}.targets[{i}]")) for i, t in enumerate(value.get("targets") or []))
        return Scene(tuple(obstacles), floor, value.get("name"), targets)


def _numbers(value, where: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
    ):
        raise MetricLearnError(f"{where} = {value!r}; expected a list of numbers")
    return [float(x) for x in value]


def _obstacle(entry, where: str) -> Obstacle:
    if not isinstance(entry, Mapping) or len(entry) != 1 or next(iter(entry)) not in ("sphere", "box"):
        raise MetricLearnError(
            f"{where} = {entry!r}; expected {{sphere: {{center, radius}}}} or {{box: {{center, half_extents[, rotation]}}}}"
        )
    kind, spec = next(iter(entry.items()))
    allowed = {"sphere": {"name", "center", "radius"}, "box": {"name", "center", "half_extents", "rotation"}}[kind]
    if not isinstance(spec, Mapping) or set(spec) - allowed or "center" not in spec:
        raise MetricLearnError(f"{where}.{kind} = {spec!r}; expected the keys {sorted(allowed)} (center required)")
    name = str(spec.get("name", kind))
    center = tuple(_numbers(spec["center"], f"{where}.{kind}.center"))
    if kind == "sphere":
        radius = spec.get("radius")
        if not isinstance(radius, (int, float)) or isinstance(radius, bool):
            raise MetricLearnError(f"{where}.sphere.radius = {radius!r}; expected a number > 0")
        return Sphere(center, float(radius), name)
    half = tuple(_numbers(spec.get("half_extents"), f"{where}.box.half_extents"))
    rotation = spec.get("rotation")
    if rotation is not None:
        rows = [tuple(_numbers(row, f"{where}.box.rotation[{i}]")) for i, row in enumerate(rotation)]
        matrix = torch.tensor(rows, dtype=torch.float64)
        if matrix.shape != (len(center), len(center)) or not torch.allclose(
            matrix @ matrix.T, torch.eye(len(center), dtype=torch.float64), atol=1e-9
        ):
            raise MetricLearnError(
                f"{where}.box.rotation = {rotation!r}; expected a {len(center)}x{len(center)} rotation matrix (orthonormal rows)"
            )
        rotation = tuple(rows)
    return Box(center, half, rotation, name)


#: The books of the bookshelf scene: end-effector targets in the middle of each compartment's front.
BOOKSHELF_BOOKS = tuple((0.68, y, z) for z in (0.22, 0.58) for y in (-0.2, 0.0, 0.2))


def bookshelf() -> Scene:
    """The paper's 7-DOF set-up: a bookcase in front of the table-mounted Jaco (base plane z = 0).

    Its open front faces the robot at x = 0.6 m; 0.6 m wide (y in [-0.3, 0.3]), 0.35 m deep,
    0.9 m high, with boards at z = 0.4 and 0.76 and compartments 0.34 m high; the books
    (`BOOKSHELF_BOOKS`) stand 8 cm inside the two compartments, within the arm's reach.
    """
    x0, depth, width, t = 0.6, 0.35, 0.3, 0.01
    cx = x0 + depth / 2
    parts = [
        Box((cx, 0.0, 0.03), (depth / 2, width, 0.03), name="shelf bottom"),
        Box((cx, 0.0, 0.40), (depth / 2, width, t), name="shelf board 1"),
        Box((cx, 0.0, 0.76), (depth / 2, width, t), name="shelf board 2"),
        Box((cx, -width - t, 0.45), (depth / 2, t, 0.45), name="shelf side left"),
        Box((cx, width + t, 0.45), (depth / 2, t, 0.45), name="shelf side right"),
        Box((x0 + depth + t, 0.0, 0.45), (t, width + 2 * t, 0.45), name="shelf back"),
    ]
    return Scene(tuple(parts), floor=True, name="bookshelf", targets=BOOKSHELF_BOOKS)


def table() -> Scene:
    """The base plane alone: the table the arm is mounted on."""
    return Scene((), floor=True, name="table")


SCENES: dict[str, Callable[[], Scene]] = {"bookshelf": bookshelf, "table": table}
#: The scene each robot stands in unless told otherwise: jaco7 is table-mounted (its link
#: points stay above the base plane), planar3 moves in free space.
ROBOT_SCENES: dict[str, Callable[[], Scene]] = {"planar3": Scene, "jaco7": table}


def robot_scene(robot) -> Scene:
    """The robot's default scene (`ROBOT_SCENES`; free space for a robot not listed)."""
    return ROBOT_SCENES.get(robot.name, Scene)()


def dataset_scene(metadata: Mapping, robot) -> Scene:
    """A dataset's scene: metadata.yaml's `scene` (a name or a mapping), else the robot's default."""
    return Scene.from_dict(metadata["scene"], "metadata.yaml: scene") if "scene" in metadata else robot_scene(robot)
