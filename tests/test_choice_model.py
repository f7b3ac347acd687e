"""The choice model: wrapped squared M-distances, choice probabilities and KL against NumPy/SciPy references."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.special
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import (
    choice_log_probabilities,
    choice_probabilities,
    kl_divergence,
    squared_distance,
    squared_norm,
)

from checks import gen

CONTINUOUS = torch.tensor([True, False, False])


def spd(g: torch.Generator, *batch: int, d: int = 3) -> torch.Tensor:
    a = torch.randn(*batch, d, d, generator=g, dtype=torch.float64)
    return a @ a.mT + 0.1 * torch.eye(d, dtype=torch.float64)


def reference_distances(metric: np.ndarray, start: np.ndarray, choices: np.ndarray) -> np.ndarray:
    """Independent: the continuous shoulder wrapped through complex exponentials."""
    diff = start[..., None, :] - choices
    diff[..., 0] = np.angle(np.exp(1j * diff[..., 0]))
    return np.einsum("...mi,...ij,...mj->...m", diff, metric, diff)


def test_squared_distance_wraps_only_the_continuous_joints():
    a = torch.tensor([3.0, 3.0, 3.0], dtype=torch.float64)
    b = torch.tensor([-3.0, -3.0, -3.0], dtype=torch.float64)
    eye = torch.eye(3, dtype=torch.float64)
    # the shoulder's 6 rad difference wraps to 6 - 2 pi; the others stay 6
    expected = (6 - 2 * np.pi) ** 2 + 36 + 36
    assert squared_distance(a, b, eye, CONTINUOUS).item() == pytest.approx(expected, rel=1e-14)
    assert squared_distance(a, b, eye).item() == pytest.approx(3 * 36, rel=1e-14)


@pytest.mark.parametrize(
    "z_shape, M_shape", [((5, 7), (7, 7)), ((5, 7), (5, 7, 7)), ((5, 4, 7), (5, 1, 7, 7)), ((5, 4, 7), (5, 4, 7, 7))]
)
def test_squared_norm_matches_numpy_for_shared_broadcast_and_per_vector_metrics(z_shape, M_shape):
    g = gen(3)
    z = torch.randn(*z_shape, generator=g, dtype=torch.float64)
    M = spd(g, *M_shape[:-2], d=7)
    reference = np.einsum(
        "...i,...ij,...j->...", z.numpy(), np.broadcast_to(M.numpy(), z_shape[:-1] + (7, 7)), z.numpy()
    )
    np.testing.assert_allclose(squared_norm(z, M).numpy(), reference, rtol=1e-13)


def test_choice_probabilities_match_a_scipy_reference():
    g = gen(0)
    metric, start, choices = (
        spd(g),
        torch.randn(5, 3, generator=g, dtype=torch.float64),
        3 * torch.randn(5, 4, 3, generator=g, dtype=torch.float64),
    )
    ours = choice_probabilities(metric, start, choices, CONTINUOUS, beta=2.5, lapse=0.2)
    squared = reference_distances(metric.numpy(), start.numpy(), choices.numpy())
    reference = 0.8 * scipy.special.softmax(-2.5 * squared, axis=-1) + 0.2 / 4
    np.testing.assert_allclose(ours.numpy(), reference, atol=1e-14)
    np.testing.assert_allclose(
        choice_log_probabilities(metric, start, choices, CONTINUOUS, beta=2.5).exp().numpy(),
        scipy.special.softmax(-2.5 * squared, axis=-1),
        atol=1e-14,
    )


def test_batched_metrics_broadcast_against_the_questions():
    g = gen(1)
    metrics = spd(g, 6, 1)  # (P, 1, d, d): one metric per participant
    start, choices = (
        torch.randn(5, 3, generator=g, dtype=torch.float64),
        torch.randn(5, 4, 3, generator=g, dtype=torch.float64),
    )
    probs = choice_probabilities(metrics, start, choices, CONTINUOUS)
    assert probs.shape == (6, 5, 4)
    for p in range(6):
        squared = reference_distances(metrics[p, 0].numpy(), start.numpy(), choices.numpy())
        np.testing.assert_allclose(probs[p].numpy(), scipy.special.softmax(-squared, axis=-1), atol=1e-14)


def test_kl_divergence_matches_scipy_and_ignores_unchosen_answers():
    g = gen(2)
    log_sigma = torch.log_softmax(torch.randn(7, 4, generator=g, dtype=torch.float64), -1)
    f = torch.rand(7, 4, generator=g, dtype=torch.float64)
    f[f < 0.3] = 0.0
    f[0] = torch.tensor([1.0, 0.0, 0.0, 0.0])
    f = f / f.sum(-1, keepdim=True)
    expected = scipy.special.rel_entr(f.numpy(), log_sigma.exp().numpy()).sum(-1)
    np.testing.assert_allclose(kl_divergence(f, log_sigma).numpy(), expected, rtol=1e-12, atol=1e-15)
    assert kl_divergence(log_sigma.exp(), log_sigma).abs().max().item() < 1e-15


def test_a_lapse_outside_zero_one_is_refused():
    eye, start, choices = (
        torch.eye(2, dtype=torch.float64),
        torch.zeros(2, dtype=torch.float64),
        torch.ones(3, 2, dtype=torch.float64),
    )
    with pytest.raises(MetricLearnError, match=r"lapse=1.5; expected a probability in \[0, 1\]"):
        choice_probabilities(eye, start, choices, lapse=1.5)
