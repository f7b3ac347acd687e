"""Honest evaluation of a metric model: held-out KL with fair baselines, participant bootstrap, claims.

Inside: `cross_validate` (folds of questions that never share one, `fold_masks`; the learned
metric against the paper's Euclidean, a fair Euclidean with a fitted scale, chance and given
references such as the simulation's truth, all on the same held-out questions), `bootstrap_rows` / `percentile_intervals` /
`claim_probabilities` (participants resampled with replacement), `Claim` and `paper_claims`
(qualitative claims, the paper's per robot, task and criterion), `matrix_quantities` (the
named entries, costs and correlations of M) and `EvaluationData` (one criterion and task of a
dataset, with its model). Every fit is batched (`metriclearn.learning.batched_fit.fit_batched`). The
command line is ``metriclearn-evaluate`` (`metriclearn.cli.evaluate`).

>>> from metriclearn.evaluation import EvaluationData, cross_validate, fold_masks
>>> data = EvaluationData.load("datasets/jaco7_sim", "naturalness", "expansion", "diagonal")
>>> result = cross_validate(data.model, data.start, data.choices, data.counts[None], fold_masks(18, 3))
>>> bool(result.heldout["learned"].sum() < result.heldout["euclidean"].sum())
True
"""

from metriclearn.evaluation.bootstrap import (
    bootstrap_rows,
    claim_probabilities,
    percentile_intervals,
    quantity_rows,
    replicate_generator,
    resample_participants,
)
from metriclearn.evaluation.fit_claims import PAPER_CLAIMS, Claim, paper_claims
from metriclearn.evaluation.heldout import CrossValidation, Model, cross_validate, fold_masks, parse_folds
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.evaluation.setup import EvaluationData

__all__ = [
    "PAPER_CLAIMS",
    "Claim",
    "CrossValidation",
    "EvaluationData",
    "Model",
    "bootstrap_rows",
    "claim_probabilities",
    "cross_validate",
    "fold_masks",
    "matrix_quantities",
    "paper_claims",
    "parse_folds",
    "percentile_intervals",
    "quantity_rows",
    "replicate_generator",
    "resample_participants",
]
