"""Each question's KL and its gradient and Hessian in a full metric's raw vector, in closed form.

A conditional metric (`metriclearn.model.metrics.Conditional`) measures question i by
M(raw_i), raw_i = (a, x[, tau]) its d raw log-costs, d(d-1)/2 raw partial correlations and, for
``"free"``, the log-scale (`Conditional.matrix_from_raw`): M = E Sh / ||Sh||_F with Sh = diag(s)
R diag(s), s^2 = softmax(a) + COST_FLOOR, R = (1 - CORRELATION_FLOOR) L L^T off the diagonal
(L the stick-breaking factor of tanh(x)) and E = exp(bounded(tau)) or 1. The KL depends on M
through the m distances d_j = delta_j^T M delta_j alone, so

    grad = D^T g,   Hessian = D^T Lambda D + sum_j g_j Hessian(d_j),

with D (m, R) the distances' Jacobian, g = w (f - sum(f) sigma) and Lambda = w sum(f) (diag sigma -
sigma sigma^T); sum_j g_j d_j = E tr(Sh G) / ||Sh||_F with G = sum_j g_j delta_j delta_j^T, whose
Hessian needs only Sh's Jacobian and its second derivatives contracted with one symmetric
matrix (`_Shape.curvature`). Each stage's derivatives are written out (softmax, square root,
tanh, the stick-breaking products), so a question costs a few small tensor products instead of
an autograd pass per raw coordinate. `ConditionalObjective.derivatives` uses it; its tests check
it against `torch.func` on the same function.

>>> import torch
>>> from metriclearn.model.metrics import Conditional
>>> metric = Conditional(3, normalization="free", joints=[0])
>>> raw = torch.zeros(5, 7, dtype=torch.float64)
>>> start, choices = torch.zeros(5, 3, dtype=torch.float64), torch.rand(5, 4, 3, dtype=torch.float64)
>>> kl, gradient, hessian = question_derivatives(metric, raw, start, choices, torch.full((5, 4), 0.25))
>>> kl.shape, gradient.shape, hessian.shape
(torch.Size([5]), torch.Size([5, 7]), torch.Size([5, 7, 7]))
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.model import choice_model
from metriclearn.model.metrics import Conditional
from metriclearn.model.metrics.full import CORRELATION_FLOOR
from metriclearn.model.metrics.metric import COST_FLOOR, LOG_SCALE_LIMIT, bounded

__all__ = ["question_derivatives"]


def _cost_derivatives(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """s = sqrt(softmax(a) + COST_FLOOR) and its derivatives: a (n, d) -> s (n, d), ds_k/da_l (n, d, d),
    d2s_k/da_l da_m (n, d, d, d)."""
    p = torch.softmax(a, dim=-1)
    s = (p + COST_FLOOR).sqrt()
    eye = torch.eye(a.shape[-1], dtype=a.dtype, device=a.device)
    jp = torch.diag_embed(p) - p[..., :, None] * p[..., None, :]  # dp_k/da_l
    centred = eye - p[..., None, :]  # (e_k - p)_l
    hp = p[..., :, None, None] * (centred[..., :, :, None] * centred[..., :, None, :] - jp[..., None, :, :])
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
class _Shape:
    """Sh = diag(s) R diag(s) (n, d, d) and its derivatives in w = (a, x): `jacobian` (n, d, d, d + X)."""

    s: torch.Tensor
    js: torch.Tensor
    hs: torch.Tensor
    factor: _Factor
    correlations: torch.Tensor
    correlation_jacobian: torch.Tensor
    value: torch.Tensor
    jacobian: torch.Tensor

    @staticmethod
    def of(a: torch.Tensor, x: torch.Tensor) -> _Shape:
        """The shape at raw log-costs a (n, d) and raw partial correlations x (n, X)."""
        d = a.shape[-1]
        s, js, hs = _cost_derivatives(a)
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
        return _Shape(s, js, hs, factor, r, dr, ss * r, jacobian)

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


def _scale(metric: Conditional, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """E and its first and second derivatives in tau, each (n,): exp(bounded(tau)) for "free", else 1, 0, 0."""
    if metric.normalization != "free":
        one = torch.ones_like(raw[..., 0])
        return one, torch.zeros_like(one), torch.zeros_like(one)
    t = torch.tanh(raw[..., -1] / LOG_SCALE_LIMIT)
    e = torch.exp(bounded(raw[..., -1], LOG_SCALE_LIMIT))
    slope = 1 - t**2
    return e, e * slope, e * (slope**2 - 2 * t * slope / LOG_SCALE_LIMIT)


def question_derivatives(
    metric: Conditional,
    raw: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Each question's weighted KL at M = metric.matrix_from_raw(raw) and its gradient and Hessian in raw.

    raw (n, R) (`Conditional.raw`), start (n, d), choices (n, m, d), probs (n, m), weights (n,) (None: 1)
    -> (n,), (n, R), (n, R, R). The KL is `choice_model`'s at `matrix_from_raw`, as the objective's value.
    """
    d = metric.dof
    x_end = d * (d + 1) // 2
    weights = torch.ones_like(raw[..., 0]) if weights is None else weights
    log_sigma = choice_model.choice_log_probabilities(metric.matrix_from_raw(raw), start, choices, metric.continuous)
    kl = weights * choice_model.kl_divergence(probs, log_sigma)
    sigma, total = log_sigma.exp(), probs.sum(-1)
    shape = _Shape.of(raw[..., :d], raw[..., d:x_end])
    delta = choice_model.wrapped_difference(start[..., None, :], choices, metric.continuous)  # (n, m, d)
    outer = delta[..., :, None] * delta[..., None, :]  # (n, m, d, d)
    quadratic = torch.einsum("njab,nab->nj", outer, shape.value)
    dq = torch.einsum("njab,nabw->njw", outer, shape.jacobian)
    norm2 = (shape.value**2).sum((-2, -1))
    norm = norm2.sqrt()
    dnorm2 = 2 * torch.einsum("nab,nabw->nw", shape.value, shape.jacobian)
    e, de, d2e = _scale(metric, raw)
    h = quadratic / norm[..., None]  # d_j / E
    dh = dq / norm[..., None, None] - quadratic[..., None] * dnorm2[..., None, :] / (2 * norm**3)[..., None, None]
    free = raw.shape[-1] > x_end
    jac = e[..., None, None] * dh  # the distances' Jacobian in raw
    if free:
        jac = torch.cat([jac, de[..., None, None] * h[..., None]], -1)
    g = weights[..., None] * (probs - total[..., None] * sigma)  # dKL/dd_j
    lam = (weights * total)[..., None, None] * (torch.diag_embed(sigma) - sigma[..., :, None] * sigma[..., None, :])
    f = (g * quadratic).sum(-1)
    df = torch.einsum("nj,njw->nw", g, dq)
    mixing = (
        torch.einsum("nj,njab->nab", g, outer) / norm[..., None, None] - (f / norm**3)[..., None, None] * shape.value
    )
    jtj = torch.einsum("nabv,nabw->nvw", shape.jacobian, shape.jacobian)
    cross = df[..., :, None] * dnorm2[..., None, :]
    d2h = (
        shape.curvature(mixing)
        - (f / norm**3)[..., None, None] * jtj
        - (cross + cross.mT) / (2 * norm**3)[..., None, None]
        + (0.75 * f / norm**5)[..., None, None] * dnorm2[..., :, None] * dnorm2[..., None, :]
    )
    second = e[..., None, None] * d2h
    if free:  # the log-scale's row and column
        dh_f = df / norm[..., None] - f[..., None] * dnorm2 / (2 * norm**3)[..., None]
        column = (de[..., None] * dh_f)[..., None]
        corner = (d2e * f / norm)[..., None, None]
        second = torch.cat([torch.cat([second, column], -1), torch.cat([column.mT, corner], -1)], -2)
    gradient = torch.einsum("nj,njr->nr", g, jac)
    hessian = jac.mT @ lam @ jac + second
    return kl, gradient, (hessian + hessian.mT) / 2
