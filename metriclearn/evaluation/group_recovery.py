"""How well a mixture recovers a simulated study's groups, against the oracle that knows the simulation.

A simulated cell mixes participants who judge by their own metric around the population metric M
(||M||_F = 1) and Euclidean-minded ones who judge by I / sqrt(d), all with the cell's beta and
lapse (`metriclearn.simulation.simulate`); the dataset records who was in which group
(`metriclearn.data.simulated_groups.euclidean_minded`). A fitted `[full, euclidean]` mixture is
compared with:

- the oracle classifier: participant p is Euclidean-minded when the likelihood ratio of p's own
  answers under M against I / sqrt(d), both with the recorded beta and lapse, favours the
  Euclidean metric (`log_likelihood_ratio` < 0; a tie counts as not Euclidean-minded);
- the oracle fit: the mixture's free family with a free scale, fitted to the recorded
  non-Euclidean group alone (its pooled answers, each question weighted by its answers, as the
  mixture's M-step weighs them);
- the single model: the paper's model (full, Frobenius, beta = 1) fitted to everyone's pooled answers;
- the recorded start: the mixture's EM started from the recorded groups (their one-hot classes, then
  an M-step: the oracle fit and a Euclidean fit to the Euclidean-minded group) and run to
  convergence (`recorded_start`). Its log-likelihood against the mixture's tells a restart that
  stopped in a worse optimum (recorded start higher) from a likelihood maximum that itself
  classifies otherwise than the recorded groups (both at the same maximum).

Alignment is tr(M M_hat) / (||M||_F ||M_hat||_F) (`metriclearn.evaluation.recovery_scores.alignment`).
The targets (`GroupRecovery`): the mixture's share of participants classified as recorded
(posterior of the Euclidean component > 0.5 for Euclidean-minded) at least the oracle
classifier's less `CLASSIFICATION_POINTS`; its Euclidean weight within `SHARE_TOLERANCE` of the
recorded share (the recorded group's share of the cell's participants); its free component's
alignment at least the oracle fit's less `ALIGNMENT_TOLERANCE`. The oracle is the ceiling, so
the mixture doing better than it by chance fails no target. `compare_groups` compares a fitted
mixture; ``scripts/bench_mixture.py --targets`` compares every cell of a dataset.

>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> from metriclearn.learning.mixture import MixtureData
>>> data = load_dataset("datasets/planar3_sim")
>>> cell = MixtureData.of(PreferenceDataset(data, "naturalness", "contraction"))
>>> truth = RecordedGroups.of(data, "naturalness", "contraction", cell.participant_ids)
>>> int(truth.euclidean.sum()), bool((oracle_classification(cell, truth) == truth.euclidean).all())
(14, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from metriclearn.data.io import PreferenceData
from metriclearn.data.simulated_groups import euclidean_minded
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.evaluation.setup import ground_truth_metrics
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.mixture import Component, MixtureData, MixtureFit, MixtureOptions
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization, free_groups
from metriclearn.learning.mixture.mixture_fit import pooled_starts
from metriclearn.model.choice_model import choice_probabilities

__all__ = [
    "ALIGNMENT_TOLERANCE",
    "CLASSIFICATION_POINTS",
    "SHARE_TOLERANCE",
    "GroupRecovery",
    "RecordedGroups",
    "compare_groups",
    "log_likelihood_ratio",
    "oracle_classification",
    "recorded_start",
]

CLASSIFICATION_POINTS = 0.05
SHARE_TOLERANCE = 0.15
ALIGNMENT_TOLERANCE = 0.03


@dataclass(frozen=True)
class RecordedGroups:
    """One cell as the simulation made it: the population `metric` (d, d), `beta`, `lapse`, `euclidean` (P,) bool
    (who judged by I / sqrt(d), in the order of `participant_ids`) and the simulation's `share_setting`."""

    metric: torch.Tensor
    beta: float
    lapse: float
    euclidean: torch.Tensor
    participant_ids: tuple[str, ...]
    share_setting: float

    @classmethod
    def of(cls, data: PreferenceData, criterion: str, task: str, participant_ids: Sequence[str]) -> RecordedGroups:
        """What `data`'s metadata.yaml records for (criterion, task), for the participants `participant_ids`.

        MetricLearnError for data that are not simulated or record no groups."""
        file = str(data.path / "metadata.yaml")
        metrics = ground_truth_metrics(data.metadata, criterion, [task], file)
        if metrics is None:
            raise MetricLearnError(f"{file}: not a simulated dataset (simulated: true); it has no population metric")
        minded = set(euclidean_minded(data, criterion, task))
        settings = recorded_simulation(data.metadata, criterion, task)
        ids = tuple(participant_ids)
        euclidean = torch.tensor([who in minded for who in ids], dtype=torch.bool)
        return cls(metrics[0], settings["beta"], settings["lapse"], euclidean, ids, settings["euclidean_share"])


