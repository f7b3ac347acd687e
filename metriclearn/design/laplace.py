"""The Laplace approximation at a fit: a Gaussian in the family's parameters with the negative log-likelihood's
inverse Hessian as its covariance.

Answers counts c (n, m) have negative log-likelihood sum_i n_i (KL(f_i || sigma_i) + H(f_i)),
n_i = sum_j c_ij and f_i = c_i / n_i, so the fit of `fit_batched` with the answer counts as
question weights is the maximum-likelihood (MAP, with a family's prior) estimate, and the
Hessian of its objective (`BatchedObjective.derivatives`) is the Hessian of the negative
log-posterior in theta. Directions the parameters do not move M along (the softmax's common
shift of the raw costs) have zero curvature; the Gaussian lives on the others (eigenvalues above
`CURVATURE_FLOOR` times the largest), so a sample is the fit plus a move the data bound.
With `prior_sd` the fit is instead the MAP estimate under a N(0, prior_sd^2) prior on every
parameter and the Gaussian N(theta_hat, (H + I / prior_sd^2)^-1) on every direction: the
answers' curvature added to the prior's, so directions few answers bind keep the prior's spread
and stay near it rather than run off along a likelihood that has no maximum yet (the sequential
design's estimate, `metriclearn.design.sequential`). `initial` (P,)
warm-starts the fit from earlier parameters: its first step is then Newton's almost undamped
(`WARM_DAMPING`), since a fit after one more answer starts near its minimum. The fit is the solver's
of `fit_batched` (same objective, convergence rule and iteration limit), and its Hessian is the one
the solver took at the parameters it ended at, unless its last step moved them (then one more).

>>> from metriclearn.data import load_dataset
>>> posterior = pilot_posteriors(load_dataset("datasets/planar3_sim"), "diagonal")["contraction"]
>>> posterior.mean.shape, posterior.factor.shape      # 3 raw costs, 2 directions M moves along
(torch.Size([3]), torch.Size([3, 2]))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from metriclearn import robots
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset
from metriclearn.design.posterior import ParameterGaussian
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.levenberg_marquardt import ConvergenceRule, LevenbergMarquardt

__all__ = [
    "CURVATURE_FLOOR",
    "MAX_ITERATIONS",
    "WARM_DAMPING",
    "LaplaceFit",
    "laplace_fit",
    "laplace_posterior",
    "pilot_posteriors",
]

#: Hessian eigenvalues below this share of the largest are directions the answers do not bind.
CURVATURE_FLOOR = 1e-9
#: A warm-started fit's first damping, relative to its largest curvature (a cold one starts at 1).
WARM_DAMPING = 1e-6
#: A fit's iteration limit unless capped, and its convergence rule (`fit_batched`'s).
MAX_ITERATIONS = 1000
FIT_RULE = ConvergenceRule()


@dataclass(frozen=True)
class LaplaceFit:
    """A Laplace approximation and whether its fit `stopped` by the solver's convergence rule (not at the limit of
    iterations: a capped fit of the sequential design is taken up again at its next update)."""

    posterior: ParameterGaussian
    stopped: bool


def laplace_fit(
    family: str,
    start: torch.Tensor,
    choices: torch.Tensor,
    counts: torch.Tensor,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    initial: torch.Tensor | None = None,
    prior_sd: float | None = None,
    max_iterations: int = MAX_ITERATIONS,
    rule: ConvergenceRule = FIT_RULE,
) -> LaplaceFit:
    """`laplace_posterior` after at most `max_iterations` solver steps, stopping by `rule` (`fit_batched`'s by
    default). A fit that stopped takes its Hessian at the parameters it ended at; one cut off at the limit takes
    the solver's last, one step behind them."""
    counts = torch.as_tensor(counts, dtype=torch.float64)
    answers = counts.sum(-1)
    if not bool((answers > 0).all()):
        raise MetricLearnError(f"answer counts per question {answers.tolist()}: every pilot question needs answers")
    probs, weights = (counts / answers[:, None])[None], answers[None]
    dof = start.shape[-1]
    objective = BatchedObjective(
        family, dof, start, choices, probs, weights, continuous, normalization, parameter_sd=prior_sd
    )
    warm = initial is not None
    solver = LevenbergMarquardt(objective, rule, initial[None] if warm else None, WARM_DAMPING if warm else 1.0)
    solver.iterate(max_iterations)
    theta, stopped = solver.theta[0], bool(solver.stopped[0])
    fresh = bool(solver.current[0]) or not stopped
    hessian = solver.hessian if fresh else objective.derivatives(solver.theta, torch.arange(1))[2]
    eigenvalues, vectors = torch.linalg.eigh(hessian[0])
    if prior_sd is not None:
        # the answers' negative curvature (rounding, or a fit short of its minimum) counts as none: the prior alone
        # binds there (the Hessian holds the prior's I / prior_sd^2)
        eigenvalues = eigenvalues.clamp(min=prior_sd**-2)
        factor = vectors / eigenvalues.sqrt()
    else:
        bound = eigenvalues > CURVATURE_FLOOR * eigenvalues.abs().max()
        factor = vectors[:, bound] / eigenvalues[bound].sqrt()
    return LaplaceFit(ParameterGaussian(family, dof, theta, factor, continuous, normalization), stopped)


def laplace_posterior(
    family: str,
    start: torch.Tensor,
    choices: torch.Tensor,
    counts: torch.Tensor,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    initial: torch.Tensor | None = None,
    prior_sd: float | None = None,
) -> ParameterGaussian:
    """The Laplace approximation of the posterior of `family`'s parameters given answer counts (n, m) on questions
    start (n, d), choices (n, m, d): N(theta_hat, H^+) on the Hessian's range, or with `prior_sd` the MAP
    theta_hat and N(theta_hat, (H + I / prior_sd^2)^-1); the fit starts from `initial` (P,) (None: the
    Euclidean metric)."""
    return laplace_fit(family, start, choices, counts, continuous, normalization, initial, prior_sd).posterior


def pilot_posteriors(data: PreferenceData, family: str, criterion: str | None = None) -> dict[str, ParameterGaussian]:
    """Per task of the pilot dataset, the Laplace posterior of `family` given its answers for `criterion`
    (None: the dataset's first criterion)."""
    criterion = data.criteria[0] if criterion is None else criterion
    continuous = robots.load(data.robot).continuous.tolist()
    posteriors = {}
    for task in TASKS:
        if task not in set(data.questions["task"]):
            continue
        batch = PreferenceDataset(data, criterion, task).batch()
        posteriors[task] = laplace_posterior(family, batch["start"], batch["choices"], batch["counts"], continuous)
    return posteriors
