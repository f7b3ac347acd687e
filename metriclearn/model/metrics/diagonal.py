"""`Diagonal`: positive joint costs, no correlations (the paper's 7-DOF model).

>>> import torch
>>> metric = Diagonal.from_matrix(torch.diag(torch.tensor([1.0, 4.0, 2.0], dtype=torch.float64)), normalization="free")
>>> [round(c, 12) for c in metric.costs().tolist()]
[1.0, 4.0, 2.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.metric import Metric, raw_from_costs, relative_costs

__all__ = ["Diagonal"]


class Diagonal(Metric):
    """M = diag(c) up to scale, c = `relative_costs`(raw), so every c_i > 0 and c_max / c_min < MAX_COST_RATIO.

    Args:
        dof, continuous, normalization: see `Metric`.

    Parameters: ``raw_costs`` (d,), zero at initialisation (the Euclidean metric).
    """

    def __init__(
        self, dof: int, continuous: Sequence[bool] | torch.Tensor | None = None, normalization: str = "frobenius"
    ):
        super().__init__(dof, continuous, normalization)
        self.raw_costs = nn.Parameter(torch.zeros(dof, dtype=torch.float64))

    def shape(self) -> torch.Tensor:
        return torch.diag(relative_costs(self.raw_costs))

    def _set_shape_(self, shape: torch.Tensor) -> None:
        off_diagonal = shape - torch.diag(shape.diagonal())
        if float(off_diagonal.abs().max()) > 1e-12:
            raise MetricLearnError(f"Diagonal.from_matrix expects a diagonal matrix, got {shape.tolist()} (scaled)")
        self.raw_costs.copy_(raw_from_costs(shape.diagonal()))
