"""The sequential design under a mixture estimate: the mixed information gain against a direct computation, and
the design's responsibilities, weighted counts and choice against a mixture fit of the same answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy import stats

from metriclearn.data import load_dataset
from metriclearn.design import Pool, mixture_sequential
from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.information_gain import distance_features, feature_information, matrix_coordinates
from metriclearn.design.mixture_sequential import MixtureSequentialDesign
from metriclearn.errors import MetricLearnError
from metriclearn.learning.mixture.mixture_fit import fit_mixture
from metriclearn.model.choice_model import choice_probabilities

REPO = Path(__file__).resolve().parents[1]


def _random_case(seed: int, n: int, m: int, draws: int) -> tuple[torch.Tensor, ...]:
    """n questions of m choices in 3 joints (start, choices), `draws` SPD posterior samples and another
    component's answer probabilities (n, m), seeded."""
    g = torch.Generator().manual_seed(seed)
    start, choices = torch.randn(n, 3, generator=g, dtype=torch.float64), torch.randn(n, m, 3, generator=g).double()
    factors = torch.randn(draws, 3, 3, generator=g, dtype=torch.float64)
    samples = factors @ factors.mT + 0.1 * torch.eye(3, dtype=torch.float64)
    other = torch.softmax(torch.randn(n, m, generator=g, dtype=torch.float64), -1)
    return start, choices, samples, other


def test_mixed_information_gain_matches_a_direct_computation():
    start, choices, samples, other = _random_case(4, n=5, m=4, draws=7)
    features = distance_features(start, choices)
    share = 0.3
    gain = feature_information(matrix_coordinates(samples), features, share, other)
    p = torch.stack([share * choice_probabilities(s, start, choices) + (1 - share) * other for s in samples])
    expected = stats.entropy(p.mean(0).numpy(), axis=-1) - stats.entropy(p.numpy(), axis=-1).mean(0)
    assert torch.allclose(gain, torch.tensor(expected), atol=1e-12)
    assert torch.allclose(
        feature_information(matrix_coordinates(samples), features, 1.0, other),
        feature_information(matrix_coordinates(samples), features),
        atol=1e-12,
    )
    assert feature_information(matrix_coordinates(samples), features, 0.0, other).abs().max() < 1e-12


def test_information_about_the_metric_and_the_component_matches_the_joint_table():
    start, choices, samples, other = _random_case(5, n=4, m=3, draws=6)
    coordinates, features, share = matrix_coordinates(samples), distance_features(start, choices), 0.3
    gain = feature_information(coordinates, features, share, other, component=True)
    # the unknown u = (M_s, z = 1) with probability share / S each, or z = 0 with 1 - share: I(Y; u) from its table
    answer = torch.stack([choice_probabilities(s, start, choices) for s in samples]).numpy()  # (S, N, m)
    prior = np.append(np.full(len(samples), share / len(samples)), 1 - share)
    conditional = np.concatenate([answer, other.numpy()[None]])  # (S + 1, N, m)
    joint = prior[:, None, None] * conditional
    marginal = joint.sum(0)
    expected = (joint * np.log(conditional / marginal[None])).sum((0, 2))
    assert torch.allclose(gain, torch.tensor(expected), atol=1e-12)
    assert bool((gain >= feature_information(coordinates, features, share, other) - 1e-12).all())
    assert torch.allclose(
        feature_information(coordinates, features, 1.0, other, component=True),
        feature_information(coordinates, features),
        atol=1e-12,
    )


def _pool(planar3) -> Pool:
    """Five contraction questions of the shipped planar3 dataset (the generator's): a pool without drawing one."""
    questions = load_dataset(REPO / "datasets" / "planar3_sim").questions
    return Pool(planar3, questions[questions["task"] == "contraction"].head(5).reset_index(drop=True))


def test_the_design_weights_answers_by_the_mixture_fits_responsibilities(planar3, monkeypatch):
    pool = _pool(planar3)
    fits, starts = [], []

    def recorded(data, components, restarts, max_iter, initial):
        fits.append((data, fit_mixture(data, components, restarts=restarts, max_iter=max_iter, initial=initial)))
        starts.append(initial)
        return fits[-1][1]

    monkeypatch.setattr(mixture_sequential, "fit_mixture", recorded)
    design = MixtureSequentialDesign(pool, 3, "diagonal", DesignOptions(samples=32), refit_every=6, max_iter=5)
    answers = [(0, 0, 1), (0, 1, 0), (1, 0, 1), (1, 2, 3), (2, 3, 2), (2, 1, 0)]
    for person, row, choice in answers[:-1]:
        design.add(person, row, choice)
        design.update()
    assert design.refits == 0 and bool((design.shares == 1.0).all())  # the single-metric design until the first fit
    design.add(*answers[-1])
    design.update()
    counts = torch.zeros(3, 5, 4, dtype=torch.float64)
    for person, row, choice in answers:
        counts[person, row, choice] += 1
    (data, fit), asked = fits[0], torch.tensor([0, 1, 2, 3])
    assert len(fits) == 1 and data.participant_ids == ("p0", "p1", "p2") and torch.equal(data.counts, counts[:, asked])
    assert torch.equal(data.start, pool.tensors()[1][asked]) and data.continuous == tuple(planar3.continuous.tolist())
    assert torch.equal(design.shares, fit.responsibilities[:, 0])
    assert torch.allclose(design.single.counts, torch.einsum("p,pnm->nm", design.shares, counts), atol=1e-12)
    gains = design.gains(0, "contraction", torch.Generator().manual_seed(1))
    assert design.next_question(0, "contraction", torch.Generator().manual_seed(1)) == int(gains.argmax())
    design.shares[1] = 0.0  # a participant surely Euclidean-minded: no question teaches about M
    assert design.gains(1, "contraction", torch.Generator().manual_seed(1)).abs().max() < 1e-12
    design.refit()  # the next refit warm-starts from the last fit, one more start beside the seeded restart
    assert starts == [None, fit] and len(fits[1][1].restart_log_likelihoods) == 2


def test_bad_mixture_designs_are_refused(planar3):
    pool = _pool(planar3)
    with pytest.raises(MetricLearnError, match=r"refit_every=0; expected an integer >= 1"):
        MixtureSequentialDesign(pool, 3, refit_every=0)
    with pytest.raises(MetricLearnError, match=r"participant 3; expected one of 0..2"):
        MixtureSequentialDesign(pool, 3).add(3, 0, 0)
    with pytest.raises(MetricLearnError, match=r"answer \(pool row 5, choice 0\); expected a row in 0..4 and a choice"):
        MixtureSequentialDesign(pool, 3).add(0, 5, 0)
