"""The simulated studies' d_optimal: chosen in stages, the first at the family prior, each later one at the fit of
the answers so far and from the information of the rows already asked; the mixture design's refits, timed apart."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from metriclearn.data import load_dataset
from metriclearn.design import Pool
from metriclearn.design.design_problem import DesignOptions
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation import active_study
from metriclearn.evaluation.active_study import Scenario, StudyShape, run_study
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.simulation.simulate import ParticipantVariation

REPO = Path(__file__).resolve().parents[1]
CONTROL = Scenario("control", beta=1.0, lapse=0.0, variation=ParticipantVariation(), mixture=False)


def _pool(planar3) -> Pool:
    questions = load_dataset(REPO / "datasets" / "planar3_sim").questions
    return Pool(planar3, questions[questions["task"] == "contraction"].head(6).reset_index(drop=True))


def test_d_optimal_stages_start_at_the_prior_then_at_the_fit_with_the_rows_asked(planar3, monkeypatch):
    pool, calls = _pool(planar3), []
    chosen = active_study.choose

    def recorded(pool, criterion, k, prior, options, asked=None):
        calls.append((criterion, k, prior, asked))
        return chosen(pool, criterion, k, prior, options=options, asked=asked)

    monkeypatch.setattr(active_study, "choose", recorded)
    planted = torch.diag(torch.tensor([1.0, 3.0, 1.0], dtype=torch.float64))
    trace = run_study(pool, planted, CONTROL, "d_optimal", StudyShape(3, 3, every=3, stage=2), "diagonal", seed=0)
    assert [(c, k) for c, k, _, _ in calls] == [("d_optimal", 2), ("d_optimal", 1)]
    assert calls[0][2] == "diagonal" and calls[0][3] is None  # the first stage at the family prior
    first = trace.rows[:6].tolist()
    assert first[:3] == [first[0]] * 3 and first[3:] == [first[3]] * 3  # everyone the same row each round
    asked = torch.zeros(6, dtype=torch.float64)
    asked[first[0]] += 1
    asked[first[3]] += 1
    assert torch.equal(calls[1][3], asked)  # the second stage knows both rows asked
    center = calls[1][2]["contraction"].center
    assert torch.linalg.matrix_norm(center) == pytest.approx(1.0) and not torch.allclose(
        center, torch.eye(3, dtype=torch.float64) / 3**0.5
    )  # the fit of the answers so far, not the prior's I / sqrt(d)
    assert trace.rows[6:].tolist() == [trace.rows[6]] * 3 and len(trace.rows) == 9


def test_a_stage_of_no_rounds_is_refused():
    with pytest.raises(MetricLearnError, match=r"stage=0 rounds; expected an integer >= 1"):
        StudyShape(3, 3, stage=0)


def test_the_mixture_design_refits_once_a_round_timed_apart_and_its_fit_is_the_checkpoints(planar3, monkeypatch):
    pool, refits = _pool(planar3), []
    refit = active_study.MixtureSequentialDesign.refit

    def recorded(design):
        refit(design)
        refits.append(design.fit.components[0].unit_matrix)

    monkeypatch.setattr(active_study.MixtureSequentialDesign, "refit", recorded)
    mixed = Scenario("recorded", 1.5, 0.05, ParticipantVariation(euclidean_share=0.5), mixture=True)
    planted = torch.diag(torch.tensor([1.0, 3.0, 1.0], dtype=torch.float64))
    shape = StudyShape(3, 2, options=DesignOptions(samples=16), component_gain=True)
    trace = run_study(pool, planted, mixed, "information_gain", shape, "diagonal", seed=0)
    assert len(trace.refit_seconds) == len(refits) == 2 and len(trace.selection_seconds) == 6  # a refit a round
    assert len(trace.selection_cpu_seconds) == 6 and bool((trace.selection_cpu_seconds > 0).all())
    expected = [float(alignment(planted, matrix[None])[0]) for matrix in refits]
    assert trace.alignment.tolist() == expected  # each checkpoint scores the round's refit, not a second fit
