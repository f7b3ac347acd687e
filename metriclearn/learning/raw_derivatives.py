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
matrix (`metriclearn.learning.shape_derivatives.scaled_contraction`), so a question costs a few
small tensor products instead of an autograd pass per raw coordinate. `ConditionalObjective.derivatives` uses it; its tests check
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

import torch

from metriclearn.learning.shape_derivatives import FullShape, scale_derivatives, scaled_contraction
from metriclearn.model import choice_model
from metriclearn.model.metrics import Conditional

__all__ = ["question_derivatives"]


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
    shape = FullShape.of(raw[..., :d], raw[..., d:x_end])
    delta = choice_model.wrapped_difference(start[..., None, :], choices, metric.continuous)  # (n, m, d)
    outer = delta[..., :, None] * delta[..., None, :]  # (n, m, d, d)
    quadratic = torch.einsum("njab,nab->nj", outer, shape.value)
    dq = torch.einsum("njab,nabw->njw", outer, shape.jacobian)
    norm = (shape.value**2).sum((-2, -1)).sqrt()
    dnorm2 = 2 * torch.einsum("nab,nabw->nw", shape.value, shape.jacobian)
    free = raw.shape[-1] > x_end
    e, de, _ = scale_derivatives(raw[..., -1] if free else None, raw)
    h = quadratic / norm[..., None]  # d_j / E
    dh = dq / norm[..., None, None] - quadratic[..., None] * dnorm2[..., None, :] / (2 * norm**3)[..., None, None]
    jac = e[..., None, None] * dh  # the distances' Jacobian in raw
    if free:
        jac = torch.cat([jac, de[..., None, None] * h[..., None]], -1)
    g = weights[..., None] * (probs - total[..., None] * sigma)  # dKL/dd_j
    lam = (weights * total)[..., None, None] * (torch.diag_embed(sigma) - sigma[..., :, None] * sigma[..., None, :])
    # sum_j g_j d_j = E tr(G Sh) / ||Sh||_F with G = sum_j g_j delta_j delta_j^T
    second = scaled_contraction(shape, torch.einsum("nj,njab->nab", g, outer), raw[..., -1] if free else None)[2]
    gradient = torch.einsum("nj,njr->nr", g, jac)
    hessian = jac.mT @ lam @ jac + second
    return kl, gradient, (hessian + hessian.mT) / 2
