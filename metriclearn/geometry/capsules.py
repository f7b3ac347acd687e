"""Capsule geometry: distances between link segments, with the closest points' parameters.

A link is a capsule, the set of points within its radius of a segment between two link
points (`Robot.capsules`). Two capsules are apart when their segments are farther apart than
the radii's sum; their clearance is that distance minus the radii (negative: overlap).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["segment_closest", "segment_distance", "capsule_clearances", "capsules_collide"]


def segment_closest(
    p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The closest points of segments [p1, q1] and [p2, q2]: (..., k) x 4 -> distance, s, t (...).

    The closest points are p1 + s (q1 - p1) and p2 + t (q2 - p2), s, t in [0, 1]. Ericson,
    *Real-Time Collision Detection*, 5.1.9, with every branch evaluated so it batches.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = (d1 * d1).sum(-1).clamp_min(1e-300)
    e = (d2 * d2).sum(-1).clamp_min(1e-300)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    denom = a * e - b * b
    # Parallel segments (denom ~ 0): any s works; 0 is Ericson's choice.
    s = torch.where(denom > 1e-12 * a * e, ((b * f - c * e) / denom).clamp(0, 1), torch.zeros_like(a))
    t = (b * s + f) / e
    s = torch.where(t < 0, (-c / a).clamp(0, 1), torch.where(t > 1, ((b - c) / a).clamp(0, 1), s))
    t = t.clamp(0, 1)
    closest1 = p1 + s.unsqueeze(-1) * d1
    closest2 = p2 + t.unsqueeze(-1) * d2
    return (closest1 - closest2).norm(dim=-1), s, t


def segment_distance(p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Shortest distance between segments [p1, q1] and [p2, q2]: (..., k) x 4 -> (...).

    >>> o = torch.zeros(3, dtype=torch.float64)
    >>> x = torch.tensor([1.0, 0, 0], dtype=torch.float64)
    >>> float(segment_distance(o, x, o + torch.tensor([0, 1.0, 0]).double(), x + torch.tensor([0, 1.0, 0]).double()))
    1.0
    """
    return segment_closest(p1, q1, p2, q2)[0]


def capsule_clearances(
    points: torch.Tensor, capsules: Sequence[tuple[int, int, float]], pairs: Sequence[tuple[int, int]]
) -> torch.Tensor:
    """Each listed pair's clearance: segment distance minus the radii (negative: overlap).

    Args:
        points: (..., P, k) link points.
        capsules: (start index, end index, radius) into the points.
        pairs: capsule index pairs to test (the non-adjacent ones).
    Returns:
        (..., len(pairs)).
    """
    values = []
    for i, j in pairs:
        (a0, a1, ra), (b0, b1, rb) = capsules[i], capsules[j]
        dist = segment_distance(points[..., a0, :], points[..., a1, :], points[..., b0, :], points[..., b1, :])
        values.append(dist - (ra + rb))
    return torch.stack(values, dim=-1) if values else points.new_zeros(*points.shape[:-2], 0)


def capsules_collide(
    points: torch.Tensor, capsules: Sequence[tuple[int, int, float]], pairs: Sequence[tuple[int, int]]
) -> torch.Tensor:
    """Whether any listed pair of capsules overlaps (clearance < 0): bool (...)."""
    return (capsule_clearances(points, capsules, pairs) < 0).any(-1)
