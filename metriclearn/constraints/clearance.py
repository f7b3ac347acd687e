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
  `obstacle_distances.boxes_segment_clearance`), which tells a push out of collision which way to go.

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

import torch

from metriclearn.constraints.clearance_rows import ClearanceOutputs, ClearanceRows
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.box_pieces import piece_rows
from metriclearn.geometry.inequality import Inequality
from metriclearn.geometry.obstacle_distances import pack_boxes
from metriclearn.geometry.scene import Box, Scene, Sphere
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
        out = ClearanceOutputs(
            q.new_zeros(n, width),
            q.new_zeros(n, width, d) if jacobian else None,
            q.new_zeros(n, width, d, d) if second_order else None,
        )
        if width and n:
            links = self.points(q, jacobian=jacobian) if links is None else links
            ClearanceRows(self, q, index, links, out).evaluate(near)
        return (out.values, out.gradients, out.curvature) if second_order else (out.values, out.gradients)
