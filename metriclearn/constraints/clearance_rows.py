"""`ClearanceRows`: a `Clearance`'s inequalities evaluated kind by kind, with their first and second derivatives.

The entries of the inequalities asked for are grouped by kind (`metriclearn.geometry.inequality.Inequality`):
capsule pairs, the base plane, spheres, boxes, and a box's end and edge rows. Each kind computes
its signed distances from the link points (`metriclearn.robots.link_points.LinkPoints`) and
writes them, less the clearance's margin, into `ClearanceOutputs`, with dh/dq (the unit normal
times the closest points' Jacobians) and, where asked, d2h/dq2: the points' curvature, the
normal's turning and the nearest point's sliding along the segment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from metriclearn.geometry.capsules import segment_closest
from metriclearn.geometry.inequality import Inequality
from metriclearn.geometry.obstacle_distances import (
    boxes_point_clearance,
    boxes_segment_clearance,
    spheres_segment_clearance,
)
from metriclearn.robots.link_points import LinkPoints

if TYPE_CHECKING:
    from metriclearn.constraints.clearance import Clearance

__all__ = ["ClearanceOutputs", "ClearanceRows"]


@dataclass(frozen=True)
class ClearanceOutputs:
    """What an evaluation fills in: values (N, S), gradients (N, S, d) where the Jacobian is asked
    for, curvature (N, S, d, d) where the second order is (None where not)."""

    values: torch.Tensor
    gradients: torch.Tensor | None
    curvature: torch.Tensor | None


class ClearanceRows:
    """The entries of inequalities `index` (N, S) at q (N, d) being evaluated, kind by kind.

    Each entry is (row, slot) of `index` with its table row (kind, first, second); the link
    points and their Jacobians come from `links`; every kind writes its entries' values and
    derivatives into `out` (`_put`, `_bend`).
    """

    def __init__(
        self, clearance: Clearance, q: torch.Tensor, index: torch.Tensor, links: LinkPoints, out: ClearanceOutputs
    ):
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
