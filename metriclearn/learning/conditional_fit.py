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
from dataclasses import dataclass, replace

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.conditional_objective import ConditionalObjective
from metriclearn.learning.fit_checks import GRADIENT_TOLERANCE
from metriclearn.learning.levenberg_marquardt import BatchedFit, ConvergenceRule, LevenbergMarquardt
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence
from metriclearn.model.metrics import Conditional

__all__ = [
    "SELECTION_CHANGE",
    "STRENGTHS",
    "WARM_DAMPING",
    "ConditionalFit",
    "StrengthChoice",
    "choose_strength",
    "constant_start",
    "fit_conditional",
    "fit_conditional_batched",
    "question_folds",
    "selection_rule",
]

#: the default grid of prior strengths `choose_strength` tries: log-spaced, weak to strong
STRENGTHS = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: the least relative loss change of a step that keeps `choose_strength`'s fold fits going (`selection_rule`)
SELECTION_CHANGE = 1e-6
#: the first step's damping, as a share of the largest curvature, of a fit started from a nearby strength's fits
WARM_DAMPING = 1e-3


@dataclass(frozen=True)
class StrengthChoice:
    """`choose_strength`'s result: `strengths` (S,), `heldout` (S, K) each fold's held-out weighted KL at each
    strength, `converged` (S, K) (under the fold fits' rule), `best`, the strength of the least total held-out
    KL, and `parameters` (K, P), the fold fits at `best`."""

    strengths: tuple[float, ...]
    heldout: torch.Tensor
    converged: torch.Tensor
    best: float
    parameters: torch.Tensor


@dataclass(frozen=True)
class ConditionalFit:
    """One conditional fit: `metric` (a frozen `Conditional` at the fitted parameters), `loss` (the objective),
    `kl` (the summed weighted KL), `gradient_norm`, `iterations`, `converged` (stopped within
    gradient_tolerance), `strength` (the prior's precision on W it was fitted with), `selection` (how
    ``strength="auto"`` chose it; None for a given strength)."""

    metric: Conditional
    loss: float
    kl: float
    gradient_norm: float
    iterations: int
    converged: bool
    strength: float
    selection: StrengthChoice | None = None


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
    start_damping: float = 1.0,
) -> tuple[BatchedFit, ConditionalObjective]:
    """B conditional fits at once (shapes as `ConditionalObjective`'s): the fits (matrices (B, n, d, d)) and the
    objective. `initial` (B, P) the parameters to start from; else the constant full fits (`warm_start`) or the
    metric's initial point; `rule` the solver's tests (None: the defaults); `start_damping` the first step's
    damping as a share of each problem's largest curvature (`LevenbergMarquardt`'s)."""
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
    return LevenbergMarquardt(objective, rule, initial, start_damping).run(max_iter), objective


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
    folds: int = 5,
    strengths: Sequence[float] = STRENGTHS,
    fold_seed: int = 0,
    **options,
) -> ConditionalFit:
    """Fit one `Conditional` metric: start (n, d), choices (n, m, d), probs (n, m), weights (n,) (None: all 1).

    `options` are the family's (basis, frequencies, joints, hidden, strength, lkj_eta, seed).
    ``strength="auto"`` picks the prior's strength among `strengths` by the held-out KL of `folds`
    question folds dealt by `fold_seed` (`choose_strength`, the fold fits under `selection_rule`), then
    fits all the questions at it; the choice is the fit's `selection`. `initial` (P,): the parameters to
    start from (`ConditionalObjective.names` order); else, with `warm_start`, the mean of the chosen
    strength's fold fits ("auto", its first step damped by `WARM_DAMPING` only) or the constant full
    fit; else the metric's initial point (W = 0, the Euclidean metric). The tolerances are
    `ConvergenceRule`'s, the final fit's in full.
    """
    probs = torch.as_tensor(probs, dtype=torch.float64)
    if probs.ndim != 2:
        raise MetricLearnError(f"probs must be (n, m) answer frequencies, got shape {tuple(probs.shape)}")
    rule = ConvergenceRule(tolerance_grad, tolerance_change, gradient_tolerance)
    selection, damping = None, 1.0
    if options.get("strength") == "auto":
        train, test = question_folds(probs.shape[0], folds, fold_seed, weights)
        selection = choose_strength(
            dof, start, choices, probs.expand(folds, -1, -1), train, probs.expand(folds, -1, -1), test,
            continuous=continuous, normalization=normalization, strengths=strengths, options=options,
            rule=selection_rule(rule),
        )  # fmt: skip
        options["strength"] = selection.best
        if initial is None and warm_start:
            initial, damping = selection.parameters.mean(0), WARM_DAMPING
    weights = None if weights is None else torch.as_tensor(weights, dtype=torch.float64)[None]
    fit, objective = fit_conditional_batched(
        dof, start, choices, probs[None], weights, continuous, normalization, options,
        None if initial is None else torch.as_tensor(initial, dtype=torch.float64)[None], warm_start, max_iter, rule,
        damping,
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
        selection=selection,
    )


