"""Learnable configuration-space metrics: SPD matrices M as nn.Modules, by family name.

Every family takes `dof`, `continuous` and `normalization` ("frobenius": ||M||_F = 1, the
paper's model; "free": a learned positive scale, the convex model) plus its own options, and
offers `matrix(q_start=None)`, `sq_dist(a, b, q_start=None)`, `costs()`, `correlations()` and
`log_prior()`. A constant family's M is one (d, d) matrix (broadcast to (..., d, d) when starts
(..., d) are given); `Conditional` ("conditional", `conditional = True`) has one M per start and
needs the starts.
`build_metric(family, dof, ...)` builds one by name, as `MetricLearner` does from its arguments
and `metriclearn.load_metric` from a checkpoint's stored hyper-parameters. A refused option
(`family_options` lists a family's; or the normalization) raises `MetricOptionError`, which carries
the option's name and reads ``strength must be ...`` or ``joints=[9]; expected ...``; its `keyed`
lets a command line name the option by its own key.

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

import inspect
from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.conditional import Conditional
from metriclearn.model.metrics.diagonal import Diagonal
from metriclearn.model.metrics.euclidean import Euclidean
from metriclearn.model.metrics.full import Full
from metriclearn.model.metrics.metric import NORMALIZATIONS, Metric, MetricOptionError

__all__ = [
    "METRICS",
    "NORMALIZATIONS",
    "Conditional",
    "Diagonal",
    "Euclidean",
    "Full",
    "Metric",
    "MetricOptionError",
    "build_metric",
    "family_options",
]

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
    """The metric of the family registered as `family`; `options` go to its constructor (an option it does not
    take, or refuses: MetricOptionError naming it; for one it does not take, the family's options too)."""
    if family not in METRICS:
        raise MetricLearnError(f"unknown metric family {family!r}; expected one of {sorted(METRICS)}")
    known = family_options(family)
    for name, value in options.items():
        if name not in known:
            raise MetricOptionError(
                name,
                f"={value!r}: metric family {family!r} has no option {name!r}; expected "
                f"{'one of ' + ', '.join(known) if known else 'none'}",
            )
    return METRICS[family](dof, continuous, normalization, **options)


def family_options(family: str) -> tuple[str, ...]:
    """The names of the options the family registered as `family` takes (its constructor's arguments after
    dof, continuous and normalization).

    >>> family_options("full"), family_options("diagonal")
    (('lkj_eta',), ())
    """
    parameters = list(inspect.signature(METRICS[family].__init__).parameters)
    return tuple(parameters[4:])  # self, dof, continuous, normalization
