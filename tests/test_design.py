"""metriclearn.design: the generator's filters hold, d_optimal's greedy step against a brute-force log det,
information gain against a Monte Carlo estimate, uninformative questions, and the malformed requests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy import integrate, stats

from metriclearn.data import load_dataset
from metriclearn.design import check_pool, choose, d_optimal, draw_pool, information_gain, select
from metriclearn.design.design_problem import DesignOptions, DesignProblem
from metriclearn.design.posterior import FixedSamples
from metriclearn.errors import MetricLearnError
from metriclearn.learning.fit_checks import free_basis
from metriclearn.model.choice_model import squared_distance
from metriclearn.questions.generator import admissible, fits_task, valid_pose

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pool(planar3):
    return draw_pool(planar3, n_contraction=5, n_expansion=5, seed=3)


@pytest.mark.parametrize("criterion", ["random", "d_optimal", "information_gain"])
def test_selected_questions_pass_the_generators_filters(pool, planar3, criterion):
    chosen = select(pool, criterion, 6, prior="full", seed=1)
    assert len(chosen) == 6 and chosen["question_id"].tolist() == list(range(6))
    columns = [c for c in chosen.columns if c != "question_id"]
    assert chosen[columns].apply(tuple, axis=1).isin(pool.questions[columns].apply(tuple, axis=1)).all()
    start = torch.tensor(chosen[[f"start_{j}" for j in planar3.joint_names]].to_numpy())
    target = torch.tensor(chosen[["target_x", "target_y"]].to_numpy())
    for row, task in enumerate(chosen["task"]):
        choices = torch.tensor(
            [[chosen[f"choice{c}_{j}"][row] for j in planar3.joint_names] for c in range(4)], dtype=torch.float64
        )
        assert bool(valid_pose(planar3, start[row])) and bool(fits_task(planar3, task, start[row], target[row]))
        assert bool(admissible(planar3, start[row], choices).all())
        assert torch.allclose(planar3.end_effector(choices), target[row].expand(4, 2), atol=1e-6)


def test_a_pool_that_fails_the_filters_is_refused(pool):
    edited = pool.questions.copy()
    edited.loc[2, "choice1_elbow"] += 0.3  # the choice no longer reaches the target
    tampered = type(pool)(pool.robot, edited, pool.scene, pool.seed)
    with pytest.raises(MetricLearnError, match=r"candidate pool row 2 \(question_id 2.*choices \[1\]"):
        check_pool(tampered)
    with pytest.raises(MetricLearnError, match="fails the generator's filters"):
        select(tampered, "random", 3)


def _problem(start, choices, center, samples=None, ridge=1e-2, asked=None) -> DesignProblem:
    n = start.shape[0]
    posterior = FixedSamples(center, center[None] if samples is None else samples)
    return DesignProblem(
        start,
        choices,
        ["contraction"] * n,
        [True, False, False],
        "full",
        DesignOptions(ridge=ridge),
        {"contraction": posterior},
        asked,
    )


def _fisher_by_autograd(center, start, choices, basis):
    """The Hessian of log-sum-exp(-d(x)) in the basis coordinates x: the choice model's Fisher information."""

    def lse(x):
        matrix = center + torch.einsum("a,aij->ij", x, basis)
        return torch.logsumexp(-squared_distance(start[None], choices, matrix, [True, False, False]), 0)

    return torch.autograd.functional.hessian(lse, torch.zeros(len(basis), dtype=torch.float64))


def test_d_optimal_greedy_steps_match_a_brute_force_log_det():
    g = torch.Generator().manual_seed(5)
    start, choices = (
        torch.randn(50, 3, generator=g, dtype=torch.float64),
        torch.randn(50, 4, 3, generator=g, dtype=torch.float64),
    )
    s = torch.randn(3, 3, generator=g, dtype=torch.float64)
    center = s @ s.T + torch.eye(3, dtype=torch.float64)
    center = center / torch.linalg.matrix_norm(center)
    basis = free_basis(center, "full")
    fisher = torch.stack([_fisher_by_autograd(center, start[i], choices[i], basis) for i in range(50)])
    asked = torch.zeros(50, dtype=torch.float64)
    asked[[4, 9, 20]] = torch.tensor([2.0, 1.0, 0.5], dtype=torch.float64)  # a pilot's questions, asked before
    for known in (None, asked):
        total, picks = 1e-2 * torch.eye(len(basis), dtype=torch.float64), []
        if known is not None:
            total = total + torch.einsum("n,nrs->rs", known, fisher)
        for _ in range(3):
            scores = torch.linalg.slogdet(total + fisher)[1]
            scores[picks] = -torch.inf
            picks.append(int(scores.argmax()))
            total = total + fisher[picks[-1]]
        assert d_optimal.choose(_problem(start, choices, center, asked=known), 3, torch.Generator()) == picks
    assert d_optimal.choose(_problem(start, choices, center, asked=asked), 3, torch.Generator()) != (
        d_optimal.choose(_problem(start, choices, center), 3, torch.Generator())
    )


