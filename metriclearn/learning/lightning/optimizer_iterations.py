"""Optimiser iterations one at a time, so that a fit can report every iterate.

`MemoisedClosure` evaluates an objective and its gradients once per parameter point.
`lbfgs_iterations` runs what one ``torch.optim.LBFGS.step`` with ``max_iter`` iterations and
``max_eval`` evaluations runs, as up to ``max_iter`` calls of an LBFGS built with ``max_iter=1``
(its history, direction, step length and previous loss and gradient persist in its state), and
applies the step's own termination tests between the calls. The iterates, the iteration count
and the convergence verdict are those of the single call, bit for bit: each call re-evaluates
the closure at the point the previous one reached, which the memo answers without new work.

>>> import torch
>>> def rosenbrock(x):
...     return (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
>>> def start(max_iter):
...     x = torch.nn.Parameter(torch.tensor([-1.5, 2.0], dtype=torch.float64))
...     return x, torch.optim.LBFGS([x], max_iter=max_iter, max_eval=2 * max_iter, line_search_fn="strong_wolfe")
>>> x, lbfgs = start(max_iter=1)
>>> def objective():
...     lbfgs.zero_grad()
...     loss = rosenbrock(x)
...     loss.backward()
...     return loss, None
>>> closure = MemoisedClosure([x], objective)
>>> losses = []
>>> lbfgs_iterations(lbfgs, closure, 20, 40, on_iteration=lambda: losses.append(closure.loss.item()))
False
>>> y, single = start(max_iter=20)                 # the same 20 iterations as one step
>>> def single_closure():
...     single.zero_grad()
...     loss = rosenbrock(y)
...     loss.backward()
...     return loss
>>> _ = single.step(single_closure)
>>> len(losses), single.state[y]["n_iter"], torch.equal(x, y)
(20, 20, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["MemoisedClosure", "lbfgs_iterations"]


def _bits(params: Sequence[torch.Tensor]) -> torch.Tensor:
    # bytes, not values: -0.0 and 0.0 are different points to the objective
    if not params:
        return torch.empty(0, dtype=torch.uint8)
    return torch.cat([p.detach().reshape(-1) for p in params]).view(torch.uint8)


class MemoisedClosure:
    """An optimiser closure that evaluates `objective` at most once per point of `params`.

    `objective()` zeroes the gradients, computes the loss (a scalar tensor), back-propagates it
    and returns ``(loss, extras)``, extras being any detached by-products worth keeping. A call at
    the point of the last evaluation returns its loss and restores its gradients instead.

    Attributes after a call: `loss` (detached, ()), `extras` and `grads` (each parameter's
    gradient, or None where it has none), all of the current point.
    """

    def __init__(self, params: Sequence[torch.Tensor], objective: Callable[[], tuple[torch.Tensor, Any]]):
        self.params, self.objective = list(params), objective
        self._point: torch.Tensor | None = None
        self.loss: torch.Tensor | None = None
        self.extras: Any = None
        self.grads: list[torch.Tensor | None] = []

    def __call__(self) -> torch.Tensor:
        point = _bits(self.params)
        if self._point is not None and torch.equal(point, self._point):
            for p, grad in zip(self.params, self.grads):
                p.grad = None if grad is None else grad.clone()  # a clone: the optimiser may zero it in place
            return self.loss
        loss, self.extras = self.objective()
        self._point, self.loss = point, loss.detach()
        self.grads = [None if p.grad is None else p.grad.clone() for p in self.params]
        return self.loss

    def max_abs_grad(self) -> float:
        """Largest |gradient| over all parameters at the current point (0 without any)."""
        return max((grad.abs().max().item() for grad in self.grads if grad is not None), default=0.0)

    def gradient_norm(self) -> float:
        """Euclidean norm of the gradient over all parameters at the current point (0 without any)."""
        return math.sqrt(sum(grad.square().sum().item() for grad in self.grads if grad is not None))


def lbfgs_iterations(
    optimizer: torch.optim.Optimizer,
    closure: MemoisedClosure,
    max_iter: int,
    max_eval: int,
    on_iteration: Callable[[], None],
) -> bool:
    """Up to `max_iter` L-BFGS iterations, one `optimizer.step(closure)` each; True when they end converged.

    `optimizer` is a ``torch.optim.LBFGS`` built with ``max_iter=1`` and the strong-Wolfe line
    search (or Lightning's wrapper of one); each call gets the evaluations the single step would
    have left (its group's ``max_eval`` is set before the call). `on_iteration()` runs after
    every iteration with `closure` at the new point. Converged means what it means for the single
    step: it stopped on a tolerance test (gradient, step, loss change, no descent direction), not
    on `max_iter` or `max_eval`.
    """
    group = optimizer.param_groups[0]
    if group["max_iter"] != 1 or group["line_search_fn"] != "strong_wolfe":
        raise MetricLearnError(
            f"lbfgs_iterations expects an LBFGS with max_iter=1 and line_search_fn='strong_wolfe', "
            f"got max_iter={group['max_iter']!r}, line_search_fn={group['line_search_fn']!r}"
        )
    state = optimizer.state[group["params"][0]]
    iteration, evaluations = 0, 1  # the single step's n_iter and current_evals (its first evaluation)
    while True:
        iterations_before, evaluations_before = state.get("n_iter", 0), state.get("func_evals", 0)
        group["max_eval"] = max_eval - evaluations + 1  # the line search may use max_eval - current_evals
        optimizer.step(closure)
        if state["n_iter"] == iterations_before:  # the call's first gradient test held: a stationary point
            return True
        iteration += 1
        line_search = state["func_evals"] - evaluations_before - 1  # the call's own first evaluation is a memo hit
        loss = float(closure())  # the new point's loss and gradient, as the line search left them
        on_iteration()
        if line_search == 0:  # no descent direction: the single step breaks out without further tests
            return iteration < max_iter
        evaluations += line_search
        # the single step's tests after each iteration, in its order
        if iteration == max_iter or evaluations >= max_eval:
            return False
        if closure.max_abs_grad() <= group["tolerance_grad"]:
            return True
        if state["d"].mul(state["t"]).abs().max() <= group["tolerance_change"]:
            return True
        if abs(loss - state["prev_loss"]) < group["tolerance_change"]:
            return True
