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
from metriclearn.model.metrics.metric import Metric, MetricOptionError, raw_from_costs, relative_costs

__all__ = [
    "CORRELATION_FLOOR",
    "Full",
    "correlation_cholesky",
    "correlation_from_raw",
    "lkj_concentration",
    "raw_from_shape",
    "shape_from_raw",
]

# R = (1 - floor) L L^T + floor I: a correlation matrix with eigenvalues >= floor even when the
# transform's partial correlations saturate at +-1 (extreme raw values).
CORRELATION_FLOOR = 1e-6


_TRANSFORM = CorrCholeskyTransform()


def correlation_cholesky(raw: torch.Tensor, dof: int) -> torch.Tensor:
    """`CorrCholeskyTransform`'s forward map, the same operations: raw (..., d(d-1)/2) -> its factor (..., d, d).

    The strictly lower triangle is filled by a product with a constant 0/1 tensor rather than by masked
    assignment, so `torch.func` transforms (vmap of per-question Hessians) batch it without a slow fallback;
    it equals the transform's output bit for bit.
    """
    x = torch.tanh(raw)
    eps = torch.finfo(x.dtype).eps
    x = x.clamp(min=-1 + eps, max=1 - eps)
    rows, cols = torch.tril_indices(dof, dof, offset=-1, device=raw.device)
    place = torch.zeros(len(rows), dof, dof, dtype=raw.dtype, device=raw.device)
    place[torch.arange(len(rows)), rows, cols] = 1.0
    r = torch.einsum("...k,kab->...ab", x, place)
    # the stick-breaking factors sqrt(prod_{k < j} (1 - r_ik^2)), running products as cumprod forms them (the same
    # roundings) but with a plain product's derivatives: cumprod's second derivatives cost far more
    remaining = (1 - r**2).sqrt()
    running = [torch.ones_like(remaining[..., 0])]
    for j in range(dof - 1):
        running.append(running[-1] * remaining[..., j])
    return (r + torch.eye(dof, dtype=r.dtype, device=r.device)) * torch.stack(running, dim=-1)


def correlation_from_raw(raw: torch.Tensor, dof: int) -> torch.Tensor:
    """R from raw partial correlations (..., d(d-1)/2): (..., d, d), unit diagonal, eigenvalues >= CORRELATION_FLOOR."""
    factor = correlation_cholesky(raw, dof)
    eye = torch.eye(dof, dtype=factor.dtype, device=factor.device)
    r = (1 - CORRELATION_FLOOR) * (factor @ factor.mT) + CORRELATION_FLOOR * eye
    return torch.where(eye.bool(), torch.ones_like(r), (r + r.mT) / 2)


def shape_from_raw(raw_costs: torch.Tensor, raw_correlations: torch.Tensor) -> torch.Tensor:
    """diag(s) R diag(s), s^2 = `relative_costs`(raw_costs): raw_costs (..., d), raw_correlations (..., d(d-1)/2)
    -> (..., d, d), an SPD matrix up to scale."""
    s = relative_costs(raw_costs).sqrt()
    return s[..., :, None] * correlation_from_raw(raw_correlations, raw_costs.shape[-1]) * s[..., None, :]


def raw_from_shape(shape: torch.Tensor, caller: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The raw costs (d,) and raw partial correlations (d(d-1)/2,) whose `shape_from_raw` is proportional to
    `shape` (d, d); MetricLearnError (naming `caller`) when its correlations are beyond CORRELATION_FLOOR."""
    sd = shape.diagonal().sqrt()
    r = shape / (sd[:, None] * sd[None, :])
    eye = torch.eye(len(sd), dtype=r.dtype)
    if float(torch.linalg.eigvalsh(r).min()) <= CORRELATION_FLOOR:
        raise MetricLearnError(
            f"{caller}: the correlations {r.tolist()} have an eigenvalue <= {CORRELATION_FLOOR:g}, "
            "the smallest this parameterisation represents"
        )
    factor = torch.linalg.cholesky((r - CORRELATION_FLOOR * eye) / (1 - CORRELATION_FLOOR))
    # the factor's rows have unit norm only up to rounding; renormalise before inverting the transform
    factor = factor / factor.norm(dim=-1, keepdim=True)
    return raw_from_costs(shape.diagonal()), _TRANSFORM.inv(factor)


def lkj_concentration(lkj_eta: object) -> float | None:
    """The option `lkj_eta` as a float, None kept (no prior); MetricOptionError unless a positive number or None."""
    if lkj_eta is None:
        return None
    if isinstance(lkj_eta, bool) or not isinstance(lkj_eta, (int, float)) or not lkj_eta > 0:
        raise MetricOptionError("lkj_eta", f" must be a positive number or None (null in YAML), got {lkj_eta!r}")
    return float(lkj_eta)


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
        self.lkj_eta = lkj_concentration(lkj_eta)
        self.raw_costs = nn.Parameter(torch.zeros(dof, dtype=torch.float64))
        self.raw_correlations = nn.Parameter(torch.zeros(dof * (dof - 1) // 2, dtype=torch.float64))

    def correlation_matrix(self) -> torch.Tensor:
        """R: (d, d), unit diagonal, eigenvalues >= CORRELATION_FLOOR."""
        return correlation_from_raw(self.raw_correlations, self.dof)

    def shape(self) -> torch.Tensor:
        return shape_from_raw(self.raw_costs, self.raw_correlations)

    def log_prior(self) -> torch.Tensor:
        """LKJ(eta) log density (torch's `LKJCholesky`, of R's Cholesky factor); 0 without a prior."""
        if self.lkj_eta is None:
            return super().log_prior()
        factor = torch.linalg.cholesky(self.correlation_matrix())
        return LKJCholesky(self.dof, concentration=self.lkj_eta, validate_args=False).log_prob(factor)

    def _set_shape_(self, shape: torch.Tensor) -> None:
        raw_costs, raw_correlations = raw_from_shape(shape, "Full.from_matrix")
        self.raw_costs.copy_(raw_costs)
        self.raw_correlations.copy_(raw_correlations)

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, lkj_eta={self.lkj_eta}"
