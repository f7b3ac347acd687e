"""Held-out KL: folds of questions, each fitted without its questions and scored on them, with fair baselines.

For answer frequencies of one (criterion, task), possibly many replicates of them at once
(`counts` (B, n, m)), `cross_validate` fits the learned family once on every question (the
training KL the paper reports) and once per fold without that fold's questions, and scores
every question by the fit that did not see it. Beside the learned metric, on the same
questions:

- ``euclidean``: the paper's Euclidean I/sqrt(d), nothing fitted (its held-out KL is its training KL);
- ``fair_euclidean``: s I with the one scale s fitted on the training folds (the paper's
  Euclidean has its scale fixed by ||M||_F = 1, so part of a learned metric's gain over it is
  only the scale);
- ``chance``: uniform choices, KL(f || 1/m);
- given references (simulated data: ``truth``, the simulation's own answer probabilities, and
  ``population_metric``, the population metric in the paper's model), nothing fitted.

Folds never share a question: they cut one seeded permutation of the questions
(`metriclearn.data.split_questions`); ``loqo`` leaves one question out at a time.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> ds = PreferenceDataset(load_dataset("datasets/planar3_sim"), "closeness", "expansion")
>>> model = Model("full", 3, [True, False, False])
>>> result = cross_validate(model, ds.tensors["start"], ds.tensors["choices"], ds.tensors["counts"][None], fold_masks(18, 6))
>>> sorted(result.heldout), result.heldout["learned"].shape
(['chance', 'euclidean', 'fair_euclidean', 'learned'], torch.Size([1, 18]))
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import torch

from metriclearn.data import split_questions
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import BatchedFit, fit_batched
from metriclearn.model import choice_model
from metriclearn.model.metrics import Euclidean

__all__ = ["CrossValidation", "Model", "cross_validate", "fold_masks", "parse_folds"]


@dataclass(frozen=True)
class Model:
    """The metric model being evaluated: a family of `metriclearn.model.metrics` with its options."""

    family: str
    dof: int
    continuous: Sequence[bool] | None = None
    normalization: str = "frobenius"
    options: Mapping[str, object] = field(default_factory=dict)

    @property
    def diagonal(self) -> bool:
        """Whether the family holds M's off-diagonal entries at zero (no correlations to report)."""
        return self.family in ("diagonal", "euclidean")

    def fit(
        self,
        start: torch.Tensor,
        choices: torch.Tensor,
        probs: torch.Tensor,
        weights: torch.Tensor | None = None,
        family: str | None = None,
        normalization: str | None = None,
    ) -> BatchedFit:
        """`fit_batched` of this model (or of another `family`/`normalization`, e.g. the fair Euclidean's)."""
        options = self.options if family is None else {}
        return fit_batched(
            family or self.family,
            self.dof,
            start,
            choices,
            probs,
            weights,
            self.continuous,
            normalization or self.normalization,
            options,
        )


def parse_folds(folds: int | str, n: int) -> int:
    """The number of folds of `folds` (an int >= 2, or "loqo": n) for n questions; MetricLearnError otherwise."""
    if n < 2:
        raise MetricLearnError(
            f"evaluation.folds={folds!r}: held-out evaluation needs at least 2 questions, and the "
            f"selection has {n}; select more questions (task, criterion or dataset)"
        )
    if folds == "loqo":
        k = n
    elif isinstance(folds, int) and not isinstance(folds, bool):
        k = folds
    else:
        raise MetricLearnError(
            f"evaluation.folds={folds!r}; expected an integer in 2..{n}, 'loqo' (leave one question out) or, "
            "for evaluation=cv, 'participants' (leave-participants-out, evaluation.participant_folds)"
        )
    if not 2 <= k <= n:
        raise MetricLearnError(
            f"evaluation.folds={folds!r}; expected an integer in 2..{n} (the number of questions) or 'loqo'"
        )
    return k


def fold_masks(n: int, folds: int, seed: int = 0) -> torch.Tensor:
    """Which questions each fold holds out: (folds, n) bool, every question in exactly one fold."""
    masks = torch.zeros(folds, n, dtype=torch.bool)
    for k in range(folds):
        _, held_out = split_questions(range(n), folds=folds, fold=k, seed=seed)
        masks[k, held_out] = True
    return masks