def question_folds(
    n: int, folds: int, seed: int, weights: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """(train, test) question weights, each (folds, n): a seeded permutation dealt into `folds` folds, fold k's
    questions held out of problem k (test its weights, train the others'); `weights` (n,) (None: all 1)."""
    if isinstance(folds, bool) or not isinstance(folds, int) or not 2 <= folds <= n:
        raise MetricLearnError(f"folds={folds!r}; expected an int from 2 to the {n} questions")
    w = torch.ones(n, dtype=torch.float64) if weights is None else torch.as_tensor(weights, dtype=torch.float64)
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed))
    held = torch.zeros(folds, n, dtype=torch.bool)
    held[torch.arange(n) % folds, order] = True
    return torch.where(held, 0.0, w), torch.where(held, w, 0.0)


def selection_rule(rule: ConvergenceRule) -> ConvergenceRule:
    """`rule` with its tolerance_change at least `SELECTION_CHANGE`: the rule of `fit_conditional`'s fold fits.

    The choice needs only the argmin of the held-out KL over strengths; a fit's last steps, often a slow
    walk along a saturating partial correlation, move the held-out KL far less than neighbouring strengths
    differ (docs/benchmarks.md compares both rules). The final fit keeps `rule`.

    >>> selection_rule(ConvergenceRule()).tolerance_change
    1e-06
    """
    return replace(rule, tolerance_change=max(rule.tolerance_change, SELECTION_CHANGE))


def choose_strength(
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    train_probs: torch.Tensor,
    train_weights: torch.Tensor,
    test_probs: torch.Tensor,
    test_weights: torch.Tensor,
    *,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    strengths: Sequence[float] = STRENGTHS,
    options: Mapping[str, object] | None = None,
    rule: ConvergenceRule | None = None,
) -> StrengthChoice:
    """The prior strength of least held-out KL over K folds: fold k fits train_probs[k] (K, n, m) with question
    weights train_weights[k] (K, n) and scores test_probs[k] with test_weights[k] (question folds: the same
    frequencies, complementary weights, `question_folds`; participant folds: each fold's own participants'
    frequencies). The K folds are fitted as one batch per strength, strongest first, each strength warm-started
    from the previous one's fits (the first from the constant fits, the limit of a strong prior) with a first
    step damped by `WARM_DAMPING` only, under `rule` (None: `ConvergenceRule()`).
    Ties go to the stronger prior."""
    grid = sorted({float(x) for x in strengths}, reverse=True)
    if not grid or any(not x >= 0 for x in grid):
        raise MetricLearnError(f"strengths={list(strengths)!r}; expected a non-empty list of numbers >= 0")
    options = dict(options or {})
    heldout, converged, fits, initial = [], [], [], None
    for strength in grid:
        fit, objective = fit_conditional_batched(
            dof, start, choices, train_probs, train_weights, continuous, normalization,
            options | {"strength": strength}, initial, rule=rule, start_damping=WARM_DAMPING,
        )  # fmt: skip
        initial = fit.parameters
        fits.append(fit.parameters)
        log_sigma = choice_log_probabilities(fit.matrices, objective.start, objective.choices, objective.continuous)
        test = torch.as_tensor(test_probs, dtype=torch.float64)
        heldout.append((kl_divergence(test, log_sigma) * torch.as_tensor(test_weights, dtype=torch.float64)).sum(-1))
        converged.append(fit.converged)
    heldout_kl = torch.stack(heldout)
    best = int(torch.argmin(heldout_kl.sum(-1)))  # the first minimum: the strongest prior among ties
    return StrengthChoice(tuple(grid), heldout_kl, torch.stack(converged), grid[best], fits[best])
