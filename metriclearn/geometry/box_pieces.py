"""The smooth pieces of a capsule's distance to a box, which the collision-free contacts hold.

A capsule's distance to a box is the least over its segment, and it has a kink wherever that
least is met at two places at once: a capsule lying flat on a face (its nearest point jumps
between its ends), a forearm across a board's front edge with its wrist on the board (between
the edge and the end), an end dipped into a board (the separating axis switches). The SQP
stalls at such a contact, ~1e-6 above the optimum. Its pieces are smooth there:

- end rows: each capsule end's signed distance to the box, minus the capsule's radius (two
  capsules of one radius that share an end share the row);
- edge rows: the capsule's distance to one edge of the box (a segment; in 2-D a corner, a
  segment of length 0), minus the radius.

Never below the capsule's own row, they decide no collision; a contact holds the piece where
the capsule's distance is met (`PieceRows.pieces`), with the same value and gradient there.
`Clearance` numbers them after its K inequalities (`Clearance.contact_names`) and evaluates them.

>>> import torch
>>> from metriclearn.geometry.scene import Box
>>> box_edges([Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))], 3).shape    # 12 edges, 2 ends each
torch.Size([1, 12, 2, 3])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.geometry.inequality import Inequality
from metriclearn.geometry.obstacle_distances import GRAZING, boxes_point_clearance, boxes_segment_clearance

__all__ = ["PieceRows", "piece_rows", "box_edges", "edge_index", "END_TIE"]

#: Where a segment meets a box, an end this close (metres) to its depth is where it is met.
END_TIE = 1e-12


@dataclass(frozen=True)
class PieceRows:
    """The piece rows of a table of K inequalities: rows (kind, box, code) to append (`Inequality.BOX_END`:
    2 * capsule + end; `Inequality.BOX_EDGE`: capsule * F + edge), their names, and for every row of the
    extended table its two end rows (R, 2) and its first edge row (R,) (-1: none); the boxes'
    edges (B, F, 2, k)."""

    rows: list[tuple[Inequality, int, int]]
    names: list[str]
    ends: torch.Tensor
    edge_base: torch.Tensor
    edges: torch.Tensor

    def pieces(self, index: torch.Tensor, box: torch.Tensor, a: torch.Tensor, b: torch.Tensor, boxes) -> torch.Tensor:
        """The piece met, for capsule-box rows `index` (M,) of boxes `box` (M,) and segments [a, b]
        (M, k): an end's row where the distance is met at the end (apart: the nearest point is
        the end; meeting the box: the end is as deep, to END_TIE), an edge's row where the capsule
        lies across it (apart, its nearest point inside it and on the edge), else the row: (M,)."""
        centers, half, rotation = boxes
        distance, _, _, s, _ = boxes_segment_clearance(a, b, box, centers, half, rotation)
        depth = torch.stack([boxes_point_clearance(p, box, centers, half, rotation)[0] for p in (a, b)], -1)
        apart = distance > GRAZING
        tie = torch.where(
            apart[:, None], torch.stack([s == 0, s == 1], -1), (depth - distance[:, None]).abs() <= END_TIE
        )
        ends = self.ends.to(index.device)[index]
        out = torch.where(tie.any(-1), torch.where(tie[:, 0], ends[:, 0], ends[:, 1]), index)
        local = ((a + s[:, None] * (b - a) - centers[box]).unsqueeze(-2) @ rotation[box]).squeeze(-2)
        clamped = local.abs() > half[box]
        on_edge = apart & (s > 0) & (s < 1) & (clamped.sum(-1) == 2)
        return torch.where(on_edge, self.edge_base.to(index.device)[index] + edge_index(local, clamped), out)


def piece_rows(table: list[tuple[Inequality, int, int]], names: list[str], capsules, boxes, dim: int) -> PieceRows:
    """The piece rows of the capsule-box rows (`Inequality.BOX`) of `table`, named after `names`."""
    box_rows = [row for row, (kind, _, _) in enumerate(table) if kind == Inequality.BOX]
    edges = box_edges(boxes, dim)
    per_box = edges.shape[1]
    total = len(table) + (2 + per_box) * len(box_rows)
    end_of, edge_base = torch.full((total, 2), -1, dtype=torch.long), torch.full((total,), -1, dtype=torch.long)
    rows, row_names, first = [], [], {}
    for row in box_rows:
        _, box, c = table[row]
        for e in (0, 1):
            # Two capsules of one radius sharing an end measure it with one row (the first).
            end_of[row, e] = first.setdefault((box, capsules[c][e], capsules[c][2]), len(table) + len(rows))
            rows.append((Inequality.BOX_END, box, 2 * c + e))
            row_names.append(f"{names[row]} end {e}")
    for row in box_rows:
        _, box, c = table[row]
        edge_base[row] = len(table) + len(rows)
        rows += [(Inequality.BOX_EDGE, box, c * per_box + f) for f in range(per_box)]
        row_names += [f"{names[row]} edge {f}" for f in range(per_box)]
    return PieceRows(rows, row_names, end_of, edge_base, edges)


def box_edges(boxes, dim: int) -> torch.Tensor:
    """Each box's edges (3-D, 12) or corners (2-D, 4, as segments of length 0) in the base frame,
    in `edge_index`'s order: (B, F, 2, k)."""
    out = []
    for o in boxes:
        center, half, rotation = (torch.tensor(x, dtype=torch.float64) for x in (o.center, o.half_extents, o.matrix()))
        features = []
        if dim == 3:
            for i in range(3):
                j, k = [axis for axis in range(3) if axis != i]
                for bj in (0, 1):
                    for bk in (0, 1):
                        ends = torch.zeros(2, 3, dtype=torch.float64)
                        ends[:, i] = torch.stack([-half[i], half[i]])
                        ends[:, j], ends[:, k] = (2 * bj - 1) * half[j], (2 * bk - 1) * half[k]
                        features.append(ends)
        else:
            for b0 in (0, 1):
                for b1 in (0, 1):
                    features.append(torch.stack([(2 * b0 - 1) * half[0], (2 * b1 - 1) * half[1]]).expand(2, 2))
        out.append(center + torch.stack(features) @ rotation.T)
    return torch.stack(out) if out else torch.zeros(0, 12 if dim == 3 else 4, 2, dim, dtype=torch.float64)


def edge_index(local: torch.Tensor, clamped: torch.Tensor) -> torch.Tensor:
    """The `box_edges` index of the edge (3-D) or corner (2-D) that points in box coordinates
    (M, k), two of their coordinates clamped (M, k), lie on: (M,)."""
    positive = (local > 0).long()
    if local.shape[-1] == 2:
        return positive[:, 0] * 2 + positive[:, 1]
    free = (~clamped).long().argmax(-1)
    others = torch.tensor([[1, 2], [0, 2], [0, 1]], device=local.device)[free]
    return (
        free * 4 + positive.gather(-1, others[:, :1]).squeeze(-1) * 2 + positive.gather(-1, others[:, 1:]).squeeze(-1)
    )
