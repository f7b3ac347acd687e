"""Capsule self-collision: distances between link segments."""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["segment_distance", "capsules_collide"]


def segment_distance(p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Shortest distance between segments [p1, q1] and [p2, q2]: (..., k) x 4 -> (...).

    Ericson, *Real-Time Collision Detection*, 5.1.9, with every branch evaluated so it batches.

    >>> o = torch.zeros(3, dtype=torch.float64)
    >>> x = torch.tensor([1.0, 0, 0], dtype=torch.float64)
    >>> float(segment_distance(o, x, o + torch.tensor([0, 1.0, 0]).double(), x + torch.tensor([0, 1.0, 0]).double()))
    1.0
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
    return (closest1 - closest2).norm(dim=-1)


def capsules_collide(
    points: torch.Tensor, capsules: Sequence[tuple[int, int, float]], pairs: Sequence[tuple[int, int]]
) -> torch.Tensor:
    """Whether any listed pair of capsules overlaps.

    Args:
        points: (..., P, k) link points.
        capsules: (start index, end index, radius) into the points.
        pairs: capsule index pairs to test (the non-adjacent ones).
    Returns:
        bool (...).
    """
    hit = torch.zeros(points.shape[:-2], dtype=torch.bool, device=points.device)
    for i, j in pairs:
        (a0, a1, ra), (b0, b1, rb) = capsules[i], capsules[j]
        dist = segment_distance(points[..., a0, :], points[..., a1, :], points[..., b0, :], points[..., b1, :])
        hit = hit | (dist < ra + rb)
    return hit
