"""`fit_batched`: B metric-fitting problems (bootstrap replicates, folds, criteria) as one optimisation.

Problem b minimises sum_i w_bi KL(f_bi || softmax(-d_i(M_b))) - log_prior(theta_b) over the
parameters theta_b of one metric family (`metriclearn.learning.batched_objective`), the objective
`MetricLearner` minimises, from the same starting point (theta = 0, the Euclidean metric, unless
`initial` gives the parameters to start from, e.g. a previous fit's to warm-start), with
the same solver and convergence rule (`metriclearn.learning.levenberg_marquardt`): a fit of one
problem here and `metriclearn-train`'s fit of it take the same iterations.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> probs = torch.stack([batch["probs"], batch["probs"].flip(-1)])            # two problems, same questions
>>> fit = fit_batched("diagonal", 3, batch["start"], batch["choices"], probs, continuous=[True, False, False])
>>> fit.matrices.shape, fit.converged.tolist()
(torch.Size([2, 3, 3]), [True, True])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.fit_checks import GRADIENT_TOLERANCE
from metriclearn.learning.levenberg_marquardt import BatchedFit, ConvergenceRule, LevenbergMarquardt

__all__ = ["BatchedFit", "GRADIENT_TOLERANCE", "fit_batched"]


def fit_batched(
    family: str,
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    weights: torch.Tensor | None = None,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    options: Mapping[str, object] | None = None,
    max_iter: int = 1000,
    tolerance_grad: float = 1e-9,
    tolerance_change: float = 1e-14,
    gradient_tolerance: float = GRADIENT_TOLERANCE,
    initial: torch.Tensor | None = None,
) -> BatchedFit:
    """Fit B metrics of `family` at once: start (n, d) or (B, n, d), choices (n, m, d) or (B, n, m, d),
    probs (B, n, m), weights (B, n) (0 leaves a question out of a problem: a held-out fold; None: all 1).

    `options` are the family's own (e.g. {"lkj_eta": 2.0}); at most `max_iter` iterations, the tolerances
    those of `ConvergenceRule` (`tolerance_change` relative to max(1, |loss|)). `initial` (B, P): the
    parameters to start from, in the order of `BatchedFit.parameter_names` (None: zeros). The solver
    takes only steps that lower a problem's loss, so a fit never ends above its start.
    """
    objective = BatchedObjective(family, dof, start, choices, probs, weights, continuous, normalization, options)
    solver = LevenbergMarquardt(
        objective, ConvergenceRule(tolerance_grad, tolerance_change, gradient_tolerance), initial
    )
    return solver.run(max_iter)
