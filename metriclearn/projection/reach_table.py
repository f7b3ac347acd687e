"""`ReachTable`: configurations sampled within the limits, bucketed by where the end effector is.

Starts for a position task drawn from it lie within a cell of the target, so restoration moves
them little, and choosing the cheapest of them under each problem's metric puts starts where
the global minimum is likely to be: near the constraint and near q_start in the metric.
Random starts land ~2 rad (largest joint) from where they were drawn and need ~15 restoration
iterations. With 8 table starts of 24, jaco7 agrees with a 512-start search about as often as
with 48 random starts (docs/projection.md).
"""

from __future__ import annotations

import itertools
import math

import torch

from metriclearn.robots import Robot
from metriclearn.robots.cache import RobotCache

__all__ = ["ReachTable", "reach_table", "TABLE_SIZE", "CELL"]

#: Configurations in a robot's table (built once per robot definition; ~18 MB for jaco7).
TABLE_SIZE = 200_000
#: Edge of a workspace cell and the largest target distance of a table start (metres).
CELL = 0.1
#: Entries read per neighbouring cell (the table is in random order within a cell).
PER_CELL = 16


class ReachTable:
    """TABLE_SIZE configurations uniform within the limits (seed 0), sorted by workspace cell.

    >>> from metriclearn import robots
    >>> arm = robots.load("jaco7")
    >>> target = torch.tensor([[0.3, 0.2, 0.5]], dtype=torch.float64)
    >>> index, valid = reach_table(arm).near(target)
    >>> near = reach_table(arm).q[index[valid]]               # configurations within CELL of the target
    >>> bool(valid.any()), bool(((arm.end_effector(near) - target).norm(dim=-1) <= CELL).all())
    (True, True)
    """

    def __init__(self, robot: Robot, size: int = TABLE_SIZE, cell: float = CELL, seed: int = 0):
        q = robot.sample(size, torch.Generator().manual_seed(seed))
        position = robot.kinematics(q).position
        self.cell = cell
        self.dim = position.shape[-1]
        # Cells are numbered within a cube of half-width `span` cells around the base.
        self.span = math.ceil(float(position.abs().max()) / cell) + 1
        keys = self._keys(self._cells(position))
        order = keys.argsort(stable=True)
        self.q, self.position, self.keys = q[order], position[order], keys[order]
        self.offsets = torch.tensor(list(itertools.product((-1, 0, 1), repeat=self.dim)))

    def _cells(self, point: torch.Tensor) -> torch.Tensor:
        return torch.floor(point / self.cell).long()

    def _keys(self, cells: torch.Tensor) -> torch.Tensor:
        side = 2 * self.span + 1
        key = torch.zeros(cells.shape[:-1], dtype=torch.long)
        for k in range(self.dim):
            key = key * side + (cells[..., k] + self.span)
        return key

    def near(self, target: torch.Tensor, per_cell: int = PER_CELL) -> tuple[torch.Tensor, torch.Tensor]:
        """Table rows within `cell` of each target: index (N, C) and valid (N, C), C = 3^dim * per_cell."""
        n = target.shape[0]
        cells = self._cells(target).unsqueeze(1) + self.offsets  # (N, 3^dim, dim)
        inside = (cells.abs() <= self.span).all(-1)  # cells beyond the table's cube hold nothing
        keys = self._keys(cells.clamp(-self.span, self.span))
        start = torch.searchsorted(self.keys, keys)
        end = torch.searchsorted(self.keys, keys, right=True)
        index = start.unsqueeze(-1) + torch.arange(per_cell)
        valid = (index < end.unsqueeze(-1)) & inside.unsqueeze(-1)
        index = index.clamp_max(len(self.keys) - 1).reshape(n, -1)
        valid = valid.reshape(n, -1) & ((self.position[index] - target.unsqueeze(1)).norm(dim=-1) <= self.cell)
        return index, valid


#: The robot's table, built on first use, once per robot definition (`Robot.key`).
reach_table: RobotCache[ReachTable] = RobotCache(ReachTable)
