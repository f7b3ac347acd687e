"""Closed-form derivatives against autograd: `question_derivatives` (each question's KL in its raw vector) and
the full family's `BatchedObjective.derivatives`."""

from __future__ import annotations

import pytest
import torch
from torch.func import grad, hessian, vmap

from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.raw_derivatives import question_derivatives
from metriclearn.model import choice_model
from metriclearn.model.metrics import Conditional

from checks import assert_close, gen


@pytest.mark.parametrize(("dof", "normalization"), [(7, "free"), (4, "frobenius"), (2, "free")])
def test_the_closed_form_is_autograds(dof, normalization):
    g = gen(dof)
    metric = Conditional(dof, [True] + [False] * (dof - 1), normalization, joints=[0])
    n, m = 12, 4
    raw = 1.5 * torch.randn(n, len(metric.raw(torch.zeros(dof, dtype=torch.float64))), generator=g, dtype=torch.float64)
    raw[0, dof] = 9.0  # a partial correlation near saturation
    raw[1, :dof] = torch.linspace(-6.0, 6.0, dof)  # joint costs far apart
    start = 3 * torch.randn(n, dof, generator=g, dtype=torch.float64)
    choices = start[:, None] + torch.randn(n, m, dof, generator=g, dtype=torch.float64)
    probs = torch.rand(n, m, generator=g, dtype=torch.float64)  # frequencies need not sum to 1
    weights = torch.rand(n, generator=g, dtype=torch.float64)

    def kl(r, s, c, p, w):
        log_sigma = choice_model.choice_log_probabilities(metric.matrix_from_raw(r), s, c, metric.continuous)
        return w * choice_model.kl_divergence(p, log_sigma)

    value, gradient, curvature = question_derivatives(metric, raw, start, choices, probs, weights)
    arguments = (raw, start, choices, probs, weights)
    assert_close(value, vmap(kl)(*arguments), atol=1e-13)
    assert_close(gradient, vmap(grad(kl))(*arguments), atol=1e-11)
    assert_close(curvature, vmap(hessian(kl))(*arguments), atol=1e-10)


@pytest.mark.parametrize(
    ("dof", "normalization", "options", "parameter_sd"),
    [(3, "frobenius", {}, None), (7, "free", {"lkj_eta": 2.0}, None), (4, "free", {}, 0.5)],
)
def test_the_full_familys_closed_form_derivatives_are_autograds_of_its_loss(dof, normalization, options, parameter_sd):
    """`BatchedObjective.derivatives` for the full family (its chain from M written out) against torch.autograd's
    gradient and Hessian of each problem's loss, with question weights, a prior and far-apart parameters."""
    g = gen(dof)
    b, n, m = 3, 10, 4
    start = 3 * torch.randn(n, dof, generator=g, dtype=torch.float64)
    choices = start[:, None] + torch.randn(n, m, dof, generator=g, dtype=torch.float64)
    probs = torch.softmax(torch.randn(b, n, m, generator=g, dtype=torch.float64), -1)
    weights = torch.rand(b, n, generator=g, dtype=torch.float64)
    continuous = [True] + [False] * (dof - 1)
    objective = BatchedObjective(
        "full", dof, start, choices, probs, weights, continuous, normalization, options, parameter_sd
    )
    theta = 1.5 * torch.randn(b, objective.size, generator=g, dtype=torch.float64)
    theta[0, dof] = 9.0  # a partial correlation near saturation (its place in `names` after the costs or scale)
    loss, gradient, curvature = objective.derivatives(theta, torch.arange(b))
    for row in range(b):

        def problem_loss(t, row=row):
            return objective.terms(t[None], torch.tensor([row]))[0][0]

        assert_close(loss[row], problem_loss(theta[row]), atol=1e-12)
        assert_close(gradient[row], torch.autograd.functional.jacobian(problem_loss, theta[row]), atol=1e-10)
        assert_close(curvature[row], torch.autograd.functional.hessian(problem_loss, theta[row]), atol=1e-9)