def log_likelihood_ratio(
    counts: torch.Tensor,
    metric: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool],
    beta: float,
    lapse: float,
) -> torch.Tensor:
    """log L(metric) - log L(I / sqrt(d)) of each participant's answers counts (P, n, m), both under the choice
    model with `beta` and `lapse`: metric (d, d), start (n, d), choices (n, m, d) -> (P,)."""
    d = metric.shape[-1]
    pair = torch.stack([metric, torch.eye(d, dtype=torch.float64) / d**0.5])
    log_sigma = choice_probabilities(pair[:, None], start, choices, continuous, beta, lapse).log()  # (2, n, m)
    scores = torch.where(counts[:, None] > 0, counts[:, None] * log_sigma, 0.0).sum((-2, -1))  # (P, 2)
    return scores[:, 0] - scores[:, 1]


def oracle_classification(data: MixtureData, truth: RecordedGroups) -> torch.Tensor:
    """The oracle's classes (P,) bool, True: Euclidean-minded (the ratio favours I / sqrt(d), `log_likelihood_ratio`)."""
    ratio = log_likelihood_ratio(
        data.counts, truth.metric, data.start, data.choices, data.continuous, truth.beta, truth.lapse
    )
    return ratio < 0


def _pooled_fit(data: MixtureData, rows: torch.Tensor, family: str, normalization: str, weighted: bool) -> torch.Tensor:
    """The fitted M (d, d) of `family` to the pooled answers of participants `rows` (P,) bool; `weighted`: each
    question weighted by its answers (the likelihood's weights), else alike (as `metriclearn-train`)."""
    pooled = torch.einsum("p,pnm->nm", data.multiplicity[rows], data.counts[rows])
    totals = pooled.sum(-1)
    weights = (totals / totals.mean())[None] if weighted else None
    probs = torch.where(totals[:, None] > 0, pooled / totals.clamp(min=1e-300)[:, None], 1 / pooled.shape[-1])[None]
    fit = fit_batched(family, data.dof, data.start, data.choices, probs, weights, data.continuous, normalization)
    return fit.matrices[0]


@dataclass(frozen=True)
class GroupRecovery:
    """A cell's comparison (`compare_groups`): participants and the recorded Euclidean-minded ones (distinct ids);
    the share of participants (repeats counted) classified as recorded by the oracle and by the mixture; the recorded, set and estimated
    Euclidean shares; the alignments of the oracle fit, the mixture's free component and the single model; the
    mixture's log-likelihood, and that of its EM started from the recorded groups with the share it classifies
    as recorded (`recorded_start`)."""

    participants: int
    euclidean_participants: int
    oracle_correct: float
    mixture_correct: float
    recorded_share: float
    share_setting: float
    estimated_share: float
    oracle_alignment: float
    mixture_alignment: float
    single_alignment: float
    log_likelihood: float
    recorded_start_log_likelihood: float
    recorded_start_correct: float

    @property
    def classification_holds(self) -> bool:
        return self.mixture_correct >= self.oracle_correct - CLASSIFICATION_POINTS

    @property
    def share_holds(self) -> bool:
        return abs(self.estimated_share - self.recorded_share) <= SHARE_TOLERANCE

    @property
    def alignment_holds(self) -> bool:
        return self.mixture_alignment >= self.oracle_alignment - ALIGNMENT_TOLERANCE


def _share(mask: torch.Tensor, multiplicity: torch.Tensor) -> float:
    """The share of participants (repeats counted) where `mask` (P,) holds."""
    return float((multiplicity * mask).sum() / multiplicity.sum())


