"""The KL objective against SciPy's relative entropy and softmax."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.special import rel_entr, softmax

from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics import Full
from metriclearn.model.objective import per_question_kl


def _batch(seed: int = 0, n: int = 7, m: int = 4, d: int = 3) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    start = (torch.rand(n, d, generator=g, dtype=torch.float64) * 2 - 1) * math.pi
    choices = start[:, None, :] + 1.5 * torch.randn(n, m, d, generator=g, dtype=torch.float64)
    counts = torch.randint(0, 6, (n, m), generator=g).double()
    counts[:, 0] += 1  # every question has an answer; some choices none (0 log 0)
    return {"start": start, "choices": choices, "probs": counts / counts.sum(-1, keepdim=True)}


def _reference(matrix: np.ndarray, batch: dict[str, torch.Tensor], continuous: np.ndarray) -> np.ndarray:
    diff = (batch["start"][:, None, :] - batch["choices"]).numpy()
    diff[..., continuous] = np.angle(np.exp(1j * diff[..., continuous]))
    sigma = softmax(-np.einsum("nmi,ij,nmj->nm", diff, matrix, diff), axis=-1)
    return rel_entr(batch["probs"].numpy(), sigma).sum(-1)


def test_kl_matches_scipy_for_a_metric_and_a_bare_matrix():
    batch = _batch()
    assert bool((batch["probs"] == 0).any())
    continuous = np.array([True, False, False])
    m = np.array([[1.0, 0.4, -0.3], [0.4, 2.0, 0.2], [-0.3, 0.2, 0.7]])
    metric = Full.from_matrix(torch.tensor(m), continuous=continuous.tolist(), normalization="free")
    expected = _reference(m, batch, continuous)
    np.testing.assert_allclose(per_question_kl(metric, batch).detach().numpy(), expected, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(
        per_question_kl(torch.tensor(m), batch, continuous=continuous).numpy(), expected, rtol=1e-11, atol=1e-13
    )


def test_kl_is_zero_when_the_answers_follow_the_model_and_positive_otherwise():
    batch = _batch(1)
    m = torch.eye(3, dtype=torch.float64)
    diff = batch["start"][:, None, :] - batch["choices"]
    batch["probs"] = torch.softmax(-(diff**2).sum(-1), dim=-1)
    assert per_question_kl(m, batch).abs().max().item() < 1e-14
    assert (per_question_kl(2 * m, batch) > 0).all()


def test_bad_batches_are_named():
    batch = _batch()
    with pytest.raises(MetricLearnError, match="missing \\['probs'\\]"):
        per_question_kl(torch.eye(3, dtype=torch.float64), {k: batch[k] for k in ("start", "choices")})
    with pytest.raises(MetricLearnError, match="for a 2-joint metric"):
        per_question_kl(torch.eye(2, dtype=torch.float64), batch)
    with pytest.raises(MetricLearnError, match="'probs' has shape \\(7, 3\\)"):
        per_question_kl(torch.eye(3, dtype=torch.float64), {**batch, "probs": batch["probs"][:, :3]})