@dataclass(frozen=True)
class CrossValidation:
    """Per replicate b and question i: `heldout[method]` (B, n) the KL of question i under the fit that did not see
    it, `train[method]` (B, n) under the fit on every question; `matrices` (B, d, d) the learned fit on every
    question, `fair_scale` (B,) the fair Euclidean's ||M||_F on every question, `converged` (B,) every fit of the
    replicate converged, `answered` (B, n) the questions with answers in the replicate."""

    heldout: dict[str, torch.Tensor]
    train: dict[str, torch.Tensor]
    matrices: torch.Tensor
    fair_scale: torch.Tensor
    converged: torch.Tensor
    answered: torch.Tensor


def _per_question_kl(matrices: torch.Tensor, start, choices, probs, continuous) -> torch.Tensor:
    """KL of every question under every fit: matrices (B, k, d, d), probs (B, n, m) -> (B, k, n)."""
    log_sigma = choice_model.choice_log_probabilities(matrices[:, :, None], start, choices, continuous)
    return choice_model.kl_divergence(probs[:, None], log_sigma)


def cross_validate(
    model: Model,
    start: torch.Tensor,
    choices: torch.Tensor,
    counts: torch.Tensor,
    masks: torch.Tensor,
    references: Mapping[str, torch.Tensor] | None = None,
) -> CrossValidation:
    """Held-out and training KL of B replicates of answer counts (B, n, m) on questions start (n, d), choices (n, m, d).

    `masks` (k, n) are the folds' held-out questions (`fold_masks`); each of `references` (name -> answer
    probabilities (n, m), nothing fitted: e.g. the simulation's truth) adds a method of that name.
    """
    counts = torch.as_tensor(counts, dtype=torch.float64)
    b, n, m = counts.shape
    k = masks.shape[0]
    if masks.shape != (k, n) or not bool((masks.sum(0) == 1).all()):
        raise MetricLearnError(
            f"fold masks {tuple(masks.shape)} must hold out every one of the {n} questions exactly once"
        )
    totals = counts.sum(-1)
    answered = totals > 0
    probs = torch.where(answered[..., None], counts / totals.clamp(min=1)[..., None], torch.full_like(counts, 1.0 / m))
    # problem (b, 0) fits every question, (b, 1 + f) every question but fold f's; unanswered questions weigh 0
    weights = torch.cat([torch.ones(1, n, dtype=torch.float64), (~masks).double()])[None] * answered[:, None].double()
    repeated = probs[:, None].expand(b, k + 1, n, m).reshape(-1, n, m)
    fits = {
        "learned": model.fit(start, choices, repeated, weights.reshape(-1, n)),
        "fair_euclidean": model.fit(
            start, choices, repeated, weights.reshape(-1, n), family="euclidean", normalization="free"
        ),
    }
    heldout, train = {}, {}
    for name, fit in fits.items():
        kl = _per_question_kl(
            fit.matrices.reshape(b, k + 1, model.dof, model.dof), start, choices, probs, model.continuous
        )
        train[name] = kl[:, 0]
        heldout[name] = (kl[:, 1:] * masks[None].double()).sum(1)  # each question scored by the fold that held it out
    paper = Euclidean(model.dof, model.continuous).matrix().detach()
    fixed = {
        "euclidean": choice_model.choice_log_probabilities(paper, start, choices, model.continuous),
        "chance": torch.full((n, m), -math.log(m), dtype=torch.float64),
    } | {name: torch.as_tensor(p, dtype=torch.float64).log() for name, p in (references or {}).items()}
    for name, log_sigma in fixed.items():
        train[name] = heldout[name] = choice_model.kl_divergence(probs, log_sigma.expand_as(probs))
    for table in (heldout, train):
        for name in table:
            table[name] = table[name] * answered.double()
    converged = torch.stack([fit.converged.reshape(b, k + 1).all(-1) for fit in fits.values()]).all(0)
    fair_scale = torch.linalg.matrix_norm(fits["fair_euclidean"].matrices.reshape(b, k + 1, model.dof, model.dof)[:, 0])
    return CrossValidation(
        heldout,
        train,
        fits["learned"].matrices.reshape(b, k + 1, model.dof, model.dof)[:, 0],
        fair_scale,
        converged,
        answered,
    )
