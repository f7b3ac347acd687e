"""The per-answer log-likelihood against a direct computation, for the paper's and the free-scale model."""

from __future__ import annotations

import math

import pytest
import torch

from metriclearn import MetricLearnError
from metriclearn.model import build_metric
from metriclearn.model.likelihood import answer_log_likelihood, log_likelihood_per_answer

from checks import gen, random_metrics


def _direct(counts, M, start, choices, continuous) -> float:
    """sum_ij c_ij log sigma_ij with every distance, wrap and softmax written out in Python floats."""
    total = 0.0
    n, m, d = choices.shape
    for i in range(n):
        distances = []
        for j in range(m):
            z = [float(start[i, a] - choices[i, j, a]) for a in range(d)]
            z = [math.atan2(math.sin(v), math.cos(v)) if continuous[a] else v for a, v in enumerate(z)]
            distances.append(sum(z[a] * float(M[a, b]) * z[b] for a in range(d) for b in range(d)))
        norm = math.log(sum(math.exp(-x) for x in distances))
        total += sum(float(counts[i, j]) * (-distances[j] - norm) for j in range(m))
    return total


@pytest.mark.parametrize("normalization", ["frobenius", "free"])
def test_log_likelihood_matches_a_direct_computation(normalization):
    g = gen(5)
    start = 4 * torch.rand(6, 3, generator=g, dtype=torch.float64) - 2
    choices = 4 * torch.rand(6, 4, 3, generator=g, dtype=torch.float64) - 2
    counts = torch.randint(0, 5, (2, 6, 4), generator=g).double()
    continuous = [True, False, False]
    metric = build_metric("full", 3, continuous, normalization)
    with torch.no_grad():
        for parameter in metric.parameters():
            parameter.copy_(torch.randn(parameter.shape, generator=g, dtype=torch.float64))
    matrices = torch.stack([metric.matrix().detach(), random_metrics(1, 3, seed=2)[0]])
    got = answer_log_likelihood(counts[:, None], matrices, start, choices, continuous)  # (2 participants, 2 metrics)
    for p in range(2):
        for k in range(2):
            expected = _direct(counts[p], matrices[k], start, choices, continuous)
            assert abs(got[p, k].item() - expected) <= 1e-12 * abs(expected)
            per_answer = log_likelihood_per_answer(counts[p], matrices[k], start, choices, continuous)
            assert abs(per_answer.item() - expected / counts[p].sum().item()) <= 1e-12 * abs(expected)


def test_counts_without_answers_or_of_the_wrong_shape_are_refused():
    start, choices = torch.zeros(2, 2, dtype=torch.float64), torch.ones(2, 3, 2, dtype=torch.float64)
    M = torch.eye(2, dtype=torch.float64)
    with pytest.raises(MetricLearnError, match="no answer"):
        log_likelihood_per_answer(torch.zeros(2, 3), M, start, choices)
    with pytest.raises(MetricLearnError, match=r"expected counts \(\.\.\., n, m\) = \(\.\.\., 2, 3\)"):
        answer_log_likelihood(torch.ones(2, 4), M, start, choices)
