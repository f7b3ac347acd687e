"""`Metric`: the base of the learnable configuration-space metrics (an SPD matrix M as an nn.Module).

A subclass supplies `shape()`, an SPD matrix up to scale. The base class fixes the scale by
the `normalization` and provides distances, joint costs and correlations:

- ``"frobenius"`` (the paper's model, default): M = S / ||S||_F, so ||M||_F = 1 and beta = 1;
- ``"free"`` (the convex model over the whole PSD cone): M = exp(tau) S / ||S||_F with a
  learned log-scale tau.

Any real parameter values, however extreme, give a finite SPD matrix: joint costs are a
softmax plus a floor (`relative_costs`), so they differ by less than `MAX_COST_RATIO`, and the
free scale passes through `bounded` into exp(+-`LOG_SCALE_LIMIT`).

>>> import torch
>>> from metriclearn.model.metrics import Diagonal
>>> metric = Diagonal(3, continuous=[True, False, False])
>>> round(float(torch.linalg.matrix_norm(metric.matrix().detach())), 12)
1.0
>>> metric.sq_dist(torch.zeros(3, dtype=torch.float64), torch.ones(3, dtype=torch.float64)).shape
torch.Size([])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import squared_distance

__all__ = [
    "COST_FLOOR",
    "LOG_SCALE_LIMIT",
    "MAX_COST_RATIO",
    "NORMALIZATIONS",
    "Metric",
    "MetricOptionError",
    "bounded",
    "raw_from_costs",
    "relative_costs",
    "unbounded",
]

NORMALIZATIONS = ("frobenius", "free")
# Largest ratio between two joint costs M_ii / M_jj; keeps cond(M) far from float64's limit.
MAX_COST_RATIO = 1e6
# relative_costs = softmax + COST_FLOOR, so max/min < (1 + COST_FLOOR) / COST_FLOOR = MAX_COST_RATIO.
COST_FLOOR = 1.0 / (MAX_COST_RATIO - 1.0)
# The free model's scale exp(tau) stays in [exp(-20), exp(20)].
LOG_SCALE_LIMIT = 20.0


class MetricOptionError(MetricLearnError):
    """A metric refused one of its options: `option` names it (``normalization`` or a family option), and the
    message is the option's name and then `detail`, ``strength must be a finite number >= 0, got -1``.

    `keyed` is the same refusal naming the option as a caller knows it (a command line by its config key), so
    that no caller reads the message to learn which option it was.

    >>> error = MetricOptionError("strength", " must be a finite number >= 0, got -1")
    >>> error.option, str(error), str(error.keyed("metric.options.strength"))
    ('strength', 'strength must be a finite number >= 0, got -1', 'metric.options.strength must be a finite number >= 0, got -1')
    """

    def __init__(self, option: str, detail: str, key: str | None = None):
        self.option, self.detail = option, detail
        self.key = option if key is None else key
        super().__init__(f"{self.key}{detail}")

    def __reduce__(self) -> tuple[type, tuple[str, str, str]]:  # pickles (to a worker process) with its fields
        return type(self), (self.option, self.detail, self.key)

    def keyed(self, key: str) -> MetricOptionError:
        """The same refusal, naming the option `key`."""
        return MetricOptionError(self.option, self.detail, key)


def bounded(x: torch.Tensor, limit: float) -> torch.Tensor:
    """Smooth increasing bijection of the reals onto (-limit, limit): limit * tanh(x / limit).

    Near 0 it is the identity to second order, so moderate parameters keep their meaning;
    extreme ones saturate instead of overflowing.
    """
    return limit * torch.tanh(x / limit)


def unbounded(y: torch.Tensor, limit: float, name: str) -> torch.Tensor:
    """Inverse of `bounded`; MetricLearnError when |y| >= limit (not representable)."""
    if not bool((y.abs() < limit).all()):
        raise MetricLearnError(f"{name} {y.tolist()} is outside the representable range (-{limit:.6g}, {limit:.6g})")
    return limit * torch.atanh(y / limit)


def relative_costs(raw: torch.Tensor) -> torch.Tensor:
    """Joint costs up to a common scale from unconstrained raw values: softmax(raw) + COST_FLOOR, (d,).

    The floor keeps every cost positive and within MAX_COST_RATIO of the largest; a joint whose
    cost heads for 0 reaches the floor while its raw value is still moderate, and the loss is
    then flat in it, so optimisers stop instead of chasing an ever-smaller cost.
    """
    return torch.softmax(raw, dim=-1) + COST_FLOOR


def raw_from_costs(costs: torch.Tensor) -> torch.Tensor:
    """Raw values whose `relative_costs` are proportional to `costs` (d,): the inverse used by `from_matrix`."""
    shares = costs * ((1 + len(costs) * COST_FLOOR) / costs.sum()) - COST_FLOOR  # = softmax(raw), sums to 1
    if not bool((shares > 0).all()):
        raise MetricLearnError(
            f"joint costs {costs.tolist()} differ by more than the representable ratio {MAX_COST_RATIO:g}"
        )
    return torch.log(shares)


def _continuous_mask(dof: int, continuous: Sequence[bool] | torch.Tensor | None) -> torch.Tensor:
    if continuous is None:
        return torch.zeros(dof, dtype=torch.bool)
    mask = torch.as_tensor(continuous)
    if mask.shape != (dof,) or mask.dtype not in (torch.bool, torch.int64, torch.int32):
        raise MetricLearnError(f"continuous must be {dof} booleans (one per joint), got {list(continuous)!r}")
    if mask.dtype != torch.bool:
        if not bool(((mask == 0) | (mask == 1)).all()):
            raise MetricLearnError(f"continuous must be {dof} booleans (one per joint), got {mask.tolist()!r}")
        mask = mask.bool()
    return mask.clone()


class Metric(nn.Module):
    """An SPD metric on a d-joint configuration space; parameters are float64.

    Args:
        dof: number of joints d.
        continuous: (d,) booleans, True where a joint is continuous (its differences are
            wrapped to (-pi, pi]); None means no continuous joints.
        normalization: ``"frobenius"`` (||M||_F = 1) or ``"free"`` (learned positive scale).

    Subclasses implement `shape()` -> (d, d) SPD, any positive scale. `conditional` is True for a
    family whose M depends on the start (`matrix(q_start)` then needs the start); the constant
    families' `matrix()` is one M, and `matrix(q_start)` broadcasts it to every start.
    """

    conditional: bool = False

    def __init__(
        self, dof: int, continuous: Sequence[bool] | torch.Tensor | None = None, normalization: str = "frobenius"
    ):
        super().__init__()
        if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
            raise MetricLearnError(f"dof must be a positive int, got {dof!r}")
        if normalization not in NORMALIZATIONS:
            raise MetricOptionError("normalization", f"={normalization!r}; expected one of {list(NORMALIZATIONS)}")
        self.dof = dof
        self.normalization = normalization
        self.register_buffer("continuous", _continuous_mask(dof, continuous))
        if normalization == "free":
            self.log_scale = nn.Parameter(torch.zeros((), dtype=torch.float64))

    def shape(self) -> torch.Tensor:
        """The SPD matrix up to scale: (d, d)."""
        raise NotImplementedError(f"{type(self).__name__} must implement shape()")

    def _set_shape_(self, shape: torch.Tensor) -> None:
        """Set the parameters so that `shape()` is proportional to `shape` (d, d), ||shape||_F = 1."""
        raise NotImplementedError(f"{type(self).__name__} must implement _set_shape_()")

    @classmethod
    def from_matrix(
        cls,
        matrix: torch.Tensor,
        continuous: Sequence[bool] | torch.Tensor | None = None,
        normalization: str = "frobenius",
        **options,
    ) -> Metric:
        """The metric of this family whose `matrix()` is `matrix` (d, d), e.g. a metric from the paper.

        Raises MetricLearnError when `matrix` is not SPD, not of this family, outside the
        representable range, or (``"frobenius"``) not of unit Frobenius norm.

        >>> import torch
        >>> from metriclearn.model.metrics import Full
        >>> m = torch.tensor([[2.0, 0.5, 0.0], [0.5, 1.0, 0.3], [0.0, 0.3, 1.0]], dtype=torch.float64)
        >>> metric = Full.from_matrix(m, normalization="free")
        >>> bool(torch.allclose(metric.matrix(), m, atol=1e-12))
        True
        """
        m = torch.as_tensor(matrix, dtype=torch.float64)
        if m.ndim != 2 or m.shape[0] != m.shape[1] or not bool(torch.isfinite(m).all()):
            raise MetricLearnError(
                f"{cls.__name__}.from_matrix expects a finite square (d, d) matrix, got {m.tolist()}"
            )
        if not torch.allclose(m, m.T, rtol=0.0, atol=1e-12 * float(m.abs().max())):
            raise MetricLearnError(f"{cls.__name__}.from_matrix expects a symmetric matrix, got {m.tolist()}")
        if float(torch.linalg.eigvalsh(m).min()) <= 0:
            raise MetricLearnError(f"{cls.__name__}.from_matrix expects a positive-definite matrix, got {m.tolist()}")
        norm = torch.linalg.matrix_norm(m)
        if normalization == "frobenius" and abs(float(norm) - 1.0) > 1e-9:
            raise MetricLearnError(
                f"{cls.__name__}.from_matrix: the 'frobenius' model needs ||M||_F = 1, got {float(norm):.12g} "
                "(divide the matrix by its norm or use normalization='free')"
            )
        metric = cls(m.shape[0], continuous, normalization, **options)
        with torch.no_grad():
            metric._set_shape_(m / norm)
            if normalization == "free":
                metric.log_scale.copy_(unbounded(torch.log(norm), LOG_SCALE_LIMIT, "log of the Frobenius norm"))
        return metric

    def scale(self) -> torch.Tensor:
        """||M||_F: 1 for ``"frobenius"``, the learned exp(tau) for ``"free"``: () float64."""
        if self.normalization == "free":
            return torch.exp(bounded(self.log_scale, LOG_SCALE_LIMIT))
        return torch.ones((), dtype=torch.float64, device=self.continuous.device)

    def matrix(self, q_start: torch.Tensor | None = None) -> torch.Tensor:
        """M: (d, d) float64, symmetric positive definite; with a start q_start (..., d) the same M for every
        start, broadcast to (..., d, d), the form a start-dependent (`conditional`) family gives."""
        s = self.shape()
        s = (s + s.T) / 2  # exact symmetry despite rounding in the products
        matrix = s * (self.scale() / torch.linalg.matrix_norm(s))
        if q_start is None:
            return matrix
        starts = self.check_start(q_start)
        return matrix.expand(*starts.shape[:-1], self.dof, self.dof)

    def check_start(self, q_start: torch.Tensor) -> torch.Tensor:
        """q_start as a float64 tensor (..., d); MetricLearnError naming its shape when its last dimension is not d."""
        starts = torch.as_tensor(q_start, dtype=torch.float64, device=self.continuous.device)
        if starts.ndim == 0 or starts.shape[-1] != self.dof:
            raise MetricLearnError(
                f"q_start of shape {tuple(starts.shape)} does not fit a {self.dof}-joint metric: "
                f"expected starts of shape (..., {self.dof})"
            )
        return starts

    def sq_dist(self, a: torch.Tensor, b: torch.Tensor, q_start: torch.Tensor | None = None) -> torch.Tensor:
        """Squared distances (a - b)^T M (a - b), continuous joints wrapped: broadcast (..., d) -> (...).

        `q_start` (..., d): the starts whose M measures each pair (a conditional family needs it; a
        constant one checks its shape and uses its one M)."""
        matrix = self.matrix(q_start)
        a, b = torch.as_tensor(a, dtype=matrix.dtype), torch.as_tensor(b, dtype=matrix.dtype)
        if a.shape[-1:] != (self.dof,) or b.shape[-1:] != (self.dof,):
            raise MetricLearnError(
                f"sq_dist expects configurations with {self.dof} joints in the last dimension, "
                f"got shapes {tuple(a.shape)} and {tuple(b.shape)}"
            )
        return squared_distance(a, b, matrix, self.continuous)

    def costs(self, q_start: torch.Tensor | None = None) -> torch.Tensor:
        """Joint costs, the diagonal of M: (d,), or (..., d) at starts q_start (..., d)."""
        return self.matrix(q_start).diagonal(dim1=-2, dim2=-1)

    def correlations(self, q_start: torch.Tensor | None = None) -> torch.Tensor:
        """Joint correlations R = diag(M)^-1/2 M diag(M)^-1/2: (d, d), unit diagonal; (..., d, d) at starts (..., d)."""
        matrix = self.matrix(q_start)
        inv_sd = matrix.diagonal(dim1=-2, dim2=-1).rsqrt()
        r = matrix * inv_sd[..., :, None] * inv_sd[..., None, :]
        eye = torch.eye(self.dof, dtype=torch.bool, device=r.device)
        return torch.where(eye, torch.ones_like(r), r)  # exactly 1, not 1 +- an ulp

    def log_prior(self) -> torch.Tensor:
        """Log prior density of the parameters (a MAP term); 0 unless a family defines one: ()."""
        return torch.zeros((), dtype=torch.float64, device=self.continuous.device)

    def extra_repr(self) -> str:
        return f"dof={self.dof}, continuous={self.continuous.tolist()}, normalization={self.normalization!r}"
