"""A mixture with a conditional component (M(q_s)): its constant limit is the full component's mixture, and it
recovers a group judging by a start-dependent metric beside a Euclidean-minded one."""

from __future__ import annotations

import pytest
import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.recovery import alignment
from metriclearn.learning.mixture import MixtureData, fit_mixture
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.model.metrics import Conditional

from checks import gen
from simulated_datasets import single_thread

CONTINUOUS = (True, False, False)  # planar3: the shoulder is continuous


def test_a_conditional_component_without_its_basis_is_the_full_components_mixture():
    dataset = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
    with single_thread():
        full = fit_mixture(dataset, ["full", "euclidean"], seed=0, restarts=1)
        off = fit_mixture(dataset, ["conditional", "euclidean"], seed=0, restarts=1, options={"basis": "none"})
    assert abs(off.log_likelihood - full.log_likelihood) <= 1e-9 * abs(full.log_likelihood)
    assert torch.allclose(off.weights, full.weights, rtol=0, atol=1e-9)
    assert torch.allclose(off.components[0].matrix, full.components[0].matrix, rtol=0, atol=1e-7)
    assert off.parameters == full.parameters  # the basis off: the full metric's entries
    assert off.components[0].question_matrices.shape == (18, 3, 3)


def _questions(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = gen(seed)
    start = (2 * torch.rand(n, 3, generator=g, dtype=torch.float64) - 1) * torch.pi
    return start, start[:, None] + 0.7 * torch.randn(n, 4, 3, generator=g, dtype=torch.float64)


def _planted() -> Conditional:
    """A planar3 metric whose elbow cost and shoulder-elbow correlation follow the shoulder angle."""
    metric = Conditional(3, list(CONTINUOUS), "free", joints=[0])
    with torch.no_grad():
        metric.raw_costs.copy_(torch.tensor([0.3, -0.2, 0.0]))
        metric.raw_correlations.copy_(torch.tensor([0.2, 0.4, -0.3]))
        metric.log_scale.fill_(1.5)
        metric.coefficients[1] = torch.tensor([0.8, 0.0])
        metric.coefficients[3] = torch.tensor([0.0, 1.2])
    return metric.requires_grad_(False)


def test_a_start_dependent_group_beside_a_euclidean_one_is_recovered():
    planted = _planted()
    start, choices = _questions(60, seed=3)
    dependent = choice_probabilities(planted.matrix(start), start, choices, list(CONTINUOUS))
    euclidean = choice_probabilities(2.0 * torch.eye(3, dtype=torch.float64) / 3**0.5, start, choices, list(CONTINUOUS))
    groups = torch.tensor([True] * 6 + [False] * 6)  # True: answers by the planted M(q_s); exact-ish frequencies
    counts = 20.0 * torch.where(groups[:, None, None], dependent, euclidean)
    data = MixtureData(start, choices, counts, torch.ones(12, dtype=torch.float64), tuple(f"p{i}" for i in range(12)),
                       CONTINUOUS)  # fmt: skip
    with single_thread():
        fit = fit_mixture(data, ["conditional", "euclidean"], seed=0, restarts=1,
                          options={"joints": [0], "strength": 1e-3})  # fmt: skip
    assert torch.equal(fit.responsibilities[:, 0] > 0.5, groups)
    held_out = _questions(40, seed=4)[0]
    truth, fitted = planted.matrix(held_out), fit.components[0].start_metric.matrix(held_out)
    agreement = torch.stack([alignment(t, f[None])[0] for t, f in zip(truth, fitted)])
    assert float(agreement.min()) >= 0.95


def test_a_conditional_component_refuses_a_pin_and_a_strength_chosen_within_the_fit():
    with pytest.raises(MetricLearnError, match="cannot be pinned"):
        fit_mixture(MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness",
                                                     "contraction")),
                    [{"family": "conditional", "beta": 1.0}])  # fmt: skip
    with pytest.raises(MetricLearnError, match="strength='auto'"):
        fit_mixture(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"),
                    ["conditional"], options={"strength": "auto"})  # fmt: skip
