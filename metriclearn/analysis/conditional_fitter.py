"""The conditional metric M(q_s) as the start-dependence comparison's `ConditionalFitter`, its strength chosen inside
the training split.

`StrengthSelectedFit` fits `metric=conditional` (`metriclearn.learning.conditional_fit.fit_conditional`,
free scale, warm-started from the constant full fit) to the training questions of one fold with
``strength="auto"``: the prior's strength (its pull of M(q_s) towards a constant metric) is the
one of `strengths` with the least held-out KL over `inner_folds` folds of the training
questions alone (`choose_strength`), then the fit to all the training questions uses it.

>>> ConditionalSettings().joints, ConditionalSettings().strengths
((2,), (0.1, 1.0, 10.0, 100.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.analysis.start_models import YAW, FittedConditional
from metriclearn.errors import MetricLearnError
from metriclearn.learning.conditional_fit import fit_conditional

__all__ = ["ConditionalSettings", "StrengthSelectedFit"]


@dataclass(frozen=True)
class ConditionalSettings:
    """The conditional family's basis, frequencies and joints (None: every joint), the strengths to choose from,
    the inner folds that choose, and an LKJ prior on the constant part's correlations (None: none)."""

    basis: str = "fourier"
    frequencies: int = 1
    joints: tuple[int, ...] | None = (YAW,)
    strengths: tuple[float, ...] = (0.1, 1.0, 10.0, 100.0)
    inner_folds: int = 2
    lkj_eta: float | None = None

    def options(self) -> dict[str, object]:
        """The family's options with the strength left to the inner folds."""
        joints = None if self.joints is None else list(self.joints)
        return {"basis": self.basis, "frequencies": self.frequencies, "joints": joints, "strength": "auto"} | (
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

    def __call__(self, start, choices, probs, weights) -> FittedConditional:
        fit = fit_conditional(
            start.shape[-1],
            start,
            choices,
            probs,
            continuous=self.continuous,
            normalization="free",
            weights=weights,
            folds=self.settings.inner_folds,
            strengths=self.settings.strengths,
            **self.settings.options(),
        )
        self.chosen.append(fit.strength)
        return FittedConditional(fit.metric.matrix, fit.converged)
