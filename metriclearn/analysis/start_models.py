"""Held-out scores of start-independent and start-dependent metrics on one finite study, by folds of its questions.

The questions of a `FiniteStudy` are split into `folds` folds, stratified by band (a band's
questions take the folds in turn). For each fold the models are fitted to the answer
frequencies of the other folds' questions (the paper's objective: each training question's KL
weighted 1) and predict the fold's questions:

- ``constant``: one metric of `family` (free scale) for every start;
- ``per-band``: one metric of `family` per band of shoulder yaw, fitted to that band's training
  questions, used for the starts in its band;
- ``conditional``: a start-dependent metric M(q_s), fitted by a `ConditionalFitter` (None
  leaves it out).

Every question is held out once, so each model has one held-out log-probability row per
question, on the same split for every model (paired): `HeldOut.scores` gives the held-out KL
from the exact choice probabilities (summed over the questions) and the held-out
log-likelihood of the sampled answers per answer; `HeldOut.correlations` the fitted
corr[joint_2, joint_4]: per band (the band's centre) for the constants, over a grid of shoulder
yaw for the conditional (its mean over the study's starts with joint_3 set to the yaw), each
the mean over the folds' fits.

>>> from metriclearn.analysis.finite_study import StudySize, finite_study
>>> heldout = heldout_scores(finite_study(StudySize(18, 6), seed=2), folds=2, family="diagonal")
>>> heldout.scores["model"].tolist(), len(heldout.correlations)       # pooled, 3 bands
(['constant', 'per-band'], 4)
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd
import torch

from metriclearn.analysis.finite_study import FiniteStudy
from metriclearn.analysis.start_dependence import REGIONS, pitch_elbow_correlation
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence

__all__ = ["ConditionalFitter", "FittedConditional", "HeldOut", "Model", "YAW", "folds_within_bands", "heldout_scores"]


@dataclass(frozen=True)
class FittedConditional:
    """A start-dependent fit: `matrix` gives M(q_s) (k, d, d) at starts (k, d); `converged` its solver's verdict."""

    matrix: Callable[[torch.Tensor], torch.Tensor]
    converged: bool


#: A start-dependent fit of (start (n, d), choices (n, m, d), frequencies (n, m), weights (n,)).
ConditionalFitter = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], FittedConditional]
YAW = 2  # joint_3, the shoulder yaw
_GRID = 73  # yaw values in [-pi, pi] for the conditional's correlation curve


class Model(enum.Enum):
    """The compared models."""

    CONSTANT = "constant"
    BANDS = "per-band"
    CONDITIONAL = "conditional"


def folds_within_bands(band: torch.Tensor, folds: int) -> torch.Tensor:
    """The fold (n,) int64 of each question: the questions of each band (n,) take folds 0, 1, .., folds - 1 in turn.

    >>> folds_within_bands(torch.tensor([0, 0, 0, 1, 1]), 2).tolist()
    [0, 1, 0, 0, 1]
    """
    fold = torch.empty_like(band)
    for b in band.unique():
        where = band == b
        if int(where.sum()) < folds:
            raise MetricLearnError(f"band {int(b)} has {int(where.sum())} questions; expected at least folds={folds}")
        fold[where] = torch.arange(int(where.sum())) % folds
    return fold


@dataclass(frozen=True)
class HeldOut:
    """scores: one row per model (model, kl, loglik_per_answer, answers, questions, converged: every fold's
    fit); correlations: one row per
    (model, yaw) with the fitted corr[joint_2, joint_4] (where: the band's name, or "curve")."""

    scores: pd.DataFrame
    correlations: pd.DataFrame


class _Predictions:
    """Per model, the held-out log-probabilities (n, m), filled fold by fold, and the folds' correlations."""

    def __init__(self, study: FiniteStudy):
        self.study = study
        self.log_probabilities: dict[Model, torch.Tensor] = {}
        self.converged: dict[Model, bool] = {}

    def add(self, model: Model, held: torch.Tensor, matrices: torch.Tensor) -> None:
        """Record M (d, d) or (k, d, d) for the held-out questions `held` (n,) bool."""
        study = self.study
        rows = self.log_probabilities.setdefault(model, torch.full_like(study.exact, math.nan))
        rows[held] = choice_log_probabilities(matrices, study.start[held], study.choices[held], study.continuous)

    def score(self, model: Model) -> dict:
        """The model's held-out KL from the exact probabilities and log-likelihood per answer."""
        logp, study = self.log_probabilities[model], self.study
        return {
            "model": model.value,
            "kl": float(kl_divergence(study.exact, logp).sum()),
            "loglik_per_answer": float((study.counts * logp).sum() / study.counts.sum()),
            "answers": float(study.counts.sum()),
            "questions": len(study.start),
            "converged": self.converged[model],
        }


