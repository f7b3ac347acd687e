"""The solver of every fit: its objective's derivatives against autograd, its iterations, state and stopping rule."""

from __future__ import annotations

import pytest
import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.levenberg_marquardt import ConvergenceRule, LevenbergMarquardt
from metriclearn.model.metrics import build_metric
from metriclearn.model.objective import per_question_kl

from checks import gen

CONTINUOUS = [True, False, False]


@pytest.fixture(scope="module")
def problems() -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    """planar3_sim's naturalness contraction questions with 3 answer sets (the first the data's) and weights."""
    batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
    noise = torch.rand(2, *batch["probs"].shape, generator=gen(5), dtype=torch.float64)
    probs = torch.cat([batch["probs"][None], noise / noise.sum(-1, keepdim=True)])
    weights = (torch.rand(3, len(batch["probs"]), generator=gen(6), dtype=torch.float64) > 0.2).double()
    return batch, probs, weights


class _Terms(torch.nn.Module):
    def __init__(self, metric):
        super().__init__()
        self.metric = metric

    def forward(self):
        return self.metric.matrix(), self.metric.log_prior()


def _reference(family, normalization, options, batch, probs, weights, theta):
    """The loss, its gradient and Hessian in theta (P,) by autograd through the whole loss (the questions' graph
    included), the family's module called with theta's parameters."""
    terms = _Terms(build_metric(family, 3, CONTINUOUS, normalization, **options))
    shapes = {name: p.shape for name, p in terms.named_parameters() if p.requires_grad}

    def loss(t: torch.Tensor) -> torch.Tensor:
        pieces = torch.split(t, [shape.numel() for shape in shapes.values()])
        matrix, log_prior = torch.func.functional_call(
            terms, {name: piece.reshape(shape) for (name, shape), piece in zip(shapes.items(), pieces)}, ()
        )
        return (per_question_kl(matrix, {**batch, "probs": probs}, CONTINUOUS) * weights).sum() - log_prior

    theta = theta.detach().requires_grad_(True)
    value = loss(theta)
    [gradient] = torch.autograd.grad(value, theta)
    return value.detach(), gradient, torch.autograd.functional.hessian(loss, theta.detach())


@pytest.mark.parametrize(
    "family, normalization, options",
    [
        ("full", "frobenius", {}),
        ("full", "free", {"lkj_eta": 2.0}),
        ("diagonal", "free", {}),
        ("euclidean", "free", {}),
    ],
)
def test_derivatives_are_autograds_through_the_whole_loss(problems, family, normalization, options):
    batch, probs, weights = problems
    objective = BatchedObjective(
        family, 3, batch["start"], batch["choices"], probs, weights, CONTINUOUS, normalization, options
    )
    theta = 0.4 * torch.randn(3, objective.size, generator=gen(7), dtype=torch.float64)
    loss, gradient, hessian = objective.derivatives(theta, torch.arange(3))
    for b in range(3):
        value, g, h = _reference(family, normalization, options, batch, probs[b], weights[b], theta[b])
        assert loss[b].item() == pytest.approx(value.item(), rel=1e-12)
        torch.testing.assert_close(gradient[b], g, rtol=0, atol=1e-10 * max(1.0, g.abs().max().item()))
        torch.testing.assert_close(hessian[b], h, rtol=0, atol=1e-9 * max(1.0, h.abs().max().item()))


def test_iterations_lower_the_loss_keep_the_state_and_stop_by_the_rule(problems):
    batch, probs, weights = problems
    objective = BatchedObjective("diagonal", 3, batch["start"], batch["choices"], probs, weights, CONTINUOUS)
    solver = LevenbergMarquardt(objective, ConvergenceRule())
    losses = [solver.loss.clone()]
    while not solver.done:
        solver.step()
        active = solver.active
        if len(active):  # the state of the problems going on is the objective's at their theta
            loss, gradient, hessian = objective.derivatives(solver.theta[active], active)
            assert torch.equal(solver.loss[active], loss) and torch.equal(solver.gradient[active], gradient)
            assert torch.equal(solver.hessian[active], hessian)
        losses.append(solver.loss.clone())
    assert all(bool((after <= before).all()) for before, after in zip(losses, losses[1:]))
    fit = solver.finish()
    assert bool(fit.stopped.all() and fit.converged.all()) and torch.equal(fit.iterations, solver.iterations)
    torch.testing.assert_close(fit.loss, losses[-1], rtol=1e-13, atol=0)
    assert torch.equal(fit.gradient_norm, fit.gradient.norm(dim=-1)) and bool((fit.gradient_norm < 1e-6).all())


def test_a_start_of_its_own_and_a_loose_rule(problems):
    batch, probs, weights = problems
    objective = BatchedObjective("diagonal", 3, batch["start"], batch["choices"], probs, weights, CONTINUOUS)
    exact = LevenbergMarquardt(objective, ConvergenceRule())
    while not exact.done:
        exact.step()
    # from the optimum reached, the gradient test holds at once: no iteration
    again = LevenbergMarquardt(objective, ConvergenceRule(tolerance_grad=1e-6), exact.theta)
    assert again.done and again.iterations.tolist() == [0, 0, 0] and torch.equal(again.theta, exact.theta)
    # a loss change of 10% or less ends a fit early, far from stationary: stopped, not converged
    loose = LevenbergMarquardt(objective, ConvergenceRule(tolerance_change=0.1))
    while not loose.done:
        loose.step()
    fit = loose.finish()
    assert bool(fit.stopped.all()) and not bool(fit.converged.any())
    assert bool((loose.iterations < exact.iterations).all())


def test_bad_rules_and_starts_are_errors(problems):
    batch, probs, _ = problems
    with pytest.raises(MetricLearnError, match=r"^tolerance_grad=-1e-09; expected a finite number >= 0$"):
        ConvergenceRule(tolerance_grad=-1e-9)
    with pytest.raises(MetricLearnError, match=r"^tolerance_change='0'; expected a finite number >= 0$"):
        ConvergenceRule(tolerance_change="0")
    with pytest.raises(MetricLearnError, match=r"^gradient_tolerance=inf; expected a finite number > 0$"):
        ConvergenceRule(gradient_tolerance=float("inf"))
    objective = BatchedObjective("diagonal", 3, batch["start"], batch["choices"], probs, continuous=CONTINUOUS)
    with pytest.raises(MetricLearnError, match=r"theta must be \(B, P\) = \(3, 3\) parameters, got shape \(3, 6\)"):
        LevenbergMarquardt(objective, ConvergenceRule(), torch.zeros(3, 6, dtype=torch.float64))
