"""metriclearn.evaluation.group_recovery: the oracle classifier against a hand computation, the alignment against
its closed form, and the comparison of a mixture with the oracle on a constructed two-group study."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from metriclearn import MetricLearnError
from metriclearn.evaluation.group_recovery import (
    RecordedGroups,
    compare_groups,
    log_likelihood_ratio,
    oracle_classification,
    recorded_start,
)
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.learning import MixtureData, fit_mixture
from metriclearn.learning.mixture import parse_components
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization, free_groups
from metriclearn.learning.mixture.mixture_fit import pooled_starts
from metriclearn.model.choice_model import choice_probabilities

from checks import gen

POPULATION = torch.tensor([[0.6, -0.45, 0.3], [-0.45, 0.4, -0.1], [0.3, -0.1, 0.35]], dtype=torch.float64)
POPULATION = POPULATION / POPULATION.norm()
EUCLIDEAN = torch.eye(3, dtype=torch.float64) / 3**0.5


def _study(sizes: tuple[int, int], questions: int, beta: float, lapse: float, seed: int) -> MixtureData:
    """sizes[0] participants judging by POPULATION, then sizes[1] by EUCLIDEAN, each answering every question once
    by the choice model with `beta` and `lapse`; random questions of 4 choices, no continuous joint."""
    g = gen(seed)
    start = 2 * torch.rand(questions, 3, generator=g, dtype=torch.float64) - 1
    choices = start[:, None] + torch.randn(questions, 4, 3, generator=g, dtype=torch.float64)
    counts = []
    for metric, size in zip((POPULATION, EUCLIDEAN), sizes):
        sigma = choice_probabilities(metric, start, choices, beta=beta, lapse=lapse)
        for _ in range(size):
            drawn = torch.multinomial(sigma, 1, generator=g)
            counts.append(torch.zeros(questions, 4, dtype=torch.float64).scatter_(1, drawn, 1.0))
    p = sum(sizes)
    ids = tuple(f"p{i:02d}" for i in range(p))
    return MixtureData(start, choices, torch.stack(counts), torch.ones(p, dtype=torch.float64), ids, (False,) * 3)


def _truth(data: MixtureData, sizes: tuple[int, int], beta: float, lapse: float) -> RecordedGroups:
    euclidean = torch.arange(sum(sizes)) >= sizes[0]
    return RecordedGroups(POPULATION, beta, lapse, euclidean, data.participant_ids, 0.5)


def _hand_log_likelihood(counts: np.ndarray, metric: np.ndarray, start, choices, beta: float, lapse: float) -> float:
    """sum over questions and choices of counts * log((1 - lapse) softmax(-beta d) + lapse / m), loop by loop."""
    total = 0.0
    for i in range(start.shape[0]):
        distances = [float((start[i] - c) @ metric @ (start[i] - c)) for c in choices[i]]
        weights = [math.exp(-beta * value) for value in distances]
        for j, weight in enumerate(weights):
            if counts[i, j] > 0:
                total += counts[i, j] * math.log((1 - lapse) * weight / sum(weights) + lapse / len(weights))
    return total


def test_the_oracle_classifier_is_the_likelihood_ratio_by_hand():
    beta, lapse = 2.0, 0.05
    data = _study((3, 3), questions=8, beta=beta, lapse=lapse, seed=1)
    ratio = log_likelihood_ratio(data.counts, POPULATION, data.start, data.choices, data.continuous, beta, lapse)
    start, choices = data.start.numpy(), data.choices.numpy()
    expected = [
        _hand_log_likelihood(c, POPULATION.numpy(), start, choices, beta, lapse)
        - _hand_log_likelihood(c, EUCLIDEAN.numpy(), start, choices, beta, lapse)
        for c in data.counts.numpy()
    ]
    np.testing.assert_allclose(ratio.numpy(), expected, rtol=1e-12, atol=1e-12)
    classes = oracle_classification(data, _truth(data, (3, 3), beta, lapse))
    assert classes.tolist() == [value < 0 for value in expected]


def test_alignment_is_its_closed_form_for_a_rotated_diagonal_metric():
    a, b, angle = 3.0, 0.5, 0.4
    rotation = torch.tensor(
        [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]], dtype=torch.float64
    )
    diagonal = torch.diag(torch.tensor([a, b], dtype=torch.float64))
    rotated = rotation @ diagonal @ rotation.T
    # tr(R D R^T D) = (a^2 + b^2) cos^2 + 2 a b sin^2, both norms sqrt(a^2 + b^2); scale-free in the fit
    expected = math.cos(angle) ** 2 + 2 * a * b * math.sin(angle) ** 2 / (a**2 + b**2)
    value = alignment(diagonal, torch.stack([5.0 * rotated, rotated]))
    np.testing.assert_allclose(value.numpy(), [expected, expected], rtol=0, atol=1e-15)


def test_a_two_group_study_compared_with_the_oracle():
    sizes, beta, lapse = (6, 6), 6.0, 0.05
    data = _study(sizes, questions=30, beta=beta, lapse=lapse, seed=3)
    truth = _truth(data, sizes, beta, lapse)
    mixture = fit_mixture(data, ["diagonal", "euclidean"], seed=0, restarts=1)  # diagonal: a cheap free family
    result = compare_groups(data, truth, mixture)
    assert (result.participants, result.euclidean_participants, result.recorded_share) == (12, 6, 0.5)
    oracle = oracle_classification(data, truth)
    assert result.oracle_correct == (oracle == truth.euclidean).double().mean().item()
    assert result.mixture_correct == ((mixture.responsibilities[:, 1] > 0.5) == truth.euclidean).double().mean().item()
    assert result.estimated_share == mixture.weights[1].item()
    # the oracle fit is a one-component mixture (the free-scale fit) of the same family to the non-Euclidean group
    group = torch.arange(6)
    ids = data.participant_ids[:6]
    alone = MixtureData(data.start, data.choices, data.counts[group], data.multiplicity[group], ids, data.continuous)
    oracle_matrix = fit_mixture(alone, ["diagonal"], restarts=1).components[0].matrix
    cosine = lambda m: float((POPULATION * m).sum() / m.norm())  # noqa: E731 (POPULATION has unit norm)
    assert result.oracle_alignment == pytest.approx(cosine(oracle_matrix), abs=1e-7)
    assert result.mixture_alignment == pytest.approx(cosine(mixture.components[0].matrix), abs=1e-12)
    assert result.single_alignment > 0.0
    # well separated groups: both classify everyone as recorded, and the mixture meets the targets
    assert result.oracle_correct == result.mixture_correct == 1.0
    assert result.classification_holds and result.share_holds and result.alignment_holds
    # EM from the recorded groups: its first M-step fits the oracle's group alone; it ends at the mixture's maximum
    specs = parse_components(["diagonal", "euclidean"], dof=3)
    first = ExpectationMaximization(data, specs, pooled_starts(data, free_groups(specs)))
    first.start_from(torch.stack([(~truth.euclidean).double(), truth.euclidean.double()], 1))
    assert torch.allclose(first.matrices[0], oracle_matrix, atol=1e-6) and first.iterations == 1
    with pytest.raises(MetricLearnError, match=r"shape \(12, 3\); expected \(12, 2\) probabilities"):
        first.start_from(torch.full((12, 3), 1 / 3, dtype=torch.float64))
    started = recorded_start(data, truth, mixture)
    assert result.recorded_start_log_likelihood == pytest.approx(mixture.log_likelihood, rel=1e-8)
    assert result.recorded_start_correct == 1.0 and result.log_likelihood == mixture.log_likelihood
    assert all(b >= a - 1e-9 * abs(a) for a, b in zip(started.trace, started.trace[1:]))


def test_the_comparison_needs_both_groups_and_the_same_participants():
    sizes = (4, 4)
    data = _study(sizes, questions=10, beta=4.0, lapse=0.05, seed=5)
    mixture = fit_mixture(data, ["diagonal", "euclidean"], seed=0, restarts=1, max_iter=1)
    truth = _truth(data, sizes, 4.0, 0.05)
    everyone = RecordedGroups(POPULATION, 4.0, 0.05, torch.zeros(8, dtype=torch.bool), data.participant_ids, 0.0)
    with pytest.raises(MetricLearnError, match=r"0 of 8 participants are recorded Euclidean-minded"):
        compare_groups(data, everyone, mixture)
    renamed = RecordedGroups(POPULATION, 4.0, 0.05, truth.euclidean, tuple(reversed(data.participant_ids)), 0.5)
    with pytest.raises(MetricLearnError, match=r"name different participants"):
        compare_groups(data, renamed, mixture)
    single = fit_mixture(data, ["euclidean"], restarts=1)
    with pytest.raises(MetricLearnError, match=r"components \['euclidean'\]; the group comparison expects two"):
        compare_groups(data, truth, single)
