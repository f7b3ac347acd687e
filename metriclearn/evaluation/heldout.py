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
from metriclearn.evaluation.model_fits import AUTO, CHOICE_OPTIONS, ModelFits, conditional_fits
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model import choice_model
from metriclearn.model.metrics import METRICS, Euclidean, Metric, build_metric

__all__ = ["CrossValidation", "Model", "cross_validate", "fold_masks", "is_conditional", "parse_folds"]


@dataclass(frozen=True)
class Model:
    """The metric model being evaluated: a family of `metriclearn.model.metrics` with its options.

    `reference_starts` (label -> start (d,)): where a conditional family's fitted M(q_s) is reported
    (`CrossValidation.at_starts`; `metriclearn.evaluation.reference_starts`); a constant family ignores them."""

    family: str
    dof: int
    continuous: Sequence[bool] | None = None
    normalization: str = "frobenius"
    options: Mapping[str, object] = field(default_factory=dict)
    reference_starts: Mapping[str, torch.Tensor] = field(default_factory=dict)

    @property
    def diagonal(self) -> bool:
        """Whether the family holds M's off-diagonal entries at zero (no correlations to report)."""
        return self.family in ("diagonal", "euclidean")

    @property
    def conditional(self) -> bool:
        """Whether the family's M depends on the start (its fits give one M per question)."""
        return is_conditional(self.family)

    def structure(self) -> Metric:
        """A metric module of this model, for its parameters' names and shapes (a conditional ``strength="auto"``
        built with strength 0 and without the choice's own options: the prior's strength does not enter M)."""
        options = dict(self.options)
        if options.get("strength") == AUTO:
            options = {k: v for k, v in options.items() if k not in CHOICE_OPTIONS} | {"strength": 0.0}
        return build_metric(self.family, self.dof, self.continuous, self.normalization, **options)

    def matrices_at(self, parameters: torch.Tensor, names: Sequence[str], starts: torch.Tensor) -> torch.Tensor:
        """The M at starts (r, d) of B fits' `parameters` (B, P), named `names` (`BatchedFit.parameter_names`):
        (B, r, d, d) (a constant family's one M at every start)."""
        metric = self.structure()
        owned = dict(metric.named_parameters())
        names = [name.removeprefix("metric.") for name in names]
        matrices = []
        with torch.no_grad():
            for theta in parameters:
                for name, value in zip(names, torch.split(theta, [owned[n].numel() for n in names])):
                    owned[name].copy_(value.reshape(owned[name].shape))
                matrices.append(metric.matrix(starts))
        return torch.stack(matrices)

    def fit(
        self,
        start: torch.Tensor,
        choices: torch.Tensor,
        probs: torch.Tensor,
        weights: torch.Tensor | None = None,
        family: str | None = None,
        normalization: str | None = None,
    ) -> ModelFits:
        """`fit_batched` of this model (or of another `family`/`normalization`, e.g. the fair Euclidean's); a
        conditional family's fits (`conditional_fits`: M at each question's start, (B, n, d, d))."""
        options = self.options if family is None else {}
        family, normalization = family or self.family, normalization or self.normalization
        if is_conditional(family):
            return conditional_fits(self.dof, start, choices, probs, weights, self.continuous, normalization, options)
        fit = fit_batched(family, self.dof, start, choices, probs, weights, self.continuous, normalization, options)
        return ModelFits.of(fit)


def is_conditional(family: str) -> bool:
    """Whether the metric family `family` is start-dependent (False for an unknown name: `build_metric` refuses it)."""
    return family in METRICS and METRICS[family].conditional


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
    question (a conditional family's: the mean of its M(q_s) over the questions' starts), `fair_scale` (B,) the
    fair Euclidean's ||M||_F on every question, `converged` (B,) every fit of the replicate converged, `answered`
    (B, n) the questions with answers in the replicate; `at_starts` (label -> (B, d, d)) a conditional fit on every
    question at the model's `reference_starts` (empty for a constant family)."""

    heldout: dict[str, torch.Tensor]
    train: dict[str, torch.Tensor]
    matrices: torch.Tensor
    fair_scale: torch.Tensor
    converged: torch.Tensor
    answered: torch.Tensor
    at_starts: dict[str, torch.Tensor] = field(default_factory=dict)


def _per_question_kl(matrices: torch.Tensor, start, choices, probs, continuous) -> torch.Tensor:
    """KL of every question under every fit: matrices (B, k, d, d), or (B, k, n, d, d) one per question (a
    conditional family's), probs (B, n, m) -> (B, k, n)."""
    per_question = matrices if matrices.ndim == 5 else matrices[:, :, None]
    log_sigma = choice_model.choice_log_probabilities(per_question, start, choices, continuous)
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
            fit.matrices.reshape(b, k + 1, *fit.matrices.shape[1:]), start, choices, probs, model.continuous
        )
        train[name] = kl[:, 0]
        heldout[name] = (kl[:, 1:] * masks[None].double()).sum(1)  # each question scored by the fold that held it out
    for name, log_sigma in _fixed_log_probabilities(model, start, choices, references).items():
        train[name] = heldout[name] = choice_model.kl_divergence(probs, log_sigma.expand_as(probs))
    for table in (heldout, train):
        for name in table:
            table[name] = table[name] * answered.double()
    converged = torch.stack([fit.converged.reshape(b, k + 1).all(-1) for fit in fits.values()]).all(0)
    fair_scale = torch.linalg.matrix_norm(fits["fair_euclidean"].matrices.reshape(b, k + 1, model.dof, model.dof)[:, 0])
    on_every, at_starts = _fitted_on_every_question(model, fits["learned"], b, k)
    return CrossValidation(heldout, train, on_every, fair_scale, converged, answered, at_starts)


def _fixed_log_probabilities(
    model: Model, start: torch.Tensor, choices: torch.Tensor, references: Mapping[str, torch.Tensor] | None
) -> dict[str, torch.Tensor]:
    """The log answer probabilities (n, m) of the methods nothing is fitted for: the paper's Euclidean metric, chance,
    then each of `references` (answer probabilities (n, m))."""
    n, m = choices.shape[:2]
    paper = Euclidean(model.dof, model.continuous).matrix().detach()
    return {
        "euclidean": choice_model.choice_log_probabilities(paper, start, choices, model.continuous),
        "chance": torch.full((n, m), -math.log(m), dtype=torch.float64),
    } | {name: torch.as_tensor(p, dtype=torch.float64).log() for name, p in (references or {}).items()}


def _fitted_on_every_question(
    model: Model, learned: ModelFits, b: int, k: int
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Of the B x (k + 1) learned fits, those on every question: M (B, d, d) (a conditional family's: the mean of its
    M(q_s) over the questions' starts) and, for a conditional family, M at its reference starts (label -> (B, d, d))."""
    on_every = learned.matrices.reshape(b, k + 1, *learned.matrices.shape[1:])[:, 0]
    if not model.conditional:
        return on_every, {}
    on_every = on_every.mean(-3)  # the mean over the questions' starts
    if not model.reference_starts:
        return on_every, {}
    every = learned.parameters.reshape(b, k + 1, -1)[:, 0]
    labels, starts = zip(*model.reference_starts.items())
    matrices = model.matrices_at(every, learned.parameter_names, torch.stack(starts))
    return on_every, {label: matrices[:, i] for i, label in enumerate(labels)}
