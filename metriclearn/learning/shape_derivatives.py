"""The shape Sh(w) of a metric family and its derivatives in the raw parameters w, in closed form.

Every family measures by M = E Sh / ||Sh||_F (`metriclearn.model.metrics.Metric.matrix`), E = 1
(``"frobenius"``) or exp(bounded(tau)) (``"free"``, `scale_derivatives`). The full family's shape
(`FullShape`, also each question's shape of a conditional metric) is Sh = diag(s) R diag(s),
s^2 = softmax(a) + COST_FLOOR (`relative_costs`), R = (1 - CORRELATION_FLOOR) L L^T off the
diagonal with L the stick-breaking factor of tanh(x), in w = (a, x). It gives `value` (n, d, d),
`jacobian` dSh/dw (n, d, d, W) and `curvature(weights)`, sum_ab weights_ab d2 Sh_ab / dw dw for
symmetric weights, with every stage's derivatives written out (softmax, square root, tanh, the
stick-breaking products), so a batch costs a few small tensor products instead of an autograd
pass per parameter. `unit_contraction` takes a shape to
tr(W Sh) / ||Sh||_F, the part of any function of M that its second derivatives in w need:
for a loss of M with gradient G = dloss/dM, the Hessian in w is J^T K J + E d2[tr(G Sh) / ||Sh||_F],
J the Jacobian of M and K the loss's Hessian in M; `scaled_jacobian` and `scaled_contraction` add the
scale E and, for ``"free"``, tau's row and column. `raw_derivatives` and `BatchedObjective` use them;
their tests check them against autograd.

>>> import torch
>>> shape = FullShape.of(torch.zeros(2, 3, dtype=torch.float64), torch.zeros(2, 3, dtype=torch.float64))
>>> shape.value.shape, shape.jacobian.shape
(torch.Size([2, 3, 3]), torch.Size([2, 3, 3, 6]))
>>> value, gradient, hessian = unit_contraction(shape, torch.eye(3, dtype=torch.float64).expand(2, 3, 3))
>>> value                                   # tr(Sh) / ||Sh||_F at the Euclidean shape I/3: sqrt(3)
tensor([1.7321, 1.7321], dtype=torch.float64)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.model.metrics.full import CORRELATION_FLOOR
from metriclearn.model.metrics.metric import COST_FLOOR, LOG_SCALE_LIMIT, bounded

__all__ = [
    "FullShape",
    "cost_derivatives",
    "scale_derivatives",
    "scaled_contraction",
    "scaled_jacobian",
    "unit_contraction",
]


def cost_derivatives(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """s = sqrt(softmax(a) + COST_FLOOR) and its derivatives: a (n, d) -> s (n, d), ds_k/da_l (n, d, d),
    d2s_k/da_l da_m (n, d, d, d)."""
    p = torch.softmax(a, dim=-1)
    eye = torch.eye(a.shape[-1], dtype=a.dtype, device=a.device)
    jp = torch.diag_embed(p) - p[..., :, None] * p[..., None, :]  # dp_k/da_l
    centred = eye - p[..., None, :]  # (e_k - p)_l
    hp = p[..., :, None, None] * (centred[..., :, :, None] * centred[..., :, None, :] - jp[..., None, :, :])
    s = (p + COST_FLOOR).sqrt()
    js = jp / (2 * s[..., :, None])
    hs = hp / (2 * s[..., :, None, None]) - jp[..., :, :, None] * jp[..., :, None, :] / (4 * s**3)[..., None, None]
    return s, js, hs


class _Factor:
    """R's stick-breaking factor L (n, d, d) from raw partial correlations x (n, X), X = d(d-1)/2, and its
    derivatives. x's entry i is row a_i's l_i-th value (row-major below the diagonal) and moves that row
    alone: `jacobian` (n, X, d) holds dL[a_i, k] / dx_i. The values are `correlation_cholesky`'s; where it clamps
    tanh(x) to 1 - eps the derivatives here keep 1 - tanh^2 (about 4e-16) rather than the clamp's 0."""

    def __init__(self, x: torch.Tensor, dof: int):
        d, options = dof, {"dtype": x.dtype, "device": x.device}
        z = torch.tanh(x)
        eps = torch.finfo(z.dtype).eps
        z = z.clamp(min=-1 + eps, max=1 - eps)
        self.rows, cols = torch.tril_indices(d, d, offset=-1, device=x.device)
        r = x.new_zeros(*x.shape[:-1], d, d)
        r[..., self.rows, cols] = z  # z_ak for k < a, else 0
        self.q2 = 1 - r**2  # 1 - z_ak^2, and 1 where k >= a
        remaining = self.q2.sqrt()
        running = [torch.ones_like(remaining[..., 0])]
        for j in range(d - 1):
            running.append(running[-1] * remaining[..., j])
        self.p = torch.stack(running, dim=-1)  # P_ak = prod_{l < k} sqrt(1 - z_al^2)
        self.ztilde = r + torch.eye(d, **options)  # L_ak = ztilde_ak P_ak
        self.value = self.ztilde * self.p
        position = torch.arange(d, device=x.device)
        self.lt = (position[: d - 1, None] < position[None, :]).to(x.dtype)  # [l, k]: l < k
        self.valid = (position[: d - 1][None, :] < position[:, None]).to(x.dtype)  # [a, l]: l < a
        self.z = r[..., : d - 1]  # z_al (n, d, d-1)
        # dL_ak / dx_al = P_ak ([l == k] (1 - z_ak^2) - [l < k] z_al ztilde_ak)
        eq = (position[: d - 1, None] == position[None, :]).to(x.dtype)  # [l, k]: l == k
        first = self.p[..., None, :] * (
            eq * self.q2[..., None, :] - self.lt * self.z[..., :, None] * self.ztilde[..., None, :]
        )  # [a, l, k]
        self.jacobian = first[..., self.rows, cols, :]  # (n, X, d): row a_i, value l_i = cols_i

    def product(self) -> torch.Tensor:
        """sum_k dL[a, k] / dx_i L[b, k] at a = a_i: (n, X, d) over b."""
        return self.jacobian @ self.value.mT

    def curvature(self, weights: torch.Tensor) -> torch.Tensor:
        """sum_ab weights_ab d2(L L^T)_ab / dx dx for symmetric weights (n, d, d): (n, X, X)."""
        d = weights.shape[-1]
        rows = self.rows
        outer = weights[..., rows, :][..., rows] * (self.jacobian @ self.jacobian.mT)
        # sum_k c_ak d2L_ak / dx_al dx_am, c = weights L, from the derivatives of L_ak = ztilde_ak P_ak
        c = weights @ self.value
        alpha, beta = c * self.ztilde * self.p, c * self.q2 * self.p
        both = self.lt.mT[:, :, None] * self.lt.mT[:, None, :]  # [k, l, m]: l < k and m < k
        tail = torch.einsum("nak,klm->nalm", alpha, both)
        zz = self.z[..., :, None] * self.z[..., None, :] - torch.diag_embed(self.q2[..., : d - 1])
        cross = beta[..., : d - 1, None] * self.lt[: d - 1, : d - 1].mT * self.z[..., None, :]  # [l, m]: m < l
        diagonal = torch.diag_embed(2 * (alpha * self.q2)[..., : d - 1])
        local = (zz * tail - cross - cross.mT - diagonal) * self.valid[:, :, None] * self.valid[:, None, :]
        block = torch.zeros_like(outer)
        row_start = rows * (rows - 1) // 2  # x's index of row a_i's first value
        within = torch.arange(len(rows), device=rows.device) - row_start
        same = rows[:, None] == rows[None, :]
        i, j = same.nonzero().unbind(-1)
        block[..., i, j] = local[..., rows[i], within[i], within[j]]
        return 2 * (outer + block)


