"""`Scene`: what a robot's goal must stay clear of — the base plane and obstacles.

A scene holds spheres and boxes (axis-aligned or oriented) in the robot's base frame, 3-D for
jaco7 and 2-D (circles, rectangles) for planar3, and whether the base plane bounds the
workspace (`floor`: every capsule surface at or above it, z >= 0 for the table-mounted jaco7; the
"up" axis y for planar3). The robot is its capsules (`Robot.capsules`); `metriclearn.constraints.clearance`
turns a robot and a scene into the inequality constraints that the question filters and the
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

__all__ = [
    "Sphere",
    "Box",
    "Scene",
    "pack_boxes",
    "boxes_segment_clearance",
    "boxes_point_clearance",
    "spheres_segment_clearance",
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
        return _box_local(local, p.new_tensor(self.half_extents))[0]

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


def spheres_segment_clearance(
    a: torch.Tensor, b: torch.Tensor, index: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Signed distance from segments [a, b] (M, k) to the surfaces of spheres `index` (M,) of
    centers (S, k) and radii (S,), the nearest point's parameter s (M,) and the unit normal there
    (M, k), pointing away from the sphere."""
    u = b - a
    s = (((centers[index] - a) * u).sum(-1) / (u * u).sum(-1).clamp_min(1e-300)).clamp(0, 1)
    offset = a + s.unsqueeze(-1) * u - centers[index]
    distance = offset.norm(dim=-1)
    return distance - radii[index], s, offset / distance.clamp_min(1e-300).unsqueeze(-1)


