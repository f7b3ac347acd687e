"""The conditional metric M(q_s) as the start-dependence comparison's `ConditionalFitter`, its strength chosen inside
the training split.

`StrengthSelectedFit` fits `metric=conditional` (`metriclearn.learning.conditional_fit`, free
scale, warm-started from the constant full fit) to the training questions of one fold: it
splits them into `inner_folds` inner folds (the training questions take them in turn; a study
lists its questions band by band, so every inner fold holds each band's share), fits every
strength of `strengths` (the Gaussian prior's precision pulling M(q_s) towards a constant
metric) on each inner training split, keeps the strength with the highest inner held-out
log-likelihood of the answer frequencies (sum_i sum_j f_ij log sigma_ij, the paper's weights),
and refits it on all the training questions. The strengths are fitted from the largest down,
each inner fit starting from the previous strength's (the first from the constant full fit),
and the final fit from the chosen strength's first inner fit: the path of solutions changes
little from one strength to the next, so each fit takes few iterations.

>>> ConditionalSettings().joints, ConditionalSettings().strengths
((2,), (0.3, 3.0, 30.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.analysis.start_models import YAW, FittedConditional
from metriclearn.errors import MetricLearnError
from metriclearn.learning.conditional_fit import fit_conditional, fit_conditional_batched
from metriclearn.model.choice_model import choice_log_probabilities

__all__ = ["ConditionalSettings", "StrengthSelectedFit"]


@dataclass(frozen=True)
class ConditionalSettings:
    """The conditional family's basis, frequencies and joints (None: every joint), the strengths to choose from,
    the inner folds that choose, and an LKJ prior on the constant part's correlations (None: none)."""

    basis: str = "fourier"
    frequencies: int = 1
    joints: tuple[int, ...] | None = (YAW,)
    strengths: tuple[float, ...] = (0.3, 3.0, 30.0)
    inner_folds: int = 2
    lkj_eta: float | None = None

    def options(self, strength: float) -> dict[str, object]:
        """The family's options at `strength`."""
        joints = None if self.joints is None else list(self.joints)
        return {"basis": self.basis, "frequencies": self.frequencies, "joints": joints, "strength": strength} | (
            {} if self.lkj_eta is None else {"lkj_eta": self.lkj_eta}
        )


class StrengthSelectedFit:
    """A `ConditionalFitter`: the strength chosen by inner held-out likelihood, then the fit to all training
    questions. `chosen` records the strength of every call."""

    def __init__(self, continuous: torch.Tensor, settings: ConditionalSettings = ConditionalSettings()):
        if settings.inner_folds < 2 or not settings.strengths:
            raise MetricLearnError(
                f"inner_folds={settings.inner_folds}, strengths={settings.strengths}; expected inner_folds >= 2 "
                "and at least one strength"
            )
        self.continuous, self.settings = continuous.tolist(), settings
        self.chosen: list[float] = []

    def _inner_fit(self, start, choices, probs, inner: torch.Tensor, strength: float, initial) -> tuple:
        """The inner held-out log-likelihood of the frequencies at `strength` and the inner fits' parameters:
        inner (n,) the inner fold, -1 outside the training questions; initial (folds, P) or None."""
        folds = self.settings.inner_folds
        weights = torch.stack([((inner >= 0) & (inner != k)).double() for k in range(folds)])
        fit, _ = fit_conditional_batched(
            start.shape[-1],
            start,
            choices,
            probs.expand(folds, -1, -1),
            weights,
            self.continuous,
            "free",
            self.settings.options(strength),
            initial,
        )
        logp = choice_log_probabilities(fit.matrices, start, choices, self.continuous)  # (folds, n, m)
        held = torch.stack([inner == k for k in range(folds)]).double()
        return float((held[..., None] * probs * logp).sum()), fit.parameters

    def __call__(self, start, choices, probs, weights) -> FittedConditional:
        train = torch.nonzero(weights > 0).squeeze(-1)
        inner = torch.full((len(start),), -1, dtype=torch.int64)
        inner[train] = torch.arange(len(train)) % self.settings.inner_folds
        scores, parameters, initial = {}, {}, None
        for strength in sorted(self.settings.strengths, reverse=True):
            scores[strength], initial = self._inner_fit(start, choices, probs, inner, strength, initial)
            parameters[strength] = initial[0]
        strength = max(scores, key=scores.__getitem__)
        self.chosen.append(strength)
        fit = fit_conditional(
            start.shape[-1],
            start,
            choices,
            probs,
            continuous=self.continuous,
            normalization="free",
            weights=weights,
            initial=parameters[strength],
            **self.settings.options(strength),
        )
        return FittedConditional(fit.metric.matrix, fit.converged)
