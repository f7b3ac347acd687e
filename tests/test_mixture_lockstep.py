"""Restarts in lockstep (`run_together`: their M-steps one batched fit) against the same restarts run one after another."""

from __future__ import annotations

import pytest
import torch
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study

from metriclearn.errors import MetricLearnError
from metriclearn.learning.mixture import parse_components
from metriclearn.learning.mixture.expectation_maximization import (
    ExpectationMaximization,
    free_groups,
    maximize_together,
    run_together,
)
from metriclearn.learning.mixture.mixture_fit import pooled_starts, restart_parameters

from checks import gen


def _restarts(data, components, lapse: bool, count: int = 2) -> list[ExpectationMaximization]:
    groups = free_groups(components)
    starts, generator = pooled_starts(data, groups), gen(0)
    return [
        ExpectationMaximization(data, components, restart_parameters(starts, groups, r, generator, 1.0), lapse=lapse)
        for r in range(count)
    ]


def test_restarts_in_lockstep_end_where_each_ends_alone():
    lapse = True  # with lapses: each restart's own lapse M-step and SQUAREM extrapolations too
    data = mixture_study(
        [(PLANTED_2D, 4), (euclidean_metric(2.0, 2), 4)], questions=6, m=3, seed=1, answers=3, lapse=0.15
    )
    components = parse_components(["diagonal", "euclidean"], dof=2)
    alone, together = _restarts(data, components, lapse), _restarts(data, components, lapse)
    for em in alone:
        em.run(max_iter=200, tolerance=1e-7)
    run_together(together, max_iter=200, tolerance=1e-7)
    for one, joint in zip(alone, together):
        # the same maximum: the batch's arithmetic differs from one problem's in the last bits only
        assert joint.converged and one.converged
        assert joint.trace[-1] == pytest.approx(one.trace[-1], rel=1e-8)
        assert torch.allclose(joint.responsibilities, one.responsibilities, rtol=0, atol=1e-6)
        assert torch.allclose(joint.lapses, one.lapses, rtol=0, atol=1e-6)
        assert torch.allclose(joint.log_weights.exp(), one.log_weights.exp(), rtol=0, atol=1e-6)
    assert len({em.iterations for em in together}) > 1  # the restarts stop at different M-steps


def test_runs_of_different_specifications_are_not_fitted_together():
    data = mixture_study([(PLANTED_2D, 3), (euclidean_metric(2.0, 2), 3)], questions=6, m=3, seed=1, answers=2)
    first = _restarts(data, parse_components(["full", "euclidean"], dof=2), False, 1)
    second = _restarts(data, parse_components(["full", "full"], dof=2), False, 1)
    with pytest.raises(MetricLearnError, match="share one MixtureData"):
        maximize_together(first + second)