def pack_boxes(boxes, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Centers (B, k), half extents (B, k) and rotations (B, k, k) of boxes, as tensors like `like`."""
    return (
        like.new_tensor([b.center for b in boxes]),
        like.new_tensor([b.half_extents for b in boxes]),
        like.new_tensor([b.matrix() for b in boxes]),
    )


def _box_local(local: torch.Tensor, half: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed distance of points in box coordinates (..., k) and its gradient (box coordinates)."""
    excess = local.abs() - half
    outside = excess.clamp_min(0)
    out_norm = outside.norm(dim=-1)
    inside = excess.amax(-1).clamp_max(0)
    sign = torch.where(local >= 0, 1.0, -1.0).to(local.dtype)
    face = torch.nn.functional.one_hot(excess.argmax(-1), excess.shape[-1]).to(local.dtype)
    gradient = torch.where(
        (out_norm > 0).unsqueeze(-1), outside * sign / out_norm.clamp_min(1e-300).unsqueeze(-1), face * sign
    )
    return out_norm + inside, gradient


def boxes_point_clearance(
    p: torch.Tensor, index: torch.Tensor, centers: torch.Tensor, half: torch.Tensor, rotation: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Signed distance from points p (M, k) to boxes `index` (M,) of the packed boxes, its unit
    gradient (M, k) and Hessian (M, k, k), base frame: (C - n n^T) / distance outside (C the
    clamped coordinates: zero off a face, where the normal does not turn), zero inside.

    >>> centers, half, rotation = pack_boxes([Box((0.0, 0.0), (1.0, 0.1))], torch.zeros((), dtype=torch.float64))
    >>> boxes_point_clearance(torch.tensor([[0.5, 0.3], [0.5, 0.05]], dtype=torch.float64), torch.tensor([0, 0]), centers, half, rotation)[0]
    tensor([ 0.2000, -0.0500], dtype=torch.float64)
    """
    rot, e = rotation[index], half[index]
    local = ((p - centers[index]).unsqueeze(-2) @ rot).squeeze(-2)
    distance, normal = _box_local(local, e)
    to_base = rot.transpose(-1, -2)
    return distance, (normal.unsqueeze(-2) @ to_base).squeeze(-2), rot @ _turning(local, e, distance, normal) @ to_base


def _turning(nearest: torch.Tensor, e: torch.Tensor, distance: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
    """The box distance's Hessian in box coordinates at points `nearest` (M, k) of half extents e:
    (C - n n^T) / distance, C the clamped coordinates; zero where distance <= 0 (inside or touching)."""
    clamped = torch.diag_embed((nearest.abs() > e).to(nearest.dtype))
    turning = (clamped - normal.unsqueeze(-1) * normal.unsqueeze(-2)) / distance.clamp_min(1e-9)[:, None, None]
    return torch.where((distance <= 0)[:, None, None], 0.0, turning)


#: Segments this close to a box (metres) are tested for overlap too (`boxes_segment_clearance`).
GRAZING = 1e-9


def boxes_segment_clearance(
    a: torch.Tensor,
    b: torch.Tensor,
    index: torch.Tensor,
    centers: torch.Tensor,
    half: torch.Tensor,
    rotation: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Signed distance between segments [a, b] (M, k) and boxes `index` (M,) of the packed boxes,
    its gradients with respect to a and to b (M, k) each, base frame, exact; and for the
    curvature, the parameter s (M,) of the segment's nearest point and the distance's Hessian
    in that point (M, k, k), which is not zero where the nearest box point is on an edge or a
    corner: (C - n n^T) / distance, C the clamped coordinates (zero where they intersect).

    In box coordinates (p(s) = a + s u, half extents e):

    - apart (or touching): the distance, min over s of |p(s) - box|. Its square D(s) is convex
      and continuously differentiable, and D'(s) = 2 (p - nearest box point) . u is linear
      between the parameters where a coordinate crosses a face (+-e_i), so its root is found
      exactly by linear interpolation between the two of those that bracket it. The gradients
      are the unit normal n there, weighted 1 - s and s.
    - intersecting: minus the penetration depth, the shortest translation that separates the
      two. It is the least overlap over the face normals of their Minkowski difference, the
      box's axes and u x each axis (in 2-D, u's perpendicular): the separating-axis test. (The
      least signed distance along a segment that pierces a thin box is minus its half
      thickness wherever it pierces: it would give no direction out.) Along a box axis the
      gradient moves the end deepest against the translation; an axis u x e_i turns with u,
      and its turning enters both ends' gradients.

    Either way the two gradients sum to the unit direction that separates the segment from the box.

    >>> centers, half, rotation = pack_boxes([Box((0.0, 0.0), (1.0, 0.1))], torch.zeros((), dtype=torch.float64))
    >>> a, b = torch.tensor([[0.5, 0.3], [0.5, 0.3]], dtype=torch.float64), torch.tensor([[0.5, 0.6], [0.5, -0.2]], dtype=torch.float64)
    >>> boxes_segment_clearance(a, b, torch.tensor([0, 0]), centers, half, rotation)[0]    # 0.2 above; pierced: 0.3 up and out
    tensor([ 0.2000, -0.3000], dtype=torch.float64)
    """
    if len(a) == 0:
        k = a.shape[-1]
        return a.new_zeros(0), a.new_zeros(0, k), a.new_zeros(0, k), a.new_zeros(0), a.new_zeros(0, k, k)
    rot = rotation[index]
    la = ((a - centers[index]).unsqueeze(-2) @ rot).squeeze(-2)
    lu = ((b - a).unsqueeze(-2) @ rot).squeeze(-2)
    e = half[index]
    s = _nearest_parameter(la, lu, e).unsqueeze(-1)
    nearest = la + s * lu
    distance, normal = _box_local(nearest, e)
    grad_a, grad_b = (1 - s) * normal, s * normal
    _put_penetration(la, lu, e, distance, grad_a, grad_b)
    turning = _turning(nearest, e, distance, normal)  # pierced or touching: no turning
    to_base = rot.transpose(-1, -2)
    return (
        distance,
        (grad_a.unsqueeze(-2) @ to_base).squeeze(-2),
        (grad_b.unsqueeze(-2) @ to_base).squeeze(-2),
        s.squeeze(-1),
        rot @ turning @ to_base,
    )


def _put_penetration(
    la: torch.Tensor,
    lu: torch.Tensor,
    e: torch.Tensor,
    distance: torch.Tensor,
    grad_a: torch.Tensor,
    grad_b: torch.Tensor,
) -> None:
    """Where a segment (la, lu: box coordinates, (M, k)) pierces its box (half extents e), minus the penetration depth
    and its gradients in place of the distance (M,) and the gradients (M, k), written into them."""
    # Only a segment that meets its box can overlap it (elsewhere an axis separates them; the
    # margin covers round-off of a segment grazing it).
    meets = (distance <= GRAZING).nonzero().squeeze(-1)
    if len(meets):
        depth, depth_a, depth_b = _penetration(la[meets], lu[meets], e[meets])
        pierced = depth > 0
        inside = meets[pierced]
        distance[inside], grad_a[inside], grad_b[inside] = -depth[pierced], depth_a[pierced], depth_b[pierced]


def _penetration(
    la: torch.Tensor, lu: torch.Tensor, e: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The least overlap of segments and boxes (box coordinates) over the separating axes (M,),
    positive where they intersect, and the gradients of minus it with respect to a and b (M, k).

    With m the separating direction and v = e * sign(m) the box's corner farthest along it, the
    overlap is m . (v - p) for the segment's end p deepest against m (both ends, on an axis
    u x e_i, which is perpendicular to u); m's turning with u adds (dm/du)^T (v - a)."""
    m, k = la.shape
    eye = torch.eye(k, dtype=la.dtype, device=la.device).expand(m, k, k)
    if k == 3:
        extra = torch.linalg.cross(lu.unsqueeze(1).expand(m, k, k), eye)
    else:
        extra = torch.stack([-lu[:, 1], lu[:, 0]], -1).unsqueeze(1)
    length = extra.norm(dim=-1, keepdim=True)
    # An axis parallel to u adds nothing (the box's own axes cover it).
    usable = torch.cat(
        [
            torch.ones(m, k, dtype=torch.bool, device=la.device),
            length.squeeze(-1) > 1e-12 * lu.norm(dim=-1, keepdim=True),
        ],
        -1,
    )
    axes = torch.cat([eye, extra / length.clamp_min(1e-300)], 1)  # (M, A, k)
    reach = (axes.abs() * e.unsqueeze(1)).sum(-1)
    pa = (axes * la.unsqueeze(1)).sum(-1)
    pb = pa + (axes * lu.unsqueeze(1)).sum(-1)
    up, down = reach - torch.minimum(pa, pb), reach + torch.maximum(pa, pb)  # translations along +n and -n
    overlap = torch.where(usable, torch.minimum(up, down), torch.inf)
    depth, best = overlap.min(-1)
    pick = best.unsqueeze(-1)
    sign = torch.where(up.gather(-1, pick) <= down.gather(-1, pick), 1.0, -1.0).to(la.dtype)  # (M, 1)
    direction = sign * axes.gather(1, pick.unsqueeze(-1).expand(m, 1, k)).squeeze(1)
    # Along a box axis the end deepest against the direction moves (both, half each, where level).
    ends = torch.stack([pa.gather(-1, pick), pb.gather(-1, pick)], -1).squeeze(1) * sign
    s = torch.where(ends[:, 0] == ends[:, 1], 0.5, (ends[:, 1] < ends[:, 0]).to(la.dtype)).unsqueeze(-1)
    grad_a, grad_b = (1 - s) * direction, s * direction
    turning = best >= k
    if turning.any():  # the axis u x e_i (2-D: u's perpendicular) turns with u
        rows = turning.nonzero().squeeze(-1)
        n, w = direction[rows], e[rows] * torch.sign(direction[rows]) - la[rows]
        w_perp = w - (n * w).sum(-1, keepdim=True) * n
        scale = length.squeeze(-1)[rows].gather(-1, best[rows, None] - k).clamp_min(1e-300)
        if k == 3:
            axis = torch.nn.functional.one_hot(best[rows] - k, k).to(la.dtype)
            turn = torch.linalg.cross(axis, w_perp) * sign[rows]
        else:
            u = lu[rows]
            rotated = torch.stack([w[:, 1], -w[:, 0]], -1) * sign[rows]
            unit = u / u.norm(dim=-1, keepdim=True)
            turn = rotated - (unit * rotated).sum(-1, keepdim=True) * unit
        turn = turn / scale
        grad_a[rows], grad_b[rows] = direction[rows] + turn, -turn
    return depth, grad_a, grad_b


def _nearest_parameter(la: torch.Tensor, lu: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
    """argmin over s in [0, 1] of the squared distance from a + s u to the box (box coordinates): (M,).

    D'(s) is nondecreasing and linear between the face crossings: evaluated at them (sorted),
    its root lies between the last negative and the first nonnegative value."""
    safe = torch.where(lu == 0, 1.0, lu)
    cross = torch.cat([torch.zeros_like(la[:, :1]), torch.ones_like(la[:, :1]), (e - la) / safe, (-e - la) / safe], -1)
    cross = torch.where(torch.cat([torch.ones_like(la[:, :2], dtype=torch.bool), lu != 0, lu != 0], -1), cross, 0.0)
    t = cross.clamp(0, 1).sort(-1).values  # (M, 2k + 2)
    p = la.unsqueeze(1) + t.unsqueeze(-1) * lu.unsqueeze(1)
    slope = ((p - p.clamp(-e.unsqueeze(1), e.unsqueeze(1))) * lu.unsqueeze(1)).sum(-1)  # D'/2
    rising = slope >= 0
    first = torch.where(rising.any(-1), rising.to(torch.int8).argmax(-1), t.shape[-1])
    right = first.clamp(1, t.shape[-1] - 1).unsqueeze(-1)
    t0, t1 = t.gather(-1, right - 1).squeeze(-1), t.gather(-1, right).squeeze(-1)
    g0, g1 = slope.gather(-1, right - 1).squeeze(-1), slope.gather(-1, right).squeeze(-1)
    root = torch.where(g1 > g0, t0 - g0 * (t1 - t0) / torch.where(g1 > g0, g1 - g0, 1.0), t0).clamp(0, 1)
    return torch.where(first == 0, 0.0, torch.where(first == t.shape[-1], 1.0, root)).to(la.dtype)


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
