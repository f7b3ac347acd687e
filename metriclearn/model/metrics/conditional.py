"""`Conditional`: a full metric whose joint costs and correlations change smoothly with the start, M(q_s).

M(q_s) = S(q_s) R(q_s) S(q_s) as `Full`'s, from the raw vector theta(q_s) (d raw log-costs, then
d(d-1)/2 raw partial correlations) = theta_0 + W phi(q_s), phi a small basis of the start's joint
angles:

- ``"fourier"`` (default): sin(k q_j) and cos(k q_j) for k = 1..`frequencies` and the joints in
  `joints` (every angle enters periodically, so a wrapped joint needs nothing more);
- ``"mlp"``: tanh(A f(q_s) + b), `hidden` units on those Fourier features f; A and b drawn from a
  generator seeded by `seed`;
- ``"none"`` (or `frequencies` = 0): no basis, theta(q_s) = theta_0, the constant `Full` metric.

W is zero at initialisation, so the metric starts constant and Euclidean as the other families
do. `log_prior()` is -strength/2 ||W||^2 (a Gaussian pull towards a constant metric) plus, with
`lkj_eta`, `Full`'s LKJ term on theta_0's correlations. ``"frobenius"`` gives ||M(q_s)||_F = 1 at
every start; ``"free"`` one learned scale shared by all starts. `matrix(q_start)` needs the
starts; `matrix()` without them raises MetricLearnError.

>>> import torch
>>> metric = Conditional(3, basis="fourier", frequencies=2, joints=[0])
>>> metric.features(torch.zeros(5, 3, dtype=torch.float64)).shape   # sin, cos of q_0 and 2 q_0
torch.Size([5, 4])
>>> metric.matrix(torch.zeros(5, 3, dtype=torch.float64)).shape
torch.Size([5, 3, 3])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import Enum

import torch
from torch import nn
from torch.distributions import LKJCholesky

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics.full import correlation_from_raw, lkj_concentration, raw_from_shape, shape_from_raw
from metriclearn.model.metrics.metric import LOG_SCALE_LIMIT, Metric, MetricOptionError, bounded

__all__ = ["Basis", "Conditional"]


class Basis(str, Enum):
    """How the start enters theta(q_s): Fourier features, a tanh MLP on them, or not at all."""

    FOURIER = "fourier"
    MLP = "mlp"
    NONE = "none"


def _integer(name: str, value: object, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise MetricOptionError(name, f" must be an int >= {least}, got {value!r}")
    return value


def _joints(joints: Sequence[int] | None, dof: int) -> list[int]:
    if joints is None:
        return list(range(dof))
    chosen = list(joints) if isinstance(joints, Sequence) and not isinstance(joints, str) else []
    if (
        not chosen
        or any(isinstance(j, bool) or not isinstance(j, int) or not 0 <= j < dof for j in chosen)
        or len(set(chosen)) != len(chosen)
    ):
        raise MetricOptionError(
            "joints",
            f"={joints!r}; expected None (null in YAML: every joint) or distinct joint indices in [0, {dof - 1}]",
        )
    return chosen


class Conditional(Metric):
    """A full metric M(q_s) = S(q_s) R(q_s) S(q_s) whose raw vector is theta_0 + W phi(q_s).

    Args:
        dof: number of joints d >= 2.
        continuous, normalization: see `Metric`.
        basis: "fourier", "mlp" or "none" (`Basis`).
        frequencies: the Fourier features' largest multiple k of each angle (>= 0; 0: no basis).
        joints: the start's joints the basis reads (None: all).
        hidden: the MLP's hidden units (>= 1; "mlp" only).
        strength: the Gaussian prior's precision on W (>= 0; 0: maximum likelihood).
        lkj_eta: an LKJ(eta) prior on theta_0's correlations, as `Full`'s; None for none.
        seed: seeds the MLP's first layer ("mlp" only).

    Parameters: ``raw_costs`` (d,) and ``raw_correlations`` (d(d-1)/2,) (theta_0, as `Full`'s),
    ``coefficients`` W (d(d+1)/2, F), F the basis' size, zero at initialisation; "mlp" adds
    ``hidden_weight`` (hidden, 2 J frequencies) and ``hidden_bias`` (hidden,).
    """

    conditional = True

    def __init__(
        self,
        dof: int,
        continuous: Sequence[bool] | torch.Tensor | None = None,
        normalization: str = "frobenius",
        basis: str = "fourier",
        frequencies: int = 1,
        joints: Sequence[int] | None = None,
        hidden: int = 8,
        strength: float = 1.0,
        lkj_eta: float | None = None,
        seed: int = 0,
    ):
        super().__init__(dof, continuous, normalization)
        if dof < 2:
            raise MetricLearnError(f"Conditional needs dof >= 2 (it is a full metric per start), got {dof}")
        if not isinstance(basis, str) or basis not in {b.value for b in Basis}:
            raise MetricOptionError("basis", f"={basis!r}; expected one of {[b.value for b in Basis]}")
        number = isinstance(strength, (int, float)) and not isinstance(strength, bool)
        if not number or not math.isfinite(strength) or strength < 0:
            raise MetricOptionError("strength", f" must be a finite number >= 0, got {strength!r}")
        self.basis = Basis(basis)
        self.frequencies = _integer("frequencies", frequencies, 0)
        self.hidden = _integer("hidden", hidden, 1)
        self.joints = _joints(joints, dof)
        seed = _integer("seed", seed, 0)  # read by "mlp" only, checked always
        self.strength, self.lkj_eta = float(strength), lkj_concentration(lkj_eta)
        inputs = 2 * len(self.joints) * self.frequencies
        self.register_buffer("multiples", torch.arange(1, self.frequencies + 1, dtype=torch.float64))
        off = self.basis is Basis.NONE or not inputs
        size = 0 if off else self.hidden if self.basis is Basis.MLP else inputs
        self.raw_costs = nn.Parameter(torch.zeros(dof, dtype=torch.float64))
        self.raw_correlations = nn.Parameter(torch.zeros(dof * (dof - 1) // 2, dtype=torch.float64))
        self.coefficients = nn.Parameter(torch.zeros(dof * (dof + 1) // 2, size, dtype=torch.float64))
        if self.basis is Basis.MLP and not off:
            generator = torch.Generator().manual_seed(seed)
            weight = torch.randn(self.hidden, inputs, generator=generator, dtype=torch.float64) / math.sqrt(inputs)
            self.hidden_weight = nn.Parameter(weight)
            self.hidden_bias = nn.Parameter(torch.randn(self.hidden, generator=generator, dtype=torch.float64))

    @property
    def size(self) -> int:
        """F, the number of basis functions (0: the basis is off and the metric constant)."""
        return self.coefficients.shape[1]

    def fourier(self, q_start: torch.Tensor) -> torch.Tensor:
        """sin(k q_j), cos(k q_j) for the joints j read and k = 1..frequencies: (..., d) -> (..., 2 J frequencies)."""
        angles = (q_start[..., self.joints, None] * self.multiples).flatten(-2)
        return torch.cat([angles.sin(), angles.cos()], dim=-1)

    def features(self, q_start: torch.Tensor) -> torch.Tensor:
        """phi(q_s): (..., d) -> (..., F)."""
        starts = self.check_start(q_start)
        if not self.size:
            return starts.new_zeros(*starts.shape[:-1], 0)
        features = self.fourier(starts)
        if self.basis is Basis.MLP:
            return torch.tanh(features @ self.hidden_weight.mT + self.hidden_bias)
        return features

    def raw(self, q_start: torch.Tensor) -> torch.Tensor:
        """theta(q_s) = theta_0 + W phi(q_s), then the log-scale for "free": (..., d) -> (..., d(d+1)/2 [+ 1]).

        Every parameter enters M(q_s) through this vector; `matrix_from_raw` takes it the rest of the way."""
        constant = torch.cat([self.raw_costs, self.raw_correlations])
        raw = constant + self.features(q_start) @ self.coefficients.mT
        if self.normalization == "free":
            raw = torch.cat([raw, self.log_scale.expand(*raw.shape[:-1], 1)], dim=-1)
        return raw

    def matrix_from_raw(self, raw: torch.Tensor) -> torch.Tensor:
        """M from raw vectors (..., d(d+1)/2 [+ 1]) (`raw`): (..., d, d), ||M||_F = 1 or the learned scale."""
        d = self.dof
        shape = shape_from_raw(raw[..., :d], raw[..., d : d * (d + 1) // 2])
        shape = (shape + shape.mT) / 2  # exact symmetry despite rounding in the products
        scale = self.scale() if self.normalization != "free" else torch.exp(bounded(raw[..., -1], LOG_SCALE_LIMIT))
        return shape * (scale / torch.linalg.matrix_norm(shape))[..., None, None]

    def matrix(self, q_start: torch.Tensor | None = None) -> torch.Tensor:
        """M(q_s): starts q_start (..., d) -> (..., d, d) float64, SPD; MetricLearnError without a start."""
        if q_start is None:
            raise MetricLearnError(
                f"this conditional metric depends on the start: pass q_start of shape (..., {self.dof}) to "
                "matrix(), sq_dist(), costs() and correlations()"
            )
        return self.matrix_from_raw(self.raw(q_start))

    def shape(self) -> torch.Tensor:
        raise MetricLearnError("a conditional metric has no single shape(); use matrix(q_start)")

    def log_prior(self) -> torch.Tensor:
        """-strength/2 ||W||^2, plus LKJ(eta)'s log density of theta_0's correlations with `lkj_eta`: ()."""
        prior = -0.5 * self.strength * (self.coefficients**2).sum()
        if self.lkj_eta is None:
            return prior
        factor = torch.linalg.cholesky(correlation_from_raw(self.raw_correlations, self.dof))
        return prior + LKJCholesky(self.dof, concentration=self.lkj_eta, validate_args=False).log_prob(factor)

    def _set_shape_(self, shape: torch.Tensor) -> None:
        """theta_0 from `shape` (d, d), W = 0: the constant conditional metric (`from_matrix`)."""
        raw_costs, raw_correlations = raw_from_shape(shape, "Conditional.from_matrix")
        self.raw_costs.copy_(raw_costs)
        self.raw_correlations.copy_(raw_correlations)
        self.coefficients.zero_()

    def extra_repr(self) -> str:
        return (
            f"{super().extra_repr()}, basis={self.basis.value!r}, frequencies={self.frequencies}, "
            f"joints={self.joints}, hidden={self.hidden}, strength={self.strength}, lkj_eta={self.lkj_eta}"
        )
