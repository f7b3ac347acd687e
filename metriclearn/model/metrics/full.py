"""`Full`: joint costs and correlations, M = diag(s) R diag(s) (the paper's 3-DOF model).

R's Cholesky factor comes from an unconstrained vector of d(d-1)/2 values through
`torch.distributions.transforms.CorrCholeskyTransform` (tanh partial correlations and
stick-breaking). An optional LKJ(eta) prior on R adds `log_prior()` to a MAP objective.

>>> import torch
>>> metric = Full(3, lkj_eta=2.0)
>>> metric.correlations().diagonal().tolist(), metric.log_prior().shape
([1.0, 1.0, 1.0], torch.Size([]))
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.distributions import LKJCholesky
from torch.distributions.transforms import CorrCholeskyTransform

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.metric import Metric, raw_from_costs, relative_costs

__all__ = ["CORRELATION_FLOOR", "Full"]

# R = (1 - floor) L L^T + floor I: a correlation matrix with eigenvalues >= floor even when the
# transform's partial correlations saturate at +-1 (extreme raw values).
CORRELATION_FLOOR = 1e-6


class Full(Metric):
    """A full SPD metric M = diag(s) R diag(s) up to scale, s_i^2 the joint costs, R the correlations.

    Args:
        dof: number of joints d >= 2.
        continuous, normalization: see `Metric`.
        lkj_eta: concentration of an LKJ prior on R (eta > 0; 1 is uniform over correlation
            matrices, > 1 favours weak correlations); None for no prior (maximum likelihood).

    Parameters: ``raw_costs`` (d,) and ``raw_correlations`` (d(d-1)/2,), zero at
    initialisation (the Euclidean metric).
    """

    def __init__(
        self,
        dof: int,
        continuous: Sequence[bool] | torch.Tensor | None = None,
        normalization: str = "frobenius",
        lkj_eta: float | None = None,
    ):
        super().__init__(dof, continuous, normalization)
        if dof < 2:
            raise MetricLearnError(
                f"Full needs dof >= 2 (a 1-joint metric has no correlations; use 'diagonal'), got {dof}"
            )
        if lkj_eta is not None and not (
            isinstance(lkj_eta, (int, float)) and not isinstance(lkj_eta, bool) and lkj_eta > 0
        ):
            raise MetricLearnError(f"lkj_eta must be a positive number or None, got {lkj_eta!r}")
        self.lkj_eta = None if lkj_eta is None else float(lkj_eta)
        self.raw_costs = nn.Parameter(torch.zeros(dof, dtype=torch.float64))
        self.raw_correlations = nn.Parameter(torch.zeros(dof * (dof - 1) // 2, dtype=torch.float64))
        self._transform = CorrCholeskyTransform()

    def correlation_matrix(self) -> torch.Tensor:
        """R: (d, d), unit diagonal, eigenvalues >= CORRELATION_FLOOR."""
        factor = self._transform(self.raw_correlations)
        r = (1 - CORRELATION_FLOOR) * (factor @ factor.T) + CORRELATION_FLOOR * torch.eye(self.dof, dtype=factor.dtype)
        eye = torch.eye(self.dof, dtype=torch.bool, device=r.device)
        return torch.where(eye, torch.ones_like(r), (r + r.T) / 2)

    def shape(self) -> torch.Tensor:
        s = relative_costs(self.raw_costs).sqrt()
        return s[:, None] * self.correlation_matrix() * s[None, :]

    def log_prior(self) -> torch.Tensor:
        """LKJ(eta) log density (torch's `LKJCholesky`, of R's Cholesky factor); 0 without a prior."""
        if self.lkj_eta is None:
            return super().log_prior()
        factor = torch.linalg.cholesky(self.correlation_matrix())
        return LKJCholesky(self.dof, concentration=self.lkj_eta, validate_args=False).log_prob(factor)

    def _set_shape_(self, shape: torch.Tensor) -> None:
        sd = shape.diagonal().sqrt()
        r = shape / (sd[:, None] * sd[None, :])
        eye = torch.eye(self.dof, dtype=r.dtype)
        if float(torch.linalg.eigvalsh(r).min()) <= CORRELATION_FLOOR:
            raise MetricLearnError(
                f"Full.from_matrix: the correlations {r.tolist()} have an eigenvalue <= {CORRELATION_FLOOR:g}, "
                "the smallest this parameterisation represents"
            )
        factor = torch.linalg.cholesky((r - CORRELATION_FLOOR * eye) / (1 - CORRELATION_FLOOR))
        # the factor's rows have unit norm only up to rounding; renormalise before inverting the transform
        factor = factor / factor.norm(dim=-1, keepdim=True)
        self.raw_costs.copy_(raw_from_costs(shape.diagonal()))
        self.raw_correlations.copy_(self._transform.inv(factor))

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, lkj_eta={self.lkj_eta}"
