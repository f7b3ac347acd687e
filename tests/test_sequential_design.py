"""The sequential design: the pool checked once, the warm-started estimate against a cold fit and against the
Laplace formula, the next question the best gain, and the active-study summary's censoring."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from metriclearn.design import draw_pool, sequential
from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.information_gain import answer_information
from metriclearn.design.laplace import laplace_posterior
from metriclearn.design.sequential import SequentialDesign
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.active_study import StudyTrace, answers_to_sustained_target, answers_to_target
from metriclearn.evaluation.active_summary import summarize
from metriclearn.learning.batched_objective import BatchedObjective


@pytest.fixture(scope="module")
def pool(planar3):
    return draw_pool(planar3, n_contraction=6, n_expansion=0, seed=5)


def _answered(pool) -> SequentialDesign:
    design = SequentialDesign(pool, "diagonal")
    for row, choice in [(0, 1), (1, 0), (2, 3), (3, 2), (0, 1), (4, 0)]:
        design.add(row, choice)
    return design


def test_the_pool_is_checked_once_not_per_question(pool, monkeypatch):
    calls = []
    monkeypatch.setattr(sequential, "check_pool", lambda p: calls.append(len(p)))
    design = SequentialDesign(pool, "diagonal", DesignOptions(samples=16))
    generator = torch.Generator().manual_seed(0)
    for _ in range(3):
        design.add(design.next_question("contraction", generator), 0)
        design.update()
    assert calls == [len(pool)] and design.version == 3


def test_warm_started_estimate_matches_a_cold_fit_and_the_laplace_formula(pool):
    design = _answered(pool)
    design.update()
    design.add(5, 0)
    updates = 1
    while not design.settled:  # each update goes on from where the last ended, at most 2 steps per update
        design.update()
        updates += 1
    settled = design.estimates["contraction"]
    design.update()
    assert design.estimates["contraction"] is settled and updates > 1  # settled: nothing to refit
    asked = torch.tensor([0, 1, 2, 3, 4, 5])
    sd = design.options.prior_sd
    cold = laplace_posterior(
        "diagonal", design.start[asked], design.choices[asked], design.counts[asked], design.continuous, prior_sd=sd
    )
    warm = design.estimates["contraction"]
    # the update stops at max |gradient| <= 1e-4, within 1e-4 sd^2 per direction of the MAP the cold fit reaches
    assert torch.allclose(warm.mean, cold.mean, atol=1e-4 * sd**2)
    counts = design.counts[asked]
    objective = BatchedObjective(
        "diagonal",
        3,
        design.start[asked],
        design.choices[asked],
        (counts / counts.sum(-1, keepdim=True))[None],
        counts.sum(-1)[None],
        design.continuous,
    )
    _, gradient, hessian = objective.derivatives(warm.mean[None], torch.arange(1))
    assert torch.allclose(gradient[0], -warm.mean / sd**2, atol=1e-4)  # the MAP, to the update rule: the pulls meet
    precision = hessian[0] + torch.eye(len(warm.mean), dtype=torch.float64) / sd**2
    assert torch.allclose(warm.factor @ warm.factor.T, torch.linalg.inv(precision), atol=1e-8)


def test_next_question_is_the_largest_gain_under_the_estimate(pool):
    design = _answered(pool)
    design.update()
    row = design.next_question("contraction", torch.Generator().manual_seed(7))
    samples = design.estimates["contraction"].draw(design.options.samples, torch.Generator().manual_seed(7))
    reference = answer_information(samples, design.start, design.choices, design.continuous)
    assert row == int(np.argmax(reference.numpy()))
    # excluding it (a participant who was already asked it) gives the next largest gain, under a published estimate
    published = design.estimates["contraction"]
    design.update()
    second = design.next_question("contraction", torch.Generator().manual_seed(7), exclude={row}, estimate=published)
    assert second == int(np.argsort(-reference.numpy(), kind="stable")[1])
    with pytest.raises(MetricLearnError, match="every pool row of task 'contraction' is excluded"):
        design.next_question("contraction", torch.Generator(), exclude=range(len(pool)))


def test_bad_answers_and_tasks_are_refused(pool):
    design = SequentialDesign(pool, "diagonal")
    with pytest.raises(MetricLearnError, match="choice in 0..3"):
        design.add(0, 4)
    with pytest.raises(MetricLearnError, match="'expansion' has no candidates"):
        design.next_question("expansion", torch.Generator())


def test_unreached_studies_are_censored_at_the_budget():
    trace = StudyTrace(np.array([10, 20, 30]), np.array([0.5, 0.96, 0.97]), np.array([]))
    assert answers_to_target(trace, 0.95) == 20.0 and np.isnan(answers_to_target(trace, 0.99))
    summary = summarize(np.array([20.0, np.nan]), np.array([0.9, 0.8]), budget=30)
    assert summary["answers_mean"] == 25.0 and summary["censored"] == 1
    assert summary["answers_low"] == 20.0 and summary["answers_high"] == 30.0


def test_a_sustained_crossing_is_the_first_checkpoint_from_which_the_fit_stays_at_the_target():
    answers = np.array([10, 20, 30, 40, 50])
    dipped = StudyTrace(answers, np.array([0.5, 0.96, 0.90, 0.97, 0.98]), np.array([]))
    assert answers_to_target(dipped, 0.95) == 20.0 and answers_to_sustained_target(dipped, 0.95) == 40.0
    always = StudyTrace(answers, np.full(5, 0.99), np.array([]))
    assert answers_to_sustained_target(always, 0.95) == 10.0
    fell = StudyTrace(answers, np.array([0.5, 0.96, 0.97, 0.98, 0.94]), np.array([]))
    assert answers_to_target(fell, 0.95) == 20.0 and np.isnan(answers_to_sustained_target(fell, 0.95))
