"""What a design believes about M before the answers: a point estimate and samples, per task.

`ParameterGaussian` is a Gaussian in a metric family's own parameters theta (the fit's
parameterisation, `metriclearn.model.metrics`), mapped to matrices through the family, so every
sample is SPD with the family's normalisation: a broad prior around the Euclidean metric
(mean 0, a scaled identity factor) and the Laplace approximation at a fit
(`metriclearn.design.laplace`) are both of this kind. `FixedSamples` holds given matrices, e.g.
bootstrap replicates of a fit. Both give `center` (d, d), the matrix the Fisher information is
taken at, and `draw(count, generator)` (count, d, d).

>>> import torch
>>> prior = ParameterGaussian.around_euclidean("full", 3, sd=0.5)
>>> prior.center.diagonal().tolist() == [3 ** -0.5] * 3, prior.draw(5, torch.Generator().manual_seed(0)).shape
(True, torch.Size([5, 3, 3]))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn
from torch.func import functional_call, vmap

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics import Metric, build_metric

__all__ = ["ParameterGaussian", "FixedSamples", "Posterior", "family_matrices"]


class _MatrixOf(nn.Module):
    """A metric's matrix as the module's forward, so `functional_call` can swap in parameters."""

    def __init__(self, metric: Metric):
        super().__init__()
        self.metric = metric

    def forward(self) -> torch.Tensor:
        return self.metric.matrix()


def family_matrices(metric: Metric, theta: torch.Tensor) -> torch.Tensor:
    """The metric's matrices at parameters theta (S, P), flattened in `named_parameters` order: (S, d, d)."""
    module = _MatrixOf(metric)
    names = [(name, p.numel()) for name, p in module.named_parameters()]
    if not names:
        return metric.matrix().detach().expand(theta.shape[0], metric.dof, metric.dof)

    def one(row: torch.Tensor) -> torch.Tensor:
        parts = torch.split(row, [size for _, size in names])
        return functional_call(module, {name: part for (name, _), part in zip(names, parts)}, ())

    return vmap(one)(theta).detach()


@dataclass(frozen=True)
class ParameterGaussian:
    """theta ~ N(mean, factor factor^T) in the parameters of `family` (mean (P,), factor (P, r)), M = M(theta)."""

    family: str
    dof: int
    mean: torch.Tensor
    factor: torch.Tensor
    continuous: Sequence[bool] | None = None
    normalization: str = "frobenius"
    options: tuple[tuple[str, object], ...] = ()

    @classmethod
    def around_euclidean(cls, family: str, dof: int, sd: float, normalization: str = "frobenius") -> ParameterGaussian:
        """Independent N(0, sd^2) parameters of `family`: centred on the Euclidean metric I/sqrt(d)."""
        if not sd > 0:
            raise MetricLearnError(f"prior_sd={sd!r}; expected a positive spread of the family's parameters")
        size = sum(p.numel() for p in build_metric(family, dof, normalization=normalization).parameters())
        return cls(
            family,
            dof,
            torch.zeros(size, dtype=torch.float64),
            sd * torch.eye(size, dtype=torch.float64),
            normalization=normalization,
        )

    def _metric(self) -> Metric:
        return build_metric(self.family, self.dof, self.continuous, self.normalization, **dict(self.options))

    @property
    def center(self) -> torch.Tensor:
        """M at the mean: (d, d)."""
        return family_matrices(self._metric(), self.mean[None])[0]

    def draw(self, count: int, generator: torch.Generator) -> torch.Tensor:
        """`count` matrices M(theta), theta from the Gaussian: (count, d, d)."""
        noise = torch.randn(count, self.factor.shape[1], dtype=torch.float64, generator=generator)
        return family_matrices(self._metric(), self.mean + noise @ self.factor.T)


@dataclass(frozen=True)
class FixedSamples:
    """Given samples of M (S, d, d), e.g. bootstrap replicates, with the estimate `center` (d, d) they scatter about."""

    center: torch.Tensor
    matrices: torch.Tensor

    def draw(self, count: int, generator: torch.Generator) -> torch.Tensor:
        """The stored samples, all of them (a sampler's `count` and `generator` have nothing to draw here)."""
        return self.matrices


Posterior = ParameterGaussian | FixedSamples
