"""Leave-participants-out cross-validation: models with any number of groups scored by held-out likelihood per answer.

The participants with answers (`MixtureData`) are cut into k folds from one seeded permutation
(`fold_masks` over participants, the same cut as question folds use). Every candidate model is
fitted on the other folds' participants and scores the held-out participants' own answers by
their log-likelihood (`metriclearn.model.likelihood`). For a mixture, a held-out participant's
likelihood is the marginal over its components, log sum_k pi_k exp(L_pk): who they are is not
known, only how the fitted groups would have answered. Every held-out answer counts once, so
the held-out log-likelihood per answer of models with 1 to K groups is comparable; the model
with the largest is chosen. With `lapse` every mixture's components answer with lapses of their
own (`fit_mixture(..., lapse=True)`) and the held-out answers are scored with them; ``free`` is then
the one-component mixture with a lapse, so that the candidates differ only in their groups;
``paper`` stays the paper's model (no lapse). Beside it, each candidate is fitted on every participant and its
BIC = -2 LL + p log P reported. A richer model's held-out gain can be noise (a mixture whose
second group is empty scores as the single model, give or take 1e-6 nats), so the chosen model
is the simplest within one standard error of the best (the one-standard-error rule of
cross-validation; the standard error paired by participant), and the best itself is named too.

The candidates (`candidates(family)`): ``paper`` (the paper's model: normalization frobenius,
beta = 1), ``free`` (the free-scale single model, the mixture with K = 1), ``mixture_2`` ..
``mixture_4`` (K free components of the family) and ``<family>+euclidean`` (one free metric and
a Euclidean-minded group with its own beta). A conditional family (M(q_s), scored with M at each
question's start) has the same candidates, its mixtures of conditional components fitted with its options.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> data = MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"))
>>> singles = [c for c in candidates("full") if c.name in ("paper", "free")]
>>> result = participant_cross_validate(data, singles, "full", folds=3, seed=0, restarts=1)
>>> result.best, result.fold.shape, bool(result.per_answer("free") > -1.39)    # chance: -log 4
('free', torch.Size([23]), True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.heldout import Model, fold_masks, is_conditional
from metriclearn.evaluation.model_fits import ModelFits
from metriclearn.learning.fit_checks import family_basis
from metriclearn.learning.mixture import MixtureData, MixtureFit, fit_mixture
from metriclearn.model.likelihood import answer_log_likelihood

__all__ = [
    "Candidate",
    "FittedModel",
    "ParticipantCrossValidation",
    "candidates",
    "marginal_log_likelihood",
    "participant_cross_validate",
    "subset",
]

LARGEST_K = 4  # the mixtures of free components compared: K = 2 .. LARGEST_K (K = 1 is the free single model)


def marginal_log_likelihood(
    counts: torch.Tensor,
    matrices: torch.Tensor,
    log_weights: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool],
    lapses: torch.Tensor | None = None,
) -> torch.Tensor:
    """Each participant's log sum_k pi_k exp(L_pk): counts (P, n, m), matrices (K, d, d) or (K, n, d, d) (one per
    question: a conditional metric's M at each question's start), log_weights (K,), lapses (K,; None: none) -> (P,)."""
    per_question = matrices.ndim == 4
    per_component = answer_log_likelihood(counts[:, None], matrices, start, choices, continuous, lapses, per_question)
    return torch.logsumexp(log_weights + per_component, dim=-1)


@dataclass(frozen=True)
class FittedModel:
    """A candidate fitted to some participants: `matrices` (K, d, d) (a conditional family's (K, n, d, d), M at each
    question's start), `log_weights` (K,), the training `log_likelihood` (marginal, repeats counted), its free
    `parameters`, `converged`, `lapses` (K,; None: a model without lapses)."""

    matrices: torch.Tensor
    log_weights: torch.Tensor
    log_likelihood: float
    parameters: int
    converged: bool
    lapses: torch.Tensor | None = None

    @classmethod
    def of_mixture(cls, fit: MixtureFit) -> FittedModel:
        matrices = fit.matrices
        lapses = torch.tensor([c.lapse for c in fit.components], dtype=torch.float64) if fit.lapse else None
        return cls(matrices, fit.weights.log(), fit.log_likelihood, fit.parameters, fit.converged, lapses)


@dataclass(frozen=True)
class Candidate:
    """A model compared by held-out likelihood: `name`; `components` a `fit_mixture` specification, or None for a
    single model of the family with `normalization` ("frobenius": the paper's, beta = 1; "free")."""

    name: str
    components: int | tuple | None = None
    normalization: str = "free"

    def fit(
        self,
        data: MixtureData,
        family: str,
        seed: int,
        restarts: int,
        lapse: bool = False,
        options: Mapping[str, object] | None = None,
    ) -> FittedModel:
        """This candidate fitted by maximum likelihood to `data`'s participants (repeats counted); with `lapse` a
        mixture's components, and the free single model (a mixture of one), with lapses of their own. `options`
        are a conditional family's own (its basis, strength, ...), which define it and its mixtures' conditional
        components; a constant family is fitted without options, as the mixtures are."""
        free_single = self.components is None and self.normalization == "free"
        if self.components is not None or (lapse and free_single):
            spec = 1 if self.components is None else self.components
            spec = spec if isinstance(spec, int) else list(spec)
            mixture_options = dict(options or {}) if is_conditional(family) else None
            fit = fit_mixture(data, spec, family, seed=seed, restarts=restarts, lapse=lapse, options=mixture_options)
            return FittedModel.of_mixture(fit)
        pooled = torch.einsum("p,pnm->nm", data.multiplicity, data.counts)
        totals = pooled.sum(-1)
        answered = totals > 0
        probs = torch.where(answered[:, None], pooled / totals.clamp(min=1)[:, None], 1.0 / pooled.shape[-1])
        model = Model(
            family, data.dof, data.continuous, self.normalization, dict(options or {}) if is_conditional(family) else {}
        )
        fit = model.fit(data.start, data.choices, probs[None], (totals / totals.mean())[None])
        matrices = fit.matrices.detach()
        log_likelihood = float(
            answer_log_likelihood(
                pooled, matrices[0], data.start, data.choices, data.continuous, per_question=model.conditional
            )
        )
        parameters = _free_parameters(model, fit)
        return FittedModel(
            matrices, torch.zeros(1, dtype=torch.float64), log_likelihood, parameters, bool(fit.converged.all())
        )


def _free_parameters(model: Model, fit: ModelFits) -> int:
    """The single model's identifiable parameters: the family's matrix entries less the scale that ||M||_F = 1 fixes;
    a conditional family's raw parameters less one per basis function and one for the constant (the joint costs'
    softmax is blind to a common shift of each)."""
    if not model.conditional:
        return family_basis(model.family, model.dof).shape[0] - (model.normalization == "frobenius")
    return fit.parameters.shape[1] - 1 - model.structure().size


def candidates(family: str) -> list[Candidate]:
    """The compared models for a metric family: paper, free, mixture_2..mixture_4, <family>+euclidean."""
    singles = [Candidate("paper", normalization="frobenius"), Candidate("free")]
    return [
        *singles,
        *[Candidate(f"mixture_{k}", k) for k in range(2, LARGEST_K + 1)],
        Candidate(f"{family}+euclidean", (family, "euclidean")),
    ]


def subset(data: MixtureData, keep: torch.Tensor) -> MixtureData:
    """The participants `keep` (P,) bool of `data`."""
    rows = keep.nonzero().flatten().tolist()
    return MixtureData(
        data.start,
        data.choices,
        data.counts[rows],
        data.multiplicity[rows],
        tuple(data.participant_ids[p] for p in rows),
        data.continuous,
    )


@dataclass(frozen=True)
class ParticipantCrossValidation:
    """`fold` (P,) each participant's fold; `heldout[name]` (P,) each participant's log-likelihood under the fit that
    did not see them; `answers` (P,); `full[name]` the fit on every participant (its BIC: `bic`); `converged[name]`
    every fit of the candidate converged."""

    fold: torch.Tensor
    heldout: dict[str, torch.Tensor]
    answers: torch.Tensor
    full: dict[str, FittedModel]
    converged: dict[str, bool]
    participants: float

    def per_answer(self, name: str) -> float:
        """The held-out log-likelihood per answer of candidate `name`, in nats."""
        return float(self.heldout[name].sum() / self.answers.sum())

    def bic(self, name: str) -> float:
        fit = self.full[name]
        return MixtureFit.information_criterion(fit.log_likelihood, fit.parameters, self.participants)

    @property
    def best(self) -> str:
        """The candidate with the largest held-out log-likelihood per answer (the first of equals)."""
        return max(self.heldout, key=self.per_answer)

    def standard_error(self, name: str) -> float:
        """The standard error of the best candidate's held-out log-likelihood per answer minus `name`'s, paired by
        participant: std of the participants' differences times sqrt(P), over the answers."""
        difference = self.heldout[self.best] - self.heldout[name]
        count = difference.numel()
        return float(difference.std() * count**0.5 / self.answers.sum()) if count > 1 else 0.0

    @property
    def chosen(self) -> str:
        """The one-standard-error rule: of the candidates whose held-out log-likelihood per answer is within one
        `standard_error` of the best's, the one with the fewest free parameters (the first of equals)."""
        best = self.per_answer(self.best)
        close = [name for name in self.heldout if self.per_answer(name) >= best - self.standard_error(name)]
        return min(close, key=lambda name: self.full[name].parameters)

    @property
    def chosen_by_bic(self) -> str:
        return min(self.full, key=self.bic)


def participant_cross_validate(
    data: MixtureData,
    models: Sequence[Candidate],
    family: str,
    folds: int,
    seed: int,
    restarts: int,
    lapse: bool = False,
    options: Mapping[str, object] | None = None,
) -> ParticipantCrossValidation:
    """Leave-participants-out held-out log-likelihood of every candidate in `models` (module doc), `folds` folds of
    participants from a permutation seeded by `seed`; mixtures fitted with `restarts` restarts seeded by `seed`,
    with `lapse` their components with lapses of their own (module doc); `options` a conditional family's own
    (`Candidate.fit`)."""
    count = len(data.participant_ids)
    if isinstance(folds, bool) or not isinstance(folds, int) or not 2 <= folds <= count:
        raise MetricLearnError(
            f"evaluation.participant_folds={folds!r}; expected an integer in 2..{count} (the participants with answers)"
        )
    if not bool((data.multiplicity == 1).all()):
        raise MetricLearnError("participant folds need each participant once (multiplicity 1), not a resample")
    masks = fold_masks(count, folds, seed)
    heldout = {c.name: torch.zeros(count, dtype=torch.float64) for c in models}
    converged = dict.fromkeys(heldout, True)
    for mask in masks:
        training, held = subset(data, ~mask), subset(data, mask)
        for candidate in models:
            fit = candidate.fit(training, family, seed, restarts, lapse, options)
            heldout[candidate.name][mask] = marginal_log_likelihood(
                held.counts, fit.matrices, fit.log_weights, data.start, data.choices, data.continuous, fit.lapses
            )
            converged[candidate.name] = converged[candidate.name] and fit.converged
    full = {c.name: c.fit(data, family, seed, restarts, lapse, options) for c in models}
    for name, fit in full.items():
        converged[name] = converged[name] and fit.converged
    fold = masks.double().argmax(0)
    return ParticipantCrossValidation(fold, heldout, data.counts.sum((1, 2)), full, converged, data.participants)
