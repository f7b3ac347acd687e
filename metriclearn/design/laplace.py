"""The Laplace approximation at a fit: a Gaussian in the family's parameters with the negative log-likelihood's
inverse Hessian as its covariance.

Answers counts c (n, m) have negative log-likelihood sum_i n_i (KL(f_i || sigma_i) + H(f_i)),
n_i = sum_j c_ij and f_i = c_i / n_i, so the fit of `fit_batched` with the answer counts as
question weights is the maximum-likelihood (MAP, with a family's prior) estimate, and the
Hessian of its objective (`BatchedObjective.derivatives`) is the Hessian of the negative
log-posterior in theta. Directions the parameters do not move M along (the softmax's common
shift of the raw costs) have zero curvature; the Gaussian lives on the others (eigenvalues above
`CURVATURE_FLOOR` times the largest), so a sample is the fit plus a move the data bound.
With `prior_sd` the Gaussian is instead N(theta_hat, (H + I / prior_sd^2)^-1) on every direction: the
answers' curvature added to a N(0, prior_sd^2) prior's, so directions few answers bind keep the
prior's spread (the sequential design's estimate, `metriclearn.design.sequential`). `initial` (P,)
warm-starts the fit from earlier parameters.

>>> from metriclearn.data import load_dataset
>>> posterior = pilot_posteriors(load_dataset("datasets/planar3_sim"), "diagonal")["contraction"]
>>> posterior.mean.shape, posterior.factor.shape      # 3 raw costs, 2 directions M moves along
(torch.Size([3]), torch.Size([3, 2]))
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn import robots
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset
from metriclearn.design.posterior import ParameterGaussian
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.batched_objective import BatchedObjective

__all__ = ["CURVATURE_FLOOR", "laplace_posterior", "pilot_posteriors"]

#: Hessian eigenvalues below this share of the largest are directions the answers do not bind.
CURVATURE_FLOOR = 1e-9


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
    start (n, d), choices (n, m, d): N(theta_hat, H^+) on the Hessian's range, or with `prior_sd`
    N(theta_hat, (H + I / prior_sd^2)^-1); the fit starts from `initial` (P,) (None: the Euclidean metric)."""
    counts = torch.as_tensor(counts, dtype=torch.float64)
    answers = counts.sum(-1)
    if not bool((answers > 0).all()):
        raise MetricLearnError(f"answer counts per question {answers.tolist()}: every pilot question needs answers")
    probs, weights = (counts / answers[:, None])[None], answers[None]
    dof = start.shape[-1]
    start_at = None if initial is None else initial[None]
    fit = fit_batched(family, dof, start, choices, probs, weights, continuous, normalization, initial=start_at)
    objective = BatchedObjective(family, dof, start, choices, probs, weights, continuous, normalization)
    _, _, hessian = objective.derivatives(fit.parameters, torch.arange(1))
    eigenvalues, vectors = torch.linalg.eigh(hessian[0])
    if prior_sd is not None:
        # negative curvature (rounding, or a fit short of its minimum) counts as none: the prior alone binds there
        eigenvalues = eigenvalues.clamp(min=0.0) + prior_sd**-2
        return ParameterGaussian(
            family, dof, fit.parameters[0], vectors / eigenvalues.sqrt(), continuous, normalization
        )
    bound = eigenvalues > CURVATURE_FLOOR * eigenvalues.abs().max()
    factor = vectors[:, bound] / eigenvalues[bound].sqrt()
    return ParameterGaussian(family, dof, fit.parameters[0], factor, continuous, normalization)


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