def _constant_fits(
    study: FiniteStudy, fold: torch.Tensor, folds: int, family: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per fold the pooled and each band's metric fitted to the other folds: (folds, 1 + bands, d, d), and whether
    each fit converged (folds, 1 + bands)."""
    bands = len(study.regions)
    weights = []
    for f in range(folds):
        train = fold != f
        weights += [train] + [train & (study.band == b) for b in range(bands)]
    fit = fit_batched(
        family,
        study.start.shape[-1],
        study.start,
        study.choices,
        study.frequencies.expand(len(weights), -1, -1),
        torch.stack(weights).double(),
        study.continuous.tolist(),
        normalization="free",
    )
    return fit.matrices.reshape(folds, 1 + bands, *fit.matrices.shape[-2:]), fit.converged.reshape(folds, 1 + bands)


def _yaw_grid_starts(start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The yaw grid (G,) in [-pi, pi] and the starts (G, n, d) with joint_3 set to each value."""
    yaw = torch.linspace(-math.pi, math.pi, _GRID, dtype=torch.float64)
    grid = start.expand(_GRID, -1, -1).clone()
    grid[..., YAW] = yaw[:, None]
    return yaw, grid


def heldout_scores(
    study: FiniteStudy, folds: int = 2, family: str = "full", conditional: ConditionalFitter | None = None
) -> HeldOut:
    """Fit and score the models on `folds` folds of the study's questions (see the module's text)."""
    if folds < 2:
        raise MetricLearnError(f"folds={folds}; expected at least 2 (each question is held out once)")
    fold = folds_within_bands(study.band, folds)
    constants, converged = _constant_fits(study, fold, folds, family)
    predictions = _Predictions(study)
    predictions.converged[Model.CONSTANT] = bool(converged[:, 0].all())
    predictions.converged[Model.BANDS] = bool(converged[:, 1:].all())
    corr = pitch_elbow_correlation(constants).mean(0)  # (1 + bands,)
    centres = [REGIONS[name][1] if name in REGIONS else math.nan for name in study.regions]
    correlations = [{"model": Model.CONSTANT.value, "where": "all", "yaw": math.nan, "corr": float(corr[0])}]
    correlations += [
        {"model": Model.BANDS.value, "where": name, "yaw": centre, "corr": float(c)}
        for name, centre, c in zip(study.regions, centres, corr[1:])
    ]
    yaw, grid = _yaw_grid_starts(study.start)
    curves = []
    for f in range(folds):
        held = fold == f
        predictions.add(Model.CONSTANT, held, constants[f, 0])
        predictions.add(Model.BANDS, held, constants[f, 1:][study.band[held]])
        if conditional is not None:
            fitted = conditional(study.start, study.choices, study.frequencies, (~held).double())
            predictions.converged[Model.CONDITIONAL] = (
                predictions.converged.get(Model.CONDITIONAL, True) and fitted.converged
            )
            predictions.add(Model.CONDITIONAL, held, fitted.matrix(study.start[held]))
            curve = pitch_elbow_correlation(fitted.matrix(grid.reshape(-1, grid.shape[-1])))
            curves.append(curve.reshape(_GRID, -1))
    if curves:
        curve = torch.stack(curves).mean((0, 2))
        correlations += [
            {"model": Model.CONDITIONAL.value, "where": "curve", "yaw": float(y), "corr": float(c)}
            for y, c in zip(yaw, curve)
        ]
    models = [Model.CONSTANT, Model.BANDS] + ([Model.CONDITIONAL] if conditional is not None else [])
    return HeldOut(pd.DataFrame([predictions.score(m) for m in models]), pd.DataFrame(correlations))
