"""Starts of one problem heading for the same minimum: the SQP's rows grouped by problem, and the duplicates among them.

`refine` runs many starts of each problem in one batch; a running start within `MERGE_TOL` of a
cheaper feasible start of its problem is heading for the same minimum, and is stopped.
`StartBlocks` groups the rows by problem, `cheaper_duplicates` finds those starts.

>>> blocks = StartBlocks.of(torch.tensor([5, 7, 5]), 3, torch.device("cpu"))
>>> blocks.table.tolist(), blocks.block.tolist(), blocks.position.tolist()
([[0, 2], [1, -1]], [0, 1, 0], [0, 0, 1])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.projection.problem import Problem

__all__ = ["MERGE_TOL", "StartBlocks", "cheaper_duplicates"]

#: Running starts closer than this (radians, largest entry of z) to a cheaper start of the same
#: problem are merged into it, every MERGE_EVERY iterations.
MERGE_TOL = 1e-2


@dataclass(frozen=True)
class StartBlocks:
    """Rows grouped by problem: table (B, W) of each problem's rows (-1 pads), and each row's
    problem block (N,) and place in it, position (N,)."""

    table: torch.Tensor
    block: torch.Tensor
    position: torch.Tensor

    @staticmethod
    def of(group: int | torch.Tensor, n: int, device: torch.device) -> StartBlocks:
        rows = torch.arange(n, device=device)
        if isinstance(group, int):
            return StartBlocks(rows.view(-1, group), rows // group, rows % group)
        block = torch.unique(group, return_inverse=True)[1]
        ordered, order = block.sort(stable=True)
        counts = torch.bincount(block)
        place = torch.empty_like(order)
        place[order] = rows - (counts.cumsum(0) - counts)[ordered]
        table = torch.full((len(counts), int(counts.max())), -1, dtype=torch.long, device=device)
        table[block, place] = rows
        return StartBlocks(table, block, place)


def cheaper_duplicates(
    problem: Problem, z: torch.Tensor, feasible: torch.Tensor, live: torch.Tensor, blocks: StartBlocks
) -> torch.Tensor:
    """Which running starts lie within MERGE_TOL of a cheaper feasible start of the same problem: bool (len(live),).

    Only the problems with running starts are costed (late on, a few of them).
    """
    d, width = z.shape[-1], blocks.table.shape[-1]
    used, owner = torch.unique(blocks.block[live], return_inverse=True)
    table = blocks.table[used]
    rows = table.clamp_min(0).flatten()
    cost = problem.take(rows).cost(z[rows]).view(-1, width)
    score = torch.where(feasible[rows].view(-1, width) & (table >= 0), cost, torch.inf)
    mine = blocks.position[live]
    own_cost = cost[owner, mine]
    gap = (z[rows].view(-1, width, d)[owner] - z[live].unsqueeze(1)).abs().amax(-1)  # (live, width)
    others = score[owner]
    cheaper = (others < own_cost.unsqueeze(-1)) | (
        (others == own_cost.unsqueeze(-1)) & (torch.arange(width, device=z.device) < mine.unsqueeze(-1))
    )
    return ((gap <= MERGE_TOL) & cheaper & torch.isfinite(others)).any(-1)
