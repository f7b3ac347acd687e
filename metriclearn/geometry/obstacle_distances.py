"""Signed distances from segments and points to spheres and boxes, with the derivatives the clearances need.

Obstacles are packed as tensors (`pack_boxes`: centers, half extents, rotations). For a segment
[a, b] and a sphere, the distance to its surface, the nearest point's parameter and the normal
(`spheres_segment_clearance`); for a point and a box, the signed distance, its normal and the
normal's turning (`boxes_point_clearance`); for a segment and a box, the signed distance with
its gradients in both ends and, where the segment meets the box, minus the penetration depth
(the shortest translation that separates them: `boxes_segment_clearance`), which tells a push out
of collision which way to go.

>>> import torch
>>> a, b = torch.tensor([[0.0, 2.0]], dtype=torch.float64), torch.tensor([[1.0, 2.0]], dtype=torch.float64)
>>> centers, radii = torch.zeros(1, 2, dtype=torch.float64), torch.ones(1, dtype=torch.float64)
>>> spheres_segment_clearance(a, b, torch.tensor([0]), centers, radii)[0]
tensor([1.], dtype=torch.float64)
"""

from __future__ import annotations

import torch

__all__ = [
    "GRAZING",
    "box_local",
    "boxes_point_clearance",
    "boxes_segment_clearance",
    "pack_boxes",
    "spheres_segment_clearance",
]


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


def box_local(local: torch.Tensor, half: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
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

    >>> from metriclearn.geometry.scene import Box
    >>> centers, half, rotation = pack_boxes([Box((0.0, 0.0), (1.0, 0.1))], torch.zeros((), dtype=torch.float64))
    >>> boxes_point_clearance(torch.tensor([[0.5, 0.3], [0.5, 0.05]], dtype=torch.float64), torch.tensor([0, 0]), centers, half, rotation)[0]
    tensor([ 0.2000, -0.0500], dtype=torch.float64)
    """
    rot, e = rotation[index], half[index]
    local = ((p - centers[index]).unsqueeze(-2) @ rot).squeeze(-2)
    distance, normal = box_local(local, e)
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

    >>> from metriclearn.geometry.scene import Box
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
    distance, normal = box_local(nearest, e)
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
