"""`fit_conditional`: fit a start-dependent metric M(q_s) (`Conditional`) to answers, warm-started from the constant fit.

It minimises sum_i w_i KL(f_i || softmax(-d_i(M(q_s,i)))) - log_prior with the solver and
convergence rule of every metriclearn fit (`metriclearn.learning.levenberg_marquardt`, on
`metriclearn.learning.conditional_objective.ConditionalObjective`). By default it first fits the
constant full metric (`fit_batched`, same prior on its correlations) and starts from it (its
theta_0, W = 0): the conditional fit then only has to find how M changes with the start.
`fit_conditional_batched` fits B problems (folds, bootstrap replicates) at once the same way.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> fit = fit_conditional(3, batch["start"], batch["choices"], batch["probs"], continuous=[True, False, False],
...                       joints=[0], strength=10.0)
>>> fit.converged, fit.metric.matrix(batch["start"]).shape
(True, torch.Size([18, 3, 3]))
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.conditional_objective import ConditionalObjective
from metriclearn.learning.fit_checks import GRADIENT_TOLERANCE
from metriclearn.learning.levenberg_marquardt import BatchedFit, ConvergenceRule, LevenbergMarquardt
from metriclearn.model.metrics import Conditional

__all__ = ["ConditionalFit", "constant_start", "fit_conditional", "fit_conditional_batched"]


@dataclass(frozen=True)
class ConditionalFit:
    """One conditional fit: `metric` (a frozen `Conditional` at the fitted parameters), `loss` (the objective),
    `kl` (the summed weighted KL), `gradient_norm`, `iterations`, `converged` (stopped within
    gradient_tolerance), `strength` (the prior's precision on W it was fitted with)."""

    metric: Conditional
    loss: float
    kl: float
    gradient_norm: float
    iterations: int
    converged: bool
    strength: float


def constant_start(objective: ConditionalObjective, constant: BatchedFit) -> torch.Tensor:
    """The conditional parameters (B, P) equal to constant full fits (`BatchedFit` of family "full", same names
    for theta_0 and the scale), W = 0, the MLP's first layer as built."""
    theta = objective.initial().repeat(len(constant.parameters), 1)
    sizes = dict(zip(objective.names, objective.sizes))
    offsets = dict(zip(objective.names, torch.tensor([0, *objective.sizes]).cumsum(0).tolist()))
    pieces = torch.split(constant.parameters, [sizes[name] for name in constant.parameter_names], dim=1)
    for name, values in zip(constant.parameter_names, pieces):
        theta[:, offsets[name] : offsets[name] + sizes[name]] = values
    return theta


def fit_conditional_batched(
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    weights: torch.Tensor | None = None,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    options: Mapping[str, object] | None = None,
    initial: torch.Tensor | None = None,
    warm_start: bool = True,
    max_iter: int = 1000,
    rule: ConvergenceRule | None = None,
) -> tuple[BatchedFit, ConditionalObjective]:
    """B conditional fits at once (shapes as `ConditionalObjective`'s): the fits (matrices (B, n, d, d)) and the
    objective. `initial` (B, P) the parameters to start from; else the constant full fits (`warm_start`) or the
    metric's initial point; `rule` the solver's tests (None: the defaults)."""
    options = dict(options or {})
    rule = rule or ConvergenceRule()
    objective = ConditionalObjective(dof, start, choices, probs, weights, continuous, normalization, options)
    if initial is None and warm_start:
        prior = {} if options.get("lkj_eta") is None else {"lkj_eta": options["lkj_eta"]}
        constant = fit_batched(
            "full", dof, start, choices, probs, weights, continuous, normalization, prior, max_iter,
            rule.tolerance_grad, rule.tolerance_change, rule.gradient_tolerance,
        )  # fmt: skip
        initial = constant_start(objective, constant)
    elif initial is None:
        initial = objective.initial().repeat(objective.problems, 1)
    return LevenbergMarquardt(objective, rule, initial).run(max_iter), objective


def fit_conditional(
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    *,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    weights: torch.Tensor | None = None,
    initial: torch.Tensor | None = None,
    warm_start: bool = True,
    max_iter: int = 1000,
    tolerance_grad: float = 1e-9,
    tolerance_change: float = 1e-14,
    gradient_tolerance: float = GRADIENT_TOLERANCE,
    **options,
) -> ConditionalFit:
    """Fit one `Conditional` metric: start (n, d), choices (n, m, d), probs (n, m), weights (n,) (None: all 1).

    `options` are the family's (basis, frequencies, joints, hidden, strength, lkj_eta, seed). `initial` (P,):
    the parameters to start from (`ConditionalObjective.names` order); else the constant full fit
    (`warm_start`) or the metric's initial point (W = 0, the Euclidean metric). The tolerances are
    `ConvergenceRule`'s.
    """
    probs = torch.as_tensor(probs, dtype=torch.float64)
    if probs.ndim != 2:
        raise MetricLearnError(f"probs must be (n, m) answer frequencies, got shape {tuple(probs.shape)}")
    weights = None if weights is None else torch.as_tensor(weights, dtype=torch.float64)[None]
    fit, objective = fit_conditional_batched(
        dof, start, choices, probs[None], weights, continuous, normalization, options,
        None if initial is None else torch.as_tensor(initial, dtype=torch.float64)[None], warm_start, max_iter,
        ConvergenceRule(tolerance_grad, tolerance_change, gradient_tolerance),
    )  # fmt: skip
    metric = copy.deepcopy(objective.metric)
    with torch.no_grad():
        for name, value in objective.parameters_of(fit.parameters[0]).items():
            metric.get_parameter(name.removeprefix("metric.")).copy_(value)
    metric.requires_grad_(False).eval()
    return ConditionalFit(
        metric=metric,
        loss=float(fit.loss[0]),
        kl=float(fit.kl[0]),
        gradient_norm=float(fit.gradient_norm[0]),
        iterations=int(fit.iterations[0]),
        converged=bool(fit.converged[0]),
        strength=metric.strength,
    )
