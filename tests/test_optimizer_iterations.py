"""lbfgs_iterations against torch's own LBFGS.step, and the memoised closure."""

from __future__ import annotations

import pytest
import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.lightning.optimizer_iterations import MemoisedClosure, lbfgs_iterations
from metriclearn.model.metrics import build_metric
from metriclearn.model.objective import per_question_kl as kl_divergence

CONTINUOUS = [True, False, False]


@pytest.fixture(scope="module")
def batch():
    return PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()


def _lbfgs(
    metric, max_iter: int, max_eval: int | None, tolerance_grad: float, tolerance_change: float, lr: float = 1.0
):
    return torch.optim.LBFGS(
        list(metric.parameters()),
        lr=lr,
        max_iter=max_iter,
        max_eval=max_eval,
        tolerance_grad=tolerance_grad,
        tolerance_change=tolerance_change,
        history_size=20,
        line_search_fn="strong_wolfe",
    )


def _backward(lbfgs: torch.optim.LBFGS, metric, batch) -> torch.Tensor:
    lbfgs.zero_grad()
    loss = kl_divergence(metric, batch).sum()
    loss.backward()
    return loss


def _single_steps(batch, family, epochs, max_iter, max_eval, tolerance_grad, tolerance_change, lr):
    """The reference: one LBFGS.step(max_iter, max_eval) per epoch, converged as the learner judged it before."""
    metric = build_metric(family, 3, CONTINUOUS)
    lbfgs = _lbfgs(metric, max_iter, max_eval, tolerance_grad, tolerance_change, lr)
    state = lbfgs.state[next(metric.parameters())]
    trace = []
    for _ in range(epochs):
        iters, evals = state.get("n_iter", 0), state.get("func_evals", 0)
        lbfgs.step(lambda: _backward(lbfgs, metric, batch))
        iters, evals = state["n_iter"] - iters, state["func_evals"] - evals
        trace.append((iters, iters < max_iter and evals < max_eval))
    return metric, trace


def _one_at_a_time(batch, family, epochs, max_iter, max_eval, tolerance_grad, tolerance_change, lr):
    metric = build_metric(family, 3, CONTINUOUS)
    lbfgs = _lbfgs(metric, 1, None, tolerance_grad, tolerance_change, lr)
    trace, points = [], []
    for _ in range(epochs):
        closure = MemoisedClosure(list(metric.parameters()), lambda: (_backward(lbfgs, metric, batch), None))
        points.clear()
        converged = lbfgs_iterations(
            lbfgs, closure, max_iter, max_eval, lambda: points.append(metric.matrix().detach())
        )
        trace.append((len(points), converged))
    return metric, trace


@pytest.mark.parametrize(
    "family, max_iter, max_eval, tolerance_grad, tolerance_change, lr",
    [
        ("full", 20, 40, 1e-9, 1e-10, 1.0),  # the learner's defaults: ends on the tolerance tests after a few epochs
        ("diagonal", 20, 40, 1e-9, 1e-10, 1.0),
        ("full", 3, 6, 1e-9, 1e-10, 1.0),  # every epoch ends on its iteration budget
        ("full", 20, 12, 1e-9, 1e-10, 1.0),  # on its evaluation budget (line searches share max_eval)
        ("full", 20, 8, 1e-9, 1e-10, 10.0),  # long line searches cut short by what is left of max_eval
        ("full", 20, 40, 1e-9, 1e-10, 100.0),  # long line searches (zoom phases)
        ("full", 20, 40, 1e-2, 1e-10, 1.0),  # on the gradient test
        ("full", 20, 40, 1e-12, 1e-3, 1.0),  # on the step / loss-change tests
        ("full", 20, 40, 1e-12, 1e1, 1.0),  # no descent direction (gtd > -tolerance_change)
        ("full", 1, 2, 1e-12, 1e1, 1.0),  # no descent direction in an epoch's last iteration: not converged
    ],
)
def test_iterations_one_at_a_time_are_the_single_step_bit_for_bit(
    batch, family, max_iter, max_eval, tolerance_grad, tolerance_change, lr
):
    args = (batch, family, 8, max_iter, max_eval, tolerance_grad, tolerance_change, lr)
    reference, expected = _single_steps(*args)
    metric, trace = _one_at_a_time(*args)
    assert trace == expected
    assert torch.equal(metric.matrix(), reference.matrix())
    assert all(torch.equal(p, q) for p, q in zip(metric.parameters(), reference.parameters()))


def test_memo_answers_the_same_point_without_evaluating():
    x = torch.nn.Parameter(torch.tensor([1.0, -2.0], dtype=torch.float64))
    calls = []

    def objective():
        calls.append(x.detach().clone())
        x.grad = None
        loss = (x**3).sum()
        loss.backward()
        return loss, loss.detach() * 2

    closure = MemoisedClosure([x], objective)
    first = closure()
    x.grad = torch.zeros_like(x)  # an optimiser zeroing the gradients in place
    assert torch.equal(closure(), first) and len(calls) == 1
    assert torch.equal(x.grad, torch.tensor([3.0, 12.0], dtype=torch.float64)) and closure.extras == -14.0
    assert closure.max_abs_grad() == 12.0
    with torch.no_grad():
        x[0] = -0.0 * x[0]  # -0.0: equal to 0.0 as a value, another point to the memo
    closure()
    with torch.no_grad():
        x[0] = 0.0
    closure()
    assert len(calls) == 3


def test_optimiser_must_take_one_strong_wolfe_iteration_per_call(batch):
    metric = build_metric("full", 3, CONTINUOUS)
    closure = MemoisedClosure(list(metric.parameters()), lambda: (torch.zeros(()), None))
    with pytest.raises(MetricLearnError, match=r"max_iter=1 and line_search_fn='strong_wolfe', got max_iter=20"):
        lbfgs_iterations(_lbfgs(metric, 20, 40, 1e-9, 1e-10), closure, 20, 40, lambda: None)
