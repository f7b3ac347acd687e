"""Nearest correlation matrix: Higham's published example and a cvxpy reference."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.simulation.correlation import check_correlation, nearest_correlation


def cvxpy_nearest(a: np.ndarray, floor: float) -> np.ndarray:
    """min ||X - A||_F s.t. diag(X) = 1, X - floor I PSD (an independent conic solver)."""
    x = cp.Variable(a.shape, symmetric=True)
    problem = cp.Problem(cp.Minimize(cp.norm(x - a, "fro")), [cp.diag(x) == 1, x - floor * np.eye(len(a)) >> 0])
    problem.solve(solver=cp.CLARABEL)
    return x.value


def test_higham_published_example():
    # Higham (2002), "Computing the nearest correlation matrix", Section 4.
    a = torch.tensor([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]], dtype=torch.float64)
    expected = torch.tensor([[1.0, 0.7607, 0.1573], [0.7607, 1.0, 0.7607], [0.1573, 0.7607, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(nearest_correlation(a), expected, atol=5e-5, rtol=0)


@pytest.mark.parametrize("floor", [0.0, 0.01, 0.1])
def test_matches_cvxpy_with_eigenvalue_floor(floor):
    g = torch.Generator().manual_seed(0)
    b = torch.rand(8, 8, generator=g, dtype=torch.float64) * 1.9 - 0.95
    a = (b + b.T) / 2
    a.fill_diagonal_(1.0)
    assert torch.linalg.eigvalsh(a).min() < 0  # a genuinely invalid input
    ours = nearest_correlation(a, floor)
    reference = torch.from_numpy(cvxpy_nearest(a.numpy(), floor))
    torch.testing.assert_close(ours, reference, atol=2e-5, rtol=0)
    assert torch.linalg.eigvalsh(ours).min() >= floor - 1e-9
    torch.testing.assert_close(ours.diagonal(), torch.ones(8, dtype=torch.float64), atol=1e-14, rtol=0)


def test_paper_similarity_correlations_are_repaired_like_cvxpy():
    stated = torch.tensor([[1.0, 0.97, 0.4], [0.97, 1.0, 0.0], [0.4, 0.0, 1.0]], dtype=torch.float64)
    ours = nearest_correlation(stated, 5e-3)
    torch.testing.assert_close(ours, torch.from_numpy(cvxpy_nearest(stated.numpy(), 5e-3)), atol=2e-5, rtol=0)


def test_valid_matrix_is_returned_unchanged():
    c = torch.tensor([[1.0, 0.3, -0.25], [0.3, 1.0, 0.3], [-0.25, 0.3, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(nearest_correlation(c, 0.01), c, atol=1e-12, rtol=0)


def test_check_correlation_names_the_smallest_eigenvalue():
    with pytest.raises(MetricLearnError, match=r"smallest eigenvalue -0\.049.*nearest_correlation"):
        check_correlation(torch.tensor([[1.0, 0.97, 0.4], [0.97, 1.0, 0.0], [0.4, 0.0, 1.0]], dtype=torch.float64))
    with pytest.raises(MetricLearnError, match="unit diagonal"):
        check_correlation(torch.tensor([[2.0, 0.0], [0.0, 1.0]], dtype=torch.float64))
