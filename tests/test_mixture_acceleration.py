"""SQUAREM in the mixture's EM: the extrapolation of a linear iteration against its closed-form fixed point, and
accelerated EM with lapses reaching plain EM's maximum in fewer M-steps, its likelihood never falling."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study

from metriclearn.learning.mixture import parse_components
from metriclearn.learning.mixture.acceleration import extrapolate, trial_lengths
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization, free_groups
from metriclearn.learning.mixture.mixture_fit import pooled_starts, restart_parameters

from checks import gen


def test_the_extrapolation_of_a_linear_iteration_moves_towards_its_fixed_point():
    rates = torch.tensor([0.8, 0.8], dtype=torch.float64)  # one rate: the extrapolation is its fixed point
    fixed = torch.tensor([1.0, -2.0], dtype=torch.float64)
    states = [fixed + torch.tensor([3.0, 1.0], dtype=torch.float64)]
    for _ in range(2):
        states.append(fixed + rates * (states[-1] - fixed))  # theta -> fixed + diag(rates) (theta - fixed)
    lengths = trial_lengths(*states)
    assert len(lengths) > 1 and lengths[0] < lengths[1] < -1  # each backtracking step halves towards -1
    assert lengths[1] == pytest.approx((lengths[0] - 1) / 2, rel=1e-15)
    assert torch.allclose(extrapolate(*states, lengths[0]), fixed, rtol=0, atol=1e-12)
    assert torch.equal(extrapolate(*states, -1.0), states[2])  # alpha = -1 is theta_2
    # a coordinate that is not finite (a component's log weight at -inf) keeps theta_2's value
    gone = [torch.cat([s, torch.tensor([-torch.inf], dtype=torch.float64)]) for s in states]
    assert extrapolate(*gone, lengths[0])[-1] == -torch.inf
    assert trial_lengths(states[0], states[0], states[0]) == []  # nothing moves: nothing to extrapolate


def test_accelerated_em_with_lapses_reaches_plain_ems_maximum_in_fewer_m_steps():
    data = mixture_study(
        [(PLANTED_2D, 5), (euclidean_metric(2.0, 2), 5)], questions=8, m=3, seed=4, answers=3, lapse=0.15
    )
    components = parse_components(["full", "euclidean"], dof=2)
    groups = free_groups(components)
    start = restart_parameters(pooled_starts(data, groups), groups, 0, gen(0), 1.0)
    runs = {}
    for accelerate in (False, True):
        em = ExpectationMaximization(data, components, {f: p.clone() for f, p in start.items()}, lapse=True)
        em.run(max_iter=500, tolerance=1e-10, accelerate=accelerate)
        runs[accelerate] = em
    plain, fast = runs[False], runs[True]
    assert plain.converged and fast.converged
    assert fast.trace[-1] == pytest.approx(plain.trace[-1], rel=1e-10)
    assert torch.allclose(fast.lapses, plain.lapses, atol=1e-5)
    assert fast.iterations < plain.iterations
    assert len(fast.trace) > fast.iterations + 1  # extrapolations were taken: each adds an E-step, no M-step
    steps = np.diff(fast.trace)
    assert (steps >= 0).all()