def _components(mixture: MixtureFit) -> tuple[int, int]:
    """The indices of the mixture's free component and of its Euclidean one: a two-component [free, euclidean]."""
    labels = [c.label for c in mixture.components]
    free = [k for k, c in enumerate(mixture.components) if not c.pinned and c.family in ("full", "diagonal")]
    euclidean = [k for k, c in enumerate(mixture.components) if c.family == "euclidean"]
    if len(labels) != 2 or len(free) != 1 or len(euclidean) != 1:
        raise MetricLearnError(
            f"a mixture of components {labels}; the group comparison expects two: one free metric (full or "
            "diagonal, not conditional: the simulation records one constant metric) and one Euclidean, e.g. "
            "['full', 'euclidean']"
        )
    return free[0], euclidean[0]


def recorded_start(data: MixtureData, truth: RecordedGroups, mixture: MixtureFit) -> ExpectationMaximization:
    """The EM of `mixture`'s components (a two-component [free, euclidean] fit to `data`) started from the recorded
    groups (`ExpectationMaximization.start_from` their one-hot classes) and run to convergence with
    `fit_mixture`'s default iterations and tolerance, with lapses where the mixture has them; its components in
    the mixture's order."""
    free, euclidean = _components(mixture)
    specs = [
        Component(c.family, tuple(tuple(row) for row in c.matrix.tolist()) if c.pinned else None)
        for c in mixture.components
    ]
    classes = torch.zeros(len(truth.euclidean), 2, dtype=torch.float64)
    classes[:, free], classes[:, euclidean] = (~truth.euclidean).double(), truth.euclidean.double()
    groups = free_groups(specs)
    em = ExpectationMaximization(data, specs, pooled_starts(data, groups), lapse=mixture.lapse)
    em.start_from(classes)
    options = MixtureOptions()
    em.run(options.max_iter, options.tolerance)
    return em


def compare_groups(data: MixtureData, truth: RecordedGroups, mixture: MixtureFit) -> GroupRecovery:
    """Compare `mixture` (a two-component [free, euclidean] fit to `data`) with the oracle that knows `truth`.

    MetricLearnError when the participants of data, truth and mixture differ, or when either recorded
    group is empty (the oracle fit, or the comparison of classes, needs both)."""
    if not data.participant_ids == truth.participant_ids == mixture.participant_ids:
        raise MetricLearnError(
            "the data, the recorded groups and the mixture name different participants "
            f"({len(data.participant_ids)}, {len(truth.participant_ids)}, {len(mixture.participant_ids)}); "
            "expected the same ids in the same order"
        )
    minded = int(truth.euclidean.sum())
    if minded in (0, len(truth.euclidean)):
        raise MetricLearnError(
            f"{minded} of {len(truth.euclidean)} participants are recorded Euclidean-minded; the comparison "
            "expects both groups"
        )
    free, euclidean = _components(mixture)
    family = mixture.components[free].family
    oracle = _pooled_fit(data, ~truth.euclidean, family, "free", weighted=True)
    single = _pooled_fit(data, torch.ones_like(truth.euclidean), "full", "frobenius", weighted=False)
    fitted = torch.stack([oracle, mixture.components[free].matrix, single])
    aligned = alignment(truth.metric, fitted).tolist()
    classified = mixture.euclidean_classes()
    started = recorded_start(data, truth, mixture)
    started_classes = started.responsibilities[:, euclidean] > 0.5
    return GroupRecovery(
        participants=len(truth.euclidean),
        euclidean_participants=minded,
        oracle_correct=_share(oracle_classification(data, truth) == truth.euclidean, data.multiplicity),
        mixture_correct=_share(classified == truth.euclidean, data.multiplicity),
        recorded_share=_share(truth.euclidean, data.multiplicity),
        share_setting=float(truth.share_setting),
        estimated_share=float(mixture.weights[euclidean]),
        oracle_alignment=aligned[0],
        mixture_alignment=aligned[1],
        single_alignment=aligned[2],
        log_likelihood=mixture.log_likelihood,
        recorded_start_log_likelihood=started.trace[-1],
        recorded_start_correct=_share(started_classes == truth.euclidean, data.multiplicity),
    )
