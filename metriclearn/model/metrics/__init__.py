"""Learnable configuration-space metrics: SPD matrices M as nn.Modules, by family name.

Every family takes `dof`, `continuous` and `normalization` ("frobenius": ||M||_F = 1, the
paper's model; "free": a learned positive scale, the convex model) plus its own options, and
offers `matrix(q_start=None)`, `sq_dist(a, b, q_start=None)`, `costs()`, `correlations()` and
`log_prior()`. A constant family's M is one (d, d) matrix (broadcast to (..., d, d) when starts
(..., d) are given); `Conditional` ("conditional", `conditional = True`) has one M per start and
needs the starts.
`build_metric(family, dof, ...)` builds one by name, as `MetricLearner` does from its arguments
and `metriclearn.load_metric` from a checkpoint's stored hyper-parameters.

>>> import torch
>>> from metriclearn.model.metrics import METRICS, build_metric
>>> sorted(METRICS)
['conditional', 'diagonal', 'euclidean', 'full']
>>> build_metric("full", dof=3, continuous=[True, False, False]).matrix().shape
torch.Size([3, 3])
>>> build_metric("conditional", dof=3, joints=[0]).matrix(torch.zeros(4, 3, dtype=torch.float64)).shape
torch.Size([4, 3, 3])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.conditional import Conditional
from metriclearn.model.metrics.diagonal import Diagonal
from metriclearn.model.metrics.euclidean import Euclidean
from metriclearn.model.metrics.full import Full
from metriclearn.model.metrics.metric import NORMALIZATIONS, Metric

__all__ = ["METRICS", "NORMALIZATIONS", "Conditional", "Diagonal", "Euclidean", "Full", "Metric", "build_metric"]

METRICS: dict[str, type[Metric]] = {
    "euclidean": Euclidean,
    "diagonal": Diagonal,
    "full": Full,
    "conditional": Conditional,
}


def build_metric(
    family: str,
    dof: int,
    continuous: Sequence[bool] | torch.Tensor | None = None,
    normalization: str = "frobenius",
    **options,
) -> Metric:
    """The metric of the family registered as `family`; `options` go to its constructor."""
    if family not in METRICS:
        raise MetricLearnError(f"unknown metric family {family!r}; expected one of {sorted(METRICS)}")
    try:
        return METRICS[family](dof, continuous, normalization, **options)
    except TypeError as exc:
        raise MetricLearnError(f"metric family {family!r}: bad options {options!r} ({exc})") from None
