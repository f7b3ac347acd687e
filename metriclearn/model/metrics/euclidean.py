"""`Euclidean`: the fixed identity-shaped metric, the baseline every learned metric is compared with.

>>> Euclidean(4).matrix()[0, 0].item()   # I / sqrt(d) under the Frobenius normalisation
0.5
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.metric import Metric

__all__ = ["Euclidean"]


class Euclidean(Metric):
    """M proportional to the identity: no shape parameters (the ``"free"`` model learns its scale only).

    Args:
        dof, continuous, normalization: see `Metric`.
    """

    def __init__(
        self, dof: int, continuous: Sequence[bool] | torch.Tensor | None = None, normalization: str = "frobenius"
    ):
        super().__init__(dof, continuous, normalization)

    def shape(self) -> torch.Tensor:
        return torch.eye(self.dof, dtype=torch.float64, device=self.continuous.device)

    def _set_shape_(self, shape: torch.Tensor) -> None:
        identity = torch.eye(self.dof, dtype=torch.float64) / self.dof**0.5
        if not torch.allclose(shape, identity, rtol=0.0, atol=1e-12):
            raise MetricLearnError(
                f"Euclidean.from_matrix expects a multiple of the identity, got {shape.tolist()} (scaled)"
            )
