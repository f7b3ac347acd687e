"""`ModelFits`: B fits of a metric model as the evaluations use them, from one batched fit or one fit per problem.

A constant family's B problems are one `fit_batched` call and a conditional family's, with a given prior strength,
one `fit_conditional_batched` call (warm-started from the constant full fits). With ``strength="auto"`` each
problem chooses its own strength by held-out KL over question folds of its own training questions
(`metriclearn.learning.conditional_fit.fit_conditional`): the choice is part of the fit, so a held-out fold or a
bootstrap replicate never sees the questions or participants it is scored on; the problems are then fitted one by one.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> fits = conditional_fits(3, batch["start"], batch["choices"], batch["probs"][None], None, [True, False, False],
...                         "frobenius", {"joints": [0], "strength": 10.0})
>>> fits.matrices.shape, fits.converged.tolist()
(torch.Size([1, 18, 3, 3]), [True])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.learning.batched_fit import BatchedFit
from metriclearn.learning.conditional_fit import fit_conditional, fit_conditional_batched

__all__ = ["AUTO", "CHOICE_OPTIONS", "ModelFits", "conditional_fits"]

#: The strength option that chooses the conditional prior's strength by held-out KL within each fit.
AUTO = "auto"
#: Options of that choice, not of the family (`fit_conditional`'s): its question folds, strengths and fold seed.
CHOICE_OPTIONS = ("folds", "strengths", "fold_seed")


@dataclass(frozen=True)
class ModelFits:
    """B fits: `matrices` (B, d, d), or (B, n, d, d) for a conditional family (M at each question's start),
    `converged` (B,), `parameters` (B, P) named `parameter_names` (as `BatchedFit`'s)."""

    matrices: torch.Tensor
    converged: torch.Tensor
    parameters: torch.Tensor
    parameter_names: tuple[str, ...]

    @classmethod
    def of(cls, fit: BatchedFit) -> ModelFits:
        return cls(fit.matrices, fit.converged, fit.parameters, fit.parameter_names)


def conditional_fits(
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    weights: torch.Tensor | None,
    continuous: Sequence[bool] | None,
    normalization: str,
    options: Mapping[str, object],
) -> ModelFits:
    """B conditional fits of probs (B, n, m) with question weights (B, n) (None: all 1) on shared questions start
    (n, d), choices (n, m, d); `options` the family's, ``strength="auto"`` a strength chosen per problem."""
    if options.get("strength") != AUTO:
        fit, _ = fit_conditional_batched(dof, start, choices, probs, weights, continuous, normalization, options)
        return ModelFits.of(fit)
    matrices, converged, parameters = [], [], []
    for b in range(len(probs)):
        fit = fit_conditional(
            dof,
            start,
            choices,
            probs[b],
            continuous=continuous,
            normalization=normalization,
            weights=None if weights is None else weights[b],
            **dict(options),
        )
        with torch.no_grad():
            matrices.append(fit.metric.matrix(start))
        converged.append(fit.converged)
        parameters.append(torch.cat([p.detach().reshape(-1) for p in fit.metric.parameters()]))
        names = tuple(f"metric.{name}" for name, _ in fit.metric.named_parameters())
    return ModelFits(torch.stack(matrices), torch.tensor(converged), torch.stack(parameters), names)
