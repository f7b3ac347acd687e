"""`Clearance`: a robot's collision constraints in a scene, h_k(q) >= 0, with their Jacobians.

One definition of "in collision", shared by the question filters (`metriclearn.questions.generator`) and
the projection's collision-free goals (`project(..., collision_free=True, obstacles=[...])`).
Each inequality is a signed distance in metres (negative: collision):

The robot is its collision proxy (`Robot.proxy`, `metriclearn.robots.collision_proxy`):
capsules between points fixed in the chain's link frames (jaco7's fitted to Kinova's meshes,
planar3's its own capsules over its link points).

- self-collision: for each self pair of the proxy (`CollisionProxy.pairs`: capsules on links
  at least two apart), the distance between their segments minus the radii;
- the base plane (`Scene.floor`): the height (z for jaco7, y for planar3) of the capsules'
  lowest surface points. A capsule's height is least at one of its segment's ends, so there is
  one row per capsule end: the end's height minus the largest radius of the capsules that end
  there (`floor_radii`). An end that no joint moves (on the base link, or at joint 1's origin:
  jaco7's base column on the table, planar3's shoulder) is the robot's mount and has no row;
- obstacles: for each obstacle and capsule, the signed distance between the capsule's segment
  and the obstacle minus the radius: their distance where they are apart; where the segment
  meets a box, minus the penetration depth (the shortest translation that separates them,
  `scene.boxes_segment_clearance`), which tells a push out of collision which way to go.

Every h_k is that distance minus the clearance `margin` (metres, >= 0, default DEFAULT_MARGIN)
that each contact keeps: h_k >= 0 is "at least `margin` apart". A configuration collides when
any h_k < 0; its clearance is min_k h_k (the distance to the nearest collision beyond the
margin). Beyond those K, the end and edge rows (`contact_names`): each capsule end's signed distance to each box, and each
capsule's distance to each box edge (a corner in 2-D), minus the capsule's radius. Never below
their capsule's own, they decide nothing; a contact holds one in place of its capsule's where
that distance is met at the end or the edge (`pieces`), smooth where the capsule's is not
(lying flat on a face, its nearest point jumps from end to end; see `box_pieces`).

The Jacobian of a distance between closest points is the unit normal times the closest
points' Jacobians (the closest points' own motion along the surfaces does not change the
distance to first order); it is checked against finite differences in the tests. So are the
obstacles' second derivatives, which the collision-free Newton steps use: the points'
curvature, the normal's turning (about a sphere's centre, a box's edge or corner) and the
nearest point sliding along the segment.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.geometry import scene
>>> arm = robots.load("jaco7")
>>> rule = Clearance(arm, scene.SCENES["table"]())
>>> q = torch.tensor([0.0, 3.14159, 0.0, 3.14159, 0.0, 3.14159, 0.0], dtype=torch.float64)  # straight up
>>> bool(rule.collides(q)), len(rule.names) == len(arm.proxy.pairs) + len(floor_radii(arm))
(False, True)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.box_pieces import piece_rows
from metriclearn.geometry.capsules import segment_closest
from metriclearn.geometry.inequality import Inequality
from metriclearn.geometry.scene import (
    Box,
    Scene,
    Sphere,
    boxes_point_clearance,
    boxes_segment_clearance,
    pack_boxes,
    spheres_segment_clearance,
)
from metriclearn.robots import Robot
from metriclearn.robots.link_points import LinkPoints, frame_points

__all__ = ["Clearance", "NEAR", "DEFAULT_MARGIN", "check_margin", "floor_radii"]

#: Box pairs whose bounding boxes lie farther apart than this beyond the margin (metres) are not measured exactly.
NEAR = 0.05
#: The clearance (metres) every contact keeps unless told otherwise: none. What makes a goal
#: clear of the robot's geometry is a proxy that contains it (docs/collision.md), not a margin;
#: a margin is a tolerance of the user's own robot (calibration, deflection), asked for by `margin=`.
DEFAULT_MARGIN = 0.0


def check_margin(margin, where: str) -> float:
    """`margin` as a float, checked: a finite number >= 0 (MetricLearnError naming `where` otherwise)."""
    if not isinstance(margin, numbers.Real) or isinstance(margin, bool) or not math.isfinite(margin) or margin < 0:
        raise MetricLearnError(f"{where}: margin = {margin!r}; expected a finite clearance in metres >= 0")
    return float(margin)


def floor_radii(robot: Robot) -> dict[int, float]:
    """The base plane's rows: each capsule end of the proxy that a joint moves (a point index of
    `Robot.proxy`) with the largest radius of the capsules ending there, in point order.

    >>> from metriclearn import robots
    >>> floor_radii(robots.load("planar3"))   # the upper arm's start (point 0, the shoulder) is the mount
    {1: 0.025, 2: 0.025, 3: 0.025}
    """
    proxy = robot.proxy
    radii: dict[int, float] = {}
    for *ends, radius in proxy.capsules:
        for p in ends:
            # A point of frame f moves with joints 1 .. f, its frame's origin with 1 .. f - 1 (`frame_points`).
            if proxy.frames[p] >= 2 or (proxy.frames[p] == 1 and any(proxy.offsets[p])):
                radii[p] = max(radius, radii.get(p, 0.0))
    return dict(sorted(radii.items()))


class Clearance:
    """The inequality constraints h(q) >= 0 of `robot` in `scene`, in `names`' order.

    Args:
        robot: the robot, its collision proxy (`Robot.proxy`: capsules and self pairs).
        scene: the base plane and obstacles (checked against the robot's workspace).
        self_collision: whether the robot's own capsule pairs count.
        margin: the clearance every inequality keeps (metres, >= 0), subtracted from each.
    """

    def __init__(self, robot: Robot, scene: Scene, self_collision: bool = True, margin: float = DEFAULT_MARGIN):
        scene.check(robot.workspace_dim)
        self.robot, self.scene, self.self_collision = robot, scene, self_collision
        self.margin = check_margin(margin, "Clearance")
        proxy = robot.proxy
        caps = proxy.capsules
        pairs = proxy.pairs if self_collision else ()
        floor = floor_radii(robot) if scene.floor else {}
        spheres = [o for o in scene.obstacles if isinstance(o, Sphere)]
        boxes = [o for o in scene.obstacles if isinstance(o, Box)]
        # Each inequality: (`Inequality`, first, second): capsule pair, (point, 0), (sphere or box, capsule).
        table, names = [], []
        for i, j in pairs:
            table.append((Inequality.SELF, i, j))
            names.append(f"self: capsules {i}-{j}")
        for p in floor:
            table.append((Inequality.FLOOR, p, 0))
            names.append(f"floor: point {p}")
        count = {Inequality.SPHERE: 0, Inequality.BOX: 0}
        for o in scene.obstacles:
            kind = Inequality.SPHERE if isinstance(o, Sphere) else Inequality.BOX
            number, count[kind] = count[kind], count[kind] + 1
            for c in range(len(caps)):
                table.append((kind, number, c))
                names.append(f"{o.name}: capsule {c}")
        self.names = tuple(names)
        self._pieces = piece_rows(table, names, caps, boxes, robot.workspace_dim)
        #: Every inequality a contact can hold: `names`, then the end and edge rows (`box_pieces`).
        self.contact_names = self.names + tuple(self._pieces.names)
        table = table + self._pieces.rows
        self._table = torch.tensor(table, dtype=torch.long).reshape(-1, 3)
        self._ends = torch.tensor([(i0, i1) for i0, i1, _ in caps], dtype=torch.long)
        self._radii = torch.tensor([r for _, _, r in caps], dtype=torch.float64)
        self._frames = proxy.frame_tensor
        offsets = proxy.offset_tensor
        self._offsets = offsets if bool(offsets.any()) else None
        self._floor_radii = torch.zeros(len(proxy.frames), dtype=torch.float64)
        self._floor_radii[list(floor)] = torch.tensor(list(floor.values()), dtype=torch.float64)
        self._spheres = (
            torch.tensor([o.center for o in spheres], dtype=torch.float64).reshape(-1, robot.workspace_dim),
            torch.tensor([o.radius for o in spheres], dtype=torch.float64),
        )
        self._boxes = pack_boxes(boxes, torch.zeros((), dtype=torch.float64)) if boxes else None

    def __len__(self) -> int:
        return len(self.names)

    def points(self, q: torch.Tensor, jacobian: bool = True) -> LinkPoints:
        """The proxy's points at q (N, d) (`link_points.frame_points`), the end effector's among them
        (`CollisionProxy.end_effector_point`)."""
        return frame_points(self.robot, q, self._frames, self._offsets, jacobian)

    def linearize(self, q: torch.Tensor, jacobian: bool = True) -> tuple[torch.Tensor, torch.Tensor | None]:
        """h(q) (..., K) and dh/dq (..., K, dof) (None unless `jacobian`).

        A box pair whose bounding boxes lie more than NEAR beyond the margin apart gets that
        separation less the margin (a lower bound of its h, above NEAR) and a zero Jacobian
        instead of the exact distance: it is not near contact, and the exact distance costs most
        of the evaluation.
        """
        batch, k = q.shape[:-1], len(self.names)
        flat = q.reshape(-1, self.robot.dof)
        index = torch.arange(k, device=q.device).expand(len(flat), k)
        values, rows = self._evaluate(flat, index, jacobian, near=NEAR)
        return values.reshape(*batch, k), (rows.reshape(*batch, k, self.robot.dof) if jacobian else None)

    def selected(
        self, q: torch.Tensor, index: torch.Tensor, second_order: bool = False, links: LinkPoints | None = None
    ):
        """h and dh/dq of inequalities `index` (N, S) (-1: none, zeros; the end and edge rows too,
        `contact_names`) at q (N, d): (N, S), (N, S, d), exact;
        with `second_order` also d2h/dq2 (N, S, d, d): exact for the obstacles and the floor where
        h is twice differentiable; for a capsule pair the closest points are held on their links
        (the normal's turning included, their sliding along the segments not). `links`: q's
        `points`, where the caller has them."""
        return self._evaluate(q, index, True, near=None, second_order=second_order, links=links)

    def values(self, q: torch.Tensor) -> torch.Tensor:
        """h(q): (..., dof) -> (..., K)."""
        return self.linearize(q, jacobian=False)[0]

    def values_of(self, q: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """h of inequalities `index` (N, S) (the end and edge rows too; -1: zero) at q (N, d), exact: (N, S)."""
        return self._evaluate(q, index, False, near=None)[0]

    def pieces(self, q: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """`index` (N, S) with each capsule-box inequality replaced by the smooth piece of it met at
        q (N, d): an end's or an edge's row, with the same value and gradient there
        (`box_pieces.PieceRows.pieces`); other rows kept."""
        kind, box, capsule = self._table.to(q.device)[index.clamp_min(0)].unbind(-1)
        r, slot = ((kind == Inequality.BOX) & (index >= 0)).nonzero().unbind(-1)
        if len(r) == 0:
            return index
        points = self.points(q, jacobian=False).points
        tips = self._ends.to(q.device)[capsule[r, slot]]
        out = index.clone()
        out[r, slot] = self._pieces.pieces(
            index[r, slot],
            box[r, slot],
            points[r, tips[:, 0]],
            points[r, tips[:, 1]],
            tuple(x.to(q.device) for x in self._boxes),
        )
        return out

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """The clearance min_k h_k(q), metres, exact: (...); +inf where there are no constraints."""
        flat = q.reshape(-1, self.robot.dof)
        if not self.names:
            return q.new_full(q.shape[:-1], torch.inf)
        index = torch.arange(len(self.names), device=q.device).expand(len(flat), -1)
        values, _ = self._evaluate(flat, index, False, near=None)
        return values.amin(-1).reshape(q.shape[:-1])

    def collides(self, q: torch.Tensor) -> torch.Tensor:
        """Whether any h_k(q) < 0: bool (...)."""
        return (self.values(q) < 0).any(-1)

    def twins(self, h: torch.Tensor, held: torch.Tensor, held_h: torch.Tensor, tol: float = 1e-9) -> torch.Tensor:
        """Which inequalities measure a contact already held: bool (N, K) from h (N, K), held (N, S)
        (indices, end rows too, -1 none) and their values held_h (N, S). An obstacle touching two
        capsules at their shared end gives two equal clearances with equal gradients; holding both
        would make the contacts' Jacobian singular."""
        kind, first, _ = self._table.to(h.device).unbind(-1)
        box = (kind == Inequality.BOX) | (kind == Inequality.BOX_END) | (kind == Inequality.BOX_EDGE)
        obstacle = torch.where(
            box,
            Inequality.BOX * len(self._table) + first,
            torch.where(kind == Inequality.SPHERE, Inequality.SPHERE * len(self._table) + first, -1),
        )
        index = held.clamp_min(0)
        k = h.shape[-1]
        same = (
            (obstacle[:k][None, :, None] == obstacle[index][:, None, :])
            & (obstacle[:k] >= 0)[None, :, None]
            & (held >= 0)[:, None, :]
        )
        close = (h.unsqueeze(-1) - held_h.unsqueeze(-2)).abs() <= tol
        mine = (torch.arange(k, device=h.device)[None, :, None] == held[:, None, :]).any(-1)
        return (same & close).any(-1) & ~mine

    def nearest(self, q: torch.Tensor) -> list[str]:
        """The name of each configuration's nearest collision (its least h_k), for messages."""
        values = self.values(q.reshape(-1, self.robot.dof))
        return [self.names[i] for i in values.argmin(-1).tolist()] if values.shape[-1] else ["none"] * len(values)

    def _evaluate(
        self,
        q: torch.Tensor,
        index: torch.Tensor,
        jacobian: bool,
        near: float | None,
        second_order: bool = False,
        links: LinkPoints | None = None,
    ):
        """Inequalities index (N, S) at q (N, d), each kind batched over the entries that have it:
        values (N, S), dh/dq (N, S, d) or None (unless `jacobian`), and with `second_order` d2h/dq2
        (N, S, d, d)."""
        n, width, d = len(q), index.shape[-1], self.robot.dof
        out = _Outputs(
            q.new_zeros(n, width),
            q.new_zeros(n, width, d) if jacobian else None,
            q.new_zeros(n, width, d, d) if second_order else None,
        )
        if width and n:
            links = self.points(q, jacobian=jacobian) if links is None else links
            _Rows(self, q, index, links, out).evaluate(near)
        return (out.values, out.gradients, out.curvature) if second_order else (out.values, out.gradients)


@dataclass(frozen=True)
class _Outputs:
    """What an evaluation fills in: values (N, S), gradients (N, S, d) where the Jacobian is asked
    for, curvature (N, S, d, d) where the second order is (None where not)."""

    values: torch.Tensor
    gradients: torch.Tensor | None
    curvature: torch.Tensor | None


class _Rows:
    """The entries of inequalities `index` (N, S) at q (N, d) being evaluated, kind by kind.

    Each entry is (row, slot) of `index` with its table row (kind, first, second); the link
    points and their Jacobians come from `links`; every kind writes its entries' values and
    derivatives into `out` (`_put`, `_bend`).
    """

    def __init__(self, clearance: Clearance, q: torch.Tensor, index: torch.Tensor, links: LinkPoints, out: _Outputs):
        self.clearance, self.q, self.links, self.out = clearance, q, links, out
        self.points, self.point_jac = links.points, links.jacobian
        self.row, self.slot = (index >= 0).nonzero().unbind(-1)
        self.kind, self.first, self.second = clearance._table.to(q.device)[index[self.row, self.slot]].unbind(-1)
        self.ends, self.radii = clearance._ends.to(q.device), clearance._radii.to(q.device)
        self.margin = clearance.margin

    def evaluate(self, near: float | None) -> None:
        """Every kind's entries; a box pair farther than `near` apart gets its bound (`_boxes`)."""
        kinds = {
            Inequality.SELF: self._capsule_pairs,
            Inequality.FLOOR: self._floor,
            Inequality.SPHERE: self._spheres,
            Inequality.BOX: lambda m: self._boxes(m, near),
            Inequality.BOX_END: self._box_ends,
            Inequality.BOX_EDGE: self._box_edges,
        }
        for kind, evaluate in kinds.items():
            m = self.kind == kind
            if m.any():
                evaluate(m)

    def _segment(self, r: torch.Tensor, cap: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.points[r, self.ends[cap, 0]], self.points[r, self.ends[cap, 1]]

    def _along(self, r: torch.Tensor, cap: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """d/dq of the segment's point at parameter s (held fixed: the envelope argument)."""
        w = s[:, None, None]
        return (1 - w) * self.point_jac[r, self.ends[cap, 0]] + w * self.point_jac[r, self.ends[cap, 1]]

    def _by_ends(self, r: torch.Tensor, cap: torch.Tensor, grad_a: torch.Tensor, grad_b: torch.Tensor) -> torch.Tensor:
        """d/dq of a function of the segment's ends with gradients grad_a, grad_b (M, k)."""
        jac = self.point_jac
        return (
            grad_a.unsqueeze(-1) * jac[r, self.ends[cap, 0]] + grad_b.unsqueeze(-1) * jac[r, self.ends[cap, 1]]
        ).sum(-2)

    def _put(self, mask: torch.Tensor, h: torch.Tensor, gradient: Callable[[], torch.Tensor]) -> None:
        """The entries' distances h (M,) less the margin, and gradient() (M, d), built only where the
        Jacobian is asked for."""
        self.out.values[self.row[mask], self.slot[mask]] = h - self.margin
        if self.out.gradients is not None:
            self.out.gradients[self.row[mask], self.slot[mask]] = gradient()

    def _bend(self, mask: torch.Tensor, terms, turning: Callable | None = None, sliding=None) -> None:
        """d2h/dq2 = sum of c * w . d2p/dq2 over (c, point, w) terms, plus the normal's turning
        J^T T J for turning() = (J, T), T the distance's Hessian in the moving point ((I - n n^T) /
        distance between points; at a box's edge or corner only the clamped directions turn), plus
        the nearest point's sliding (`_sliding`) with sliding = (capsule, s, n). Only where the
        second order is asked for."""
        if self.out.curvature is None:
            return
        r = self.row[mask]
        total = sum(c[:, None, None] * self.links.curvature(r, p, w) for c, p, w in terms)
        if turning is not None:
            motion, hessian = turning()
            total = total + motion.transpose(-1, -2) @ hessian @ motion
            if sliding is not None:
                total = total - self._sliding(r, motion, hessian, *sliding)
        self.out.curvature[r, self.slot[mask]] = total

    def _sliding(
        self, r: torch.Tensor, motion: torch.Tensor, hessian: torch.Tensor, cap: torch.Tensor, s, normal
    ) -> torch.Tensor:
        """h = min over s of d(p(s, q)): where the nearest point is inside the segment it slides
        along it as q moves, and d2h/dq2 loses F_qs F_sq / F_ss, with F_ss = u^T T u and F_qs =
        (J_b - J_a)^T n + J^T T u (u = b - a). Without it the Newton steps along an edge contact
        converge only linearly. (M, d, d)."""
        a, b = self._segment(r, cap)
        u = b - a
        tu = (hessian @ u.unsqueeze(-1)).squeeze(-1)
        f_ss = (u * tu).sum(-1)
        jac = self.point_jac
        f_qs = ((jac[r, self.ends[cap, 1]] - jac[r, self.ends[cap, 0]]) * normal.unsqueeze(-1)).sum(-2) + (
            motion * tu.unsqueeze(-1)
        ).sum(-2)
        inside = (s > 0) & (s < 1) & (f_ss > 1e-12 * (u * u).sum(-1))
        return torch.where(
            inside[:, None, None],
            f_qs.unsqueeze(-1) * f_qs.unsqueeze(-2) / f_ss.clamp_min(1e-300)[:, None, None],
            0.0,
        )

    def _capsule_pairs(self, m: torch.Tensor) -> None:
        """Self-collision: the distance between two capsules' segments minus their radii."""
        r, a, b = self.row[m], self.first[m], self.second[m]
        (pa0, pa1), (pb0, pb1) = self._segment(r, a), self._segment(r, b)
        distance, s, t = segment_closest(pa0, pa1, pb0, pb1)
        gap = pa0 + s[:, None] * (pa1 - pa0) - pb0 - t[:, None] * (pb1 - pb0)
        normal = gap / distance.clamp_min(1e-300)[:, None]

        def relative() -> torch.Tensor:
            return self._along(r, a, s) - self._along(r, b, t)

        radii, ends = self.radii, self.ends
        self._put(m, distance - radii[a] - radii[b], lambda: (normal.unsqueeze(-1) * relative()).sum(-2))
        self._bend(
            m,
            [
                (1 - s, ends[a, 0], normal),
                (s, ends[a, 1], normal),
                (t - 1, ends[b, 0], normal),
                (-t, ends[b, 1], normal),
            ],
            lambda: (relative(), _between_points(normal, distance)),
        )

    def _floor(self, m: torch.Tensor) -> None:
        """The base plane: a capsule end's height less the largest radius there (`floor_radii`)."""
        up = self.clearance.robot.workspace_dim - 1
        r, p = self.row[m], self.first[m]
        radius = self.clearance._floor_radii.to(self.q.device)[p]
        self._put(m, self.points[r, p, up] - radius, lambda: self.point_jac[r, p, up])
        axis = torch.zeros_like(self.points[r, p])
        axis[:, up] = 1.0
        self._bend(m, [(torch.ones_like(axis[:, 0]), p, axis)])

    def _spheres(self, m: torch.Tensor) -> None:
        """A capsule and a sphere: the segment's distance to the sphere's surface minus the radius."""
        r, o, c = self.row[m], self.first[m], self.second[m]
        centers, sphere_radii = (x.to(self.q.device) for x in self.clearance._spheres)
        surface, s, normal = spheres_segment_clearance(*self._segment(r, c), o, centers, sphere_radii)
        self._put(m, surface - self.radii[c], lambda: (normal.unsqueeze(-1) * self._along(r, c, s)).sum(-2))
        # The normal turns about the sphere's centre: its distance from the segment's point.
        ends = self.ends
        self._bend(
            m,
            [(1 - s, ends[c, 0], normal), (s, ends[c, 1], normal)],
            lambda: (self._along(r, c, s), _between_points(normal, surface + sphere_radii[o])),
            (c, s, normal),
        )

    def _boxes(self, m: torch.Tensor, near: float | None) -> None:
        """A capsule and a box: the segment's signed distance minus the radius; where `near` is
        given, a pair whose bounding boxes lie farther apart gets that separation instead."""
        q = self.q
        centers, half, rotation = (x.to(q.device) for x in self.clearance._boxes)
        r, o, c = self.row[m], self.first[m], self.second[m]
        a, b = self._segment(r, c)
        radius = self.radii[c]
        h = q.new_empty(len(r))
        k = a.shape[-1]
        grad_a, grad_b, s, turning = (
            q.new_zeros(len(r), k),
            q.new_zeros(len(r), k),
            q.new_zeros(len(r)),
            q.new_zeros(len(r), k, k),
        )
        exact = torch.ones(len(r), dtype=torch.bool, device=q.device)
        if near is not None:
            extent = (rotation[o].abs() @ half[o].unsqueeze(-1)).squeeze(-1)  # the box's own bounding box
            low, high = torch.minimum(a, b) - radius[:, None], torch.maximum(a, b) + radius[:, None]
            gap = torch.maximum(centers[o] - extent - high, low - centers[o] - extent).clamp_min(0).norm(dim=-1)
            exact = gap <= near + self.margin
            h[~exact] = gap[~exact]
        e = exact.nonzero().squeeze(-1)
        distance, grad_a[e], grad_b[e], s[e], turning[e] = boxes_segment_clearance(
            a[e], b[e], o[e], centers, half, rotation
        )
        h[e] = distance - radius[e]
        ends = self.ends
        self._put(m, h, lambda: self._by_ends(r, c, grad_a, grad_b))
        one = torch.ones_like(h)
        self._bend(
            m,
            [(one, ends[c, 0], grad_a), (one, ends[c, 1], grad_b)],
            lambda: (self._along(r, c, s), turning),
            (c, s, grad_a + grad_b),
        )

    def _box_ends(self, m: torch.Tensor) -> None:
        """A capsule end and a box: the end's signed distance minus the capsule's radius."""
        r, o, c = self.row[m], self.first[m], self.second[m] // 2
        p = self.ends[c, self.second[m] % 2]
        centers, half, rotation = (x.to(self.q.device) for x in self.clearance._boxes)
        distance, normal, turning = boxes_point_clearance(self.points[r, p], o, centers, half, rotation)
        jac = self.point_jac
        self._put(m, distance - self.radii[c], lambda: (normal.unsqueeze(-1) * jac[r, p]).sum(-2))
        self._bend(m, [(torch.ones_like(distance), p, normal)], lambda: (jac[r, p], turning))

    def _box_edges(self, m: torch.Tensor) -> None:
        """A capsule and a box's edge (3-D) or corner (2-D): their segments' distance minus the radius."""
        pieces = self.clearance._pieces
        per = pieces.edges.shape[1]
        r, o, c, f = self.row[m], self.first[m], self.second[m] // per, self.second[m] % per
        edge = pieces.edges.to(self.q.device)[o, f]  # (M, 2, k)
        a, b = self._segment(r, c)
        distance, s, t = segment_closest(a, b, edge[:, 0], edge[:, 1])
        u = edge[:, 1] - edge[:, 0]
        normal = (a + s[:, None] * (b - a) - edge[:, 0] - t[:, None] * u) / distance.clamp_min(1e-300)[:, None]
        self._put(m, distance - self.radii[c], lambda: (normal.unsqueeze(-1) * self._along(r, c, s)).sum(-2))
        ends = self.ends
        self._bend(
            m,
            [(1 - s, ends[c, 0], normal), (s, ends[c, 1], normal)],
            lambda: (self._along(r, c, s), _edge_turning(normal, distance, u, t)),
            (c, s, normal),
        )


def _between_points(normal: torch.Tensor, distance: torch.Tensor) -> torch.Tensor:
    """The Hessian of the distance between two points in the moving one: (I - n n^T) / distance, (M, k, k)."""
    eye = torch.eye(normal.shape[-1], dtype=normal.dtype, device=normal.device)
    return (eye - normal.unsqueeze(-1) * normal.unsqueeze(-2)) / distance.clamp_min(1e-9)[:, None, None]


def _edge_turning(normal: torch.Tensor, distance: torch.Tensor, u: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """The Hessian of the distance to an edge u (M, k) met at parameter t (M,): to its line,
    (I - n n^T - e e^T) / distance, e along the edge, where t is inside it; to its end, that
    between points. (M, k, k)."""
    unit = u / u.norm(dim=-1, keepdim=True).clamp_min(1e-300)
    inside = ((t > 0) & (t < 1))[:, None, None]
    along_edge = (
        torch.where(inside, unit.unsqueeze(-1) * unit.unsqueeze(-2), 0.0) / distance.clamp_min(1e-9)[:, None, None]
    )
    return _between_points(normal, distance) - along_edge
