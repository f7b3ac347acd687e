"""The mixture in a recovery study: each simulated study's participants fitted by `fit_mixture`, one free component scored.

A recovery table (`metriclearn.evaluation.recovery.recovery_table`) with the family ``"mixture"``
fits every simulated study of N participants, each participant's own answers to the first Q
questions, by `fit_mixture` with the study's `RecoveryMixture` components (by default
``[full, euclidean]``: one free metric and one Euclidean-minded group with its own beta) from
`restarts` seeded restarts (the recovery's seed, every study alike), with `lapse` each component
answering with a lapse of its own (`fit_mixture(..., lapse=True)`). The scored component is the
first free component of a family other than euclidean (the one that can be the planted metric);
its matrix is what the recovery's alignment compares with the planted metric. Beside it each
study's Euclidean weight: the summed weight of its Euclidean-minded components
(`MixtureFit.euclidean_positions`; 0 when it has none).

>>> recovery = RecoveryMixture.of(None, dof=3)
>>> recovery.labels, recovery.family, recovery.restarts
(['full', 'euclidean'], 'full', 2)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.mixture import Component, MixtureData, fit_mixture, parse_components

__all__ = ["DEFAULT_COMPONENTS", "MIXTURE", "MixtureStudies", "RecoveryMixture"]

MIXTURE = "mixture"  #: the family name a recovery table gives its mixture fits
DEFAULT_COMPONENTS = ("full", "euclidean")


@dataclass(frozen=True)
class MixtureStudies:
    """The mixture fits of B studies: the scored component's matrices (B, d, d), the Euclidean weights (B,) and
    whether each EM run converged (B,) bool."""

    matrices: torch.Tensor
    euclidean_weights: torch.Tensor
    converged: torch.Tensor


@dataclass(frozen=True)
class RecoveryMixture:
    """The mixture a recovery fits: `specification` as `fit_mixture` takes it, its parsed `components`, `restarts`,
    the position `scored` of the component compared with the planted metric, and `lapse` (its components with
    lapses of their own)."""

    specification: tuple
    components: tuple[Component, ...]
    restarts: int
    scored: int
    lapse: bool = False

    @classmethod
    def of(cls, components: int | Sequence | None, dof: int, restarts: int = 2, lapse: bool = False) -> RecoveryMixture:
        """components None: `DEFAULT_COMPONENTS`. MetricLearnError for a bad specification, restarts < 1, a lapse
        that is not a bool, or no free component of a family other than euclidean (nothing that could be the
        planted metric)."""
        specification = DEFAULT_COMPONENTS if components is None else components
        if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 1:
            raise MetricLearnError(f"restarts={restarts!r}; expected an integer >= 1 (EM restarts per study's fit)")
        if not isinstance(lapse, bool):
            raise MetricLearnError(f"lapse={lapse!r}; expected true or false (the mixture's components with lapses)")
        parsed = parse_components(specification, dof)
        scored = [k for k, c in enumerate(parsed) if c.free and c.family != "euclidean"]
        if not scored:
            raise MetricLearnError(
                f"components={list(specification) if isinstance(specification, (list, tuple)) else specification!r}: "
                "a recovery scores the mixture's free metric; expected a free full or diagonal component, "
                "e.g. [full, euclidean]"
            )
        frozen = specification if isinstance(specification, int) else tuple(specification)
        return cls(frozen, parsed, restarts, scored[0], lapse)

    @property
    def labels(self) -> list[str]:
        return [c.label for c in self.components]

    @property
    def family(self) -> str:
        """The scored component's family (whose directions and entries the table reports)."""
        return self.components[self.scored].family

    def fit_studies(
        self, start: torch.Tensor, choices: torch.Tensor, picks: torch.Tensor, continuous: Sequence[bool], seed: int
    ) -> MixtureStudies:
        """Fit every study: start (Q, d), choices (Q, m, d), picks (B, N, Q) the choice of each participant."""
        m = choices.shape[1]
        specification = self.specification if isinstance(self.specification, int) else list(self.specification)
        flags = tuple(bool(c) for c in continuous)
        matrices, weights, converged = [], [], []
        for study in picks:
            counts = torch.nn.functional.one_hot(study, m).to(torch.float64)  # (N, Q, m)
            ids = tuple(f"p{i + 1}" for i in range(len(study)))
            data = MixtureData(start, choices, counts, torch.ones(len(study), dtype=torch.float64), ids, flags)
            fit = fit_mixture(data, specification, seed=seed, restarts=self.restarts, lapse=self.lapse)
            matrices.append(fit.components[self.scored].matrix)
            weights.append(fit.weights[fit.euclidean_positions].sum())
            converged.append(fit.converged)
        return MixtureStudies(torch.stack(matrices), torch.stack(weights), torch.tensor(converged))