@dataclass(frozen=True)
class FullShape:
    """The full family's Sh = diag(s) R diag(s) (n, d, d) and its derivatives in w = (a, x): `value`, `jacobian`
    (n, d, d, d + X)."""

    s: torch.Tensor
    js: torch.Tensor
    hs: torch.Tensor
    factor: _Factor
    correlations: torch.Tensor
    correlation_jacobian: torch.Tensor
    value: torch.Tensor
    jacobian: torch.Tensor

    @staticmethod
    def of(a: torch.Tensor, x: torch.Tensor) -> FullShape:
        """The shape at raw log-costs a (n, d) and raw partial correlations x (n, X)."""
        d = a.shape[-1]
        s, js, hs = cost_derivatives(a)
        factor = _Factor(x, d)
        eye = torch.eye(d, dtype=a.dtype, device=a.device)
        off = (1 - CORRELATION_FLOOR) * (1 - eye)  # R's unit diagonal does not move
        onehot = (factor.rows[None, :] == torch.arange(d, device=a.device)[:, None]).to(a.dtype)  # [a, i]: a == a_i
        product = onehot[:, None, :] * factor.product().mT[..., None, :, :]  # [a, b, i]
        dr = off[..., None] * (product + product.transpose(-3, -2))
        r = factor.value @ factor.value.mT
        r = torch.where(eye.bool(), torch.ones_like(r), (1 - CORRELATION_FLOOR) * r + CORRELATION_FLOOR * eye)
        ss = s[..., :, None] * s[..., None, :]
        cost = (js[..., :, None, :] * s[..., None, :, None] + s[..., :, None, None] * js[..., None, :, :]) * r[
            ..., None
        ]
        jacobian = torch.cat([cost, ss[..., None] * dr], dim=-1)
        return FullShape(s, js, hs, factor, r, dr, ss * r, jacobian)

    def curvature(self, weights: torch.Tensor) -> torch.Tensor:
        """sum_ab weights_ab d2 Sh_ab / dw dw for symmetric weights (n, d, d): (n, d + X, d + X)."""
        v = weights * self.correlations
        costs = 2 * (self.js.mT @ v @ self.js + torch.einsum("nk,nklm->nlm", (v @ self.s[..., None])[..., 0], self.hs))
        mixed = 2 * torch.einsum(
            "nal,nabx->nlx", self.js, (weights * self.s[..., None, :])[..., None] * self.correlation_jacobian
        )
        off = (1 - CORRELATION_FLOOR) * (1 - torch.eye(weights.shape[-1], dtype=v.dtype, device=v.device))
        correlations = self.factor.curvature(weights * self.s[..., :, None] * self.s[..., None, :] * off)
        return torch.cat([torch.cat([costs, mixed], -1), torch.cat([mixed.mT, correlations], -1)], -2)