def test_information_gain_matches_a_monte_carlo_estimate():
    """Two choices, a known posterior t ~ N(0.3, 0.5^2) over M(t) = diag(e^t, e^-t) / norm."""
    mean, sd = 0.3, 0.5
    start, choices = (
        torch.zeros(1, 2, dtype=torch.float64),
        torch.tensor([[[1.0, 0.0], [0.0, 1.2]]], dtype=torch.float64),
    )

    def p_first(t):  # P(answer 0 | t): softmax of -d, d0 = M00, d1 = 1.44 M11
        a, b = np.exp(t), np.exp(-t)
        norm = np.hypot(a, b)
        return 1 / (1 + np.exp(-(1.44 * b - a) / norm))

    quantiles = stats.norm.ppf((np.arange(20000) + 0.5) / 20000, mean, sd)
    t = torch.tensor(quantiles)
    samples = torch.diag_embed(torch.stack([t.exp(), (-t).exp()], -1))
    samples = samples / torch.linalg.matrix_norm(samples)[:, None, None]
    gain = information_gain.answer_information(samples, start, choices).item()

    rng = np.random.default_rng(0)
    draws = rng.normal(mean, sd, 2_000_000)
    p = p_first(draws)
    first = rng.random(draws.size) < p
    p_bar = p.mean()
    log_ratio = np.where(first, np.log(p) - np.log(p_bar), np.log1p(-p) - np.log1p(-p_bar))
    assert abs(gain - log_ratio.mean()) < 1e-3

    def entropy(q):
        return -(q * np.log(q) + (1 - q) * np.log1p(-q))

    density = stats.norm(mean, sd).pdf
    low, high = mean - 12 * sd, mean + 12 * sd
    marginal = integrate.quad(lambda x: p_first(x) * density(x), low, high, epsabs=1e-12)[0]
    conditional = integrate.quad(lambda x: entropy(p_first(x)) * density(x), low, high, epsabs=1e-12)[0]
    assert gain == pytest.approx(entropy(marginal) - conditional, abs=1e-6)


def test_questions_of_equal_distances_score_zero_and_come_last():
    """Two choices start +- v are at equal M-distances under every M: their answers teach nothing."""
    g = torch.Generator().manual_seed(2)
    start = torch.randn(8, 3, generator=g, dtype=torch.float64) * 0.3
    v = torch.randn(8, 1, 3, generator=g, dtype=torch.float64) * 0.5
    mirrored = torch.cat([start[:, None] + v, start[:, None] - v], 1)
    informative = start[:, None] + torch.randn(8, 2, 3, generator=g, dtype=torch.float64) * 0.5
    is_mirrored = torch.arange(8) % 2 == 0
    choices = torch.where(is_mirrored[:, None, None], mirrored, informative)
    raw = torch.randn(64, 3, 3, generator=g, dtype=torch.float64)
    samples = raw @ raw.mT + 0.1 * torch.eye(3, dtype=torch.float64)
    samples = samples / torch.linalg.matrix_norm(samples)[:, None, None]
    center = samples.mean(0) / torch.linalg.matrix_norm(samples.mean(0))
    problem = _problem(start, choices, center, samples)
    gains = information_gain.gains(problem, torch.Generator())
    assert gains[is_mirrored].abs().max() < 1e-12 and gains[~is_mirrored].min() > 1e-3
    for module in (information_gain, d_optimal):
        chosen = module.choose(problem, 8, torch.Generator())
        assert set(chosen[:4]) == set(torch.arange(8)[~is_mirrored].tolist()), module.__name__


def test_malformed_designs_raise_one_clear_error(pool):
    with pytest.raises(MetricLearnError, match=r"unknown design criterion 'volume'; expected one of \['d_optimal'"):
        select(pool, "volume", 3)
    with pytest.raises(MetricLearnError, match=r"k=11 questions asked of a pool of 10 candidates; expected k <= 10"):
        select(pool, "d_optimal", 11)
    with pytest.raises(
        MetricLearnError, match=r"pilot dataset .*jaco7_sim' is of robot 'jaco7', the pool of robot 'planar3'"
    ):
        choose(pool, "d_optimal", 3, prior=load_dataset(REPO / "datasets" / "jaco7_sim"))
    with pytest.raises(MetricLearnError, match=r"prior 'euclidean' has no parameters to vary"):
        choose(pool, "information_gain", 3, prior="euclidean")
    with pytest.raises(MetricLearnError, match=r"prior 'spherical' is not a metric family"):
        choose(pool, "d_optimal", 3, prior="spherical")
    with pytest.raises(
        MetricLearnError, match=r"asked of shape \(3,\); expected non-negative counts per pool row, \(10,\)"
    ):
        choose(pool, "d_optimal", 3, asked=torch.ones(3))