def scale_derivatives(tau: torch.Tensor | None, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """E = exp(bounded(tau)) and its first and second derivatives in tau, each (n,); 1, 0, 0 (shaped as `like`'s
    first dimensions (n, ...)) for tau None (``"frobenius"``)."""
    if tau is None:
        one = torch.ones(like.shape[0], dtype=like.dtype, device=like.device)
        return one, torch.zeros_like(one), torch.zeros_like(one)
    t = torch.tanh(tau / LOG_SCALE_LIMIT)
    e = torch.exp(bounded(tau, LOG_SCALE_LIMIT))
    slope = 1 - t**2
    return e, e * slope, e * (slope**2 - 2 * t * slope / LOG_SCALE_LIMIT)


def scaled_jacobian(shape: FullShape, tau: torch.Tensor | None) -> torch.Tensor:
    """dM/dw of M = E Sh / ||Sh||_F (E = exp(bounded(tau)), 1 for tau None), with dM/dtau last where tau (n,) is
    given: (n, d, d, W [+ 1])."""
    value, jacobian = shape.value, shape.jacobian
    e, de, _ = scale_derivatives(tau, value)
    dnorm2 = 2 * torch.einsum("nab,nabw->nw", value, jacobian)
    norm = (value**2).sum((-2, -1)).sqrt()[..., None, None, None]
    unit = jacobian / norm - value[..., None] * dnorm2[..., None, None, :] / (2 * norm**3)
    scaled = e[:, None, None, None] * unit
    if tau is None:
        return scaled
    return torch.cat([scaled, (de[:, None, None, None] * value[..., None] / norm)], -1)


def unit_contraction(shape: FullShape, weights: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """F = tr(weights Sh) / ||Sh||_F for symmetric weights (n, d, d), its gradient (n, W) and Hessian (n, W, W) in w.

    With f = tr(weights Sh) and n2 = ||Sh||_F^2, F = f / sqrt(n2); the second derivatives of f and n2 are
    `curvature(weights)` and 2 (J^T J + `curvature(Sh)`), so they combine into one curvature of
    weights / n - (f / n^3) Sh.
    """
    value, jacobian = shape.value, shape.jacobian
    f = (weights * value).sum((-2, -1))
    df = torch.einsum("nab,nabw->nw", weights, jacobian)
    norm2 = (value**2).sum((-2, -1))
    norm = norm2.sqrt()
    dnorm2 = 2 * torch.einsum("nab,nabw->nw", value, jacobian)
    mixing = weights / norm[..., None, None] - (f / norm**3)[..., None, None] * value
    jtj = torch.einsum("nabv,nabw->nvw", jacobian, jacobian)
    cross = df[..., :, None] * dnorm2[..., None, :]
    hessian = (
        shape.curvature(mixing)
        - (f / norm**3)[..., None, None] * jtj
        - (cross + cross.mT) / (2 * norm**3)[..., None, None]
        + (0.75 * f / norm**5)[..., None, None] * dnorm2[..., :, None] * dnorm2[..., None, :]
    )
    gradient = df / norm[..., None] - f[..., None] * dnorm2 / (2 * norm**3)[..., None]
    return f / norm, gradient, hessian


def scaled_contraction(
    shape: FullShape, weights: torch.Tensor, tau: torch.Tensor | None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """E tr(weights Sh) / ||Sh||_F (E = exp(bounded(tau)), 1 for tau None), its gradient (n, W [+ 1]) and Hessian
    (n, W [+ 1], W [+ 1]) in w and, where tau (n,) is given, tau last (`unit_contraction` times E, and E's
    derivatives for tau's row and column)."""
    e, de, d2e = scale_derivatives(tau, shape.value)
    value, gradient, hessian = unit_contraction(shape, weights)
    scaled_gradient, scaled_hessian = e[:, None] * gradient, e[:, None, None] * hessian
    if tau is None:
        return e * value, scaled_gradient, scaled_hessian
    column = (de[:, None] * gradient)[..., None]
    corner = (d2e * value)[:, None, None]
    return (
        e * value,
        torch.cat([scaled_gradient, (de * value)[:, None]], -1),
        torch.cat([torch.cat([scaled_hessian, column], -1), torch.cat([column.mT, corner], -1)], -2),
    )
