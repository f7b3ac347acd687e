"""Simulated participants: metrics, choice probabilities and answer frequencies (chi-square)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats
import torch

from metriclearn.data import load_dataset, write_dataset
from metriclearn.data.format import question_tensors
from metriclearn.data.simulated_groups import euclidean_minded
from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.questions.generator import generate
from metriclearn.simulation import ground_truth
from metriclearn.simulation.correlation import nearest_correlation
from metriclearn.simulation.expected_answers import expected_answer_probabilities
from metriclearn.simulation.simulate import ParticipantVariation, metric_from, participant_metrics, simulate_responses


@pytest.fixture(scope="module")
def questions(planar3):
    return generate(planar3, 3, 3, m=4, seed=4, progress=False)


CORRELATIONS = torch.tensor([[1.0, 0.5, 0.9], [0.5, 1.0, 0.4], [0.9, 0.4, 1.0]], dtype=torch.float64)


def test_metric_from_is_the_scaled_covariance_form():
    costs = torch.tensor([1.0, 4.0, 0.25], dtype=torch.float64)
    m = metric_from(costs, CORRELATIONS)
    reference = np.diag(np.sqrt(costs.numpy())) @ CORRELATIONS.numpy() @ np.diag(np.sqrt(costs.numpy()))
    np.testing.assert_allclose(m.numpy(), reference / np.linalg.norm(reference), atol=1e-15)
    assert torch.linalg.eigvalsh(m).min() > 0
    with pytest.raises(MetricLearnError, match="positive"):
        metric_from(torch.tensor([1.0, 0.0, 1.0]), CORRELATIONS)


def test_participant_metrics_without_variation_are_the_population(planar3):
    g = torch.Generator().manual_seed(0)
    costs = torch.tensor([1.0, 4.0, 0.5], dtype=torch.float64)
    metrics = participant_metrics(costs, CORRELATIONS, ParticipantVariation(), 5, g)
    torch.testing.assert_close(metrics, metric_from(costs, CORRELATIONS).expand(5, 3, 3), atol=1e-15, rtol=0)


def test_participant_metrics_vary_around_the_population():
    g = torch.Generator().manual_seed(1)
    costs = torch.tensor([1.0, 4.0, 0.5], dtype=torch.float64)
    n, sd, df = 4000, 0.3, 60
    metrics = participant_metrics(costs, CORRELATIONS, ParticipantVariation(sd, df), n, g)
    assert torch.linalg.eigvalsh(metrics).min() > 0
    torch.testing.assert_close(
        torch.linalg.matrix_norm(metrics), torch.ones(n, dtype=torch.float64), atol=1e-12, rtol=0
    )
    diag = metrics.diagonal(dim1=-2, dim2=-1)
    correlations = metrics / (diag[:, :, None] * diag[:, None, :]).sqrt()
    # Wishart around C: the mean correlation is C up to O(1/df) bias and sampling noise
    torch.testing.assert_close(correlations.mean(0), CORRELATIONS, atol=0.02, rtol=0)
    # cost ratios are log-normal: log(c0/c1) has mean log(1/4) and sd sqrt(2) * sd
    log_ratio = (diag[:, 0] / diag[:, 1]).log()
    assert abs(log_ratio.mean().item() - math.log(0.25)) < 0.03
    assert abs(log_ratio.std().item() - math.sqrt(2) * sd) < 0.02


@pytest.mark.parametrize("lapse", [0.0, 0.3, 1.0])
def test_answer_frequencies_match_the_softmax_probabilities(planar3, questions, lapse):
    population = (torch.tensor([1.0, 3.0, 0.5], dtype=torch.float64), CORRELATIONS)
    n = 3000
    sim = simulate_responses(
        planar3,
        questions,
        {"naturalness": {"contraction": population, "expansion": population}},
        n,
        beta=1.0,
        lapse=lapse,
        variation=ParticipantVariation(),
        seed=7,
    )
    _, starts, choices = question_tensors(questions, planar3.joint_names, 4, 2)
    probs = choice_probabilities(metric_from(*population), starts, choices, planar3.continuous, 1.0, lapse)
    counts = pd.crosstab(sim.responses.question_id, sim.responses.choice).reindex(columns=range(4), fill_value=0)
    p_values = [
        scipy.stats.chisquare(counts.loc[q].to_numpy(), n * probs[q].numpy()).pvalue for q in range(len(questions))
    ]
    # one p-value per question, seeded: a wrong distribution would give p ~ 0 with n = 3000
    assert min(p_values) > 1e-3, p_values


def test_responses_schema_and_coverage(planar3, questions):
    pops = ground_truth.populations("planar3")
    sim = simulate_responses(planar3, questions, pops, 5, 1.0, 0.05, ParticipantVariation(0.2, 30), seed=0)
    r = sim.responses
    assert list(r.columns) == ["participant_id", "question_id", "criterion", "choice"]
    assert len(r) == 5 * len(questions) * 4 and not r.duplicated(["participant_id", "question_id", "criterion"]).any()
    assert sim.participants == ("p01", "p02", "p03", "p04", "p05") and r.choice.between(0, 3).all()
    assert set(sim.metrics) == {(c, t) for c in ground_truth.CRITERIA for t in ("contraction", "expansion")}
    again = simulate_responses(planar3, questions, pops, 5, 1.0, 0.05, ParticipantVariation(0.2, 30), seed=0)
    pd.testing.assert_frame_equal(r, again.responses)


def test_ground_truth_correlations_are_valid_and_repairs_are_nearest():
    record = ground_truth.describe("planar3")
    for criterion, per_task in ground_truth.populations("planar3").items():
        for task, (_costs, correlations) in per_task.items():
            assert torch.linalg.eigvalsh(correlations).min() >= ground_truth.EIGENVALUE_FLOOR - 1e-9
            stated = torch.tensor(record[criterion][task]["stated_correlations"], dtype=torch.float64)
            if record[criterion][task]["repaired"]:
                assert torch.linalg.eigvalsh(stated).min() < ground_truth.EIGENVALUE_FLOOR
                torch.testing.assert_close(correlations, nearest_correlation(stated, ground_truth.EIGENVALUE_FLOOR))
            else:
                torch.testing.assert_close(correlations, stated, atol=0, rtol=0)
    # the paper's expansion similarity correlations are not positive definite; contraction's are
    assert record["similarity"]["expansion"]["repaired"] and not record["similarity"]["contraction"]["repaired"]
    jaco = ground_truth.populations("jaco7")["naturalness"]["expansion"]
    assert jaco[0].argmax().item() == 3 and torch.equal(jaco[1], torch.eye(7, dtype=torch.float64))


@pytest.mark.parametrize("share, n, expected", [(0.5, 10, 5), (0.3, 23, 7), (0.0, 8, 0), (1.0, 4, 4)])
def test_a_fixed_share_of_participants_judge_by_the_euclidean_metric(share, n, expected):
    costs = torch.tensor([1.0, 2.0, 0.5], dtype=torch.float64)
    metrics = participant_metrics(
        costs, CORRELATIONS, ParticipantVariation(0.2, 30, share), n, torch.Generator().manual_seed(1)
    )
    euclidean = torch.eye(3, dtype=torch.float64) / 3**0.5
    is_euclidean = [torch.allclose(m, euclidean, atol=1e-15, rtol=0) for m in metrics]
    assert sum(is_euclidean) == expected  # round(share * n), not a coin per person
    assert all(torch.linalg.matrix_norm(m) == pytest.approx(1.0) for m in metrics)
    with pytest.raises(MetricLearnError, match=r"euclidean_share=1.5; expected a probability in \[0, 1\]"):
        participant_metrics(costs, CORRELATIONS, ParticipantVariation(euclidean_share=1.5), n, torch.Generator())


def test_beta_and_variation_per_cell(planar3, questions):
    """A per-cell beta is that cell's: the per-cell run equals two single-cell runs with the same generator stream."""
    pops = {"closeness": ground_truth.populations("planar3")["closeness"]}
    beta = {"closeness": {"contraction": 4.0, "expansion": 0.25}}
    sim = simulate_responses(planar3, questions, pops, 400, beta, 0.0, ParticipantVariation(), seed=3)
    _, starts, choices = question_tensors(questions, planar3.joint_names, 4, 2)
    for task, b in beta["closeness"].items():
        rows = [i for i, t in enumerate(questions["task"]) if t == task]
        ids = questions["question_id"].iloc[rows].tolist()
        counts = (
            sim.responses[sim.responses.question_id.isin(ids)]
            .groupby(["question_id", "choice"])
            .size()
            .unstack(fill_value=0)
        )
        counts = counts.reindex(columns=range(4), fill_value=0).loc[ids].to_numpy()
        metric = metric_from(*pops["closeness"][task])
        probs = choice_probabilities(metric, starts[rows], choices[rows], planar3.continuous, b).numpy()
        other = choice_probabilities(metric, starts[rows], choices[rows], planar3.continuous, 4.25 - b).numpy()
        assert np.abs(counts / 400 - probs).max() < 0.1  # 4 standard errors of a frequency of 400 answers
        assert np.abs(counts / 400 - other).max() > 0.1  # the other cell's beta does not explain them
    with pytest.raises(MetricLearnError, match="beta has no value for criterion 'closeness', task 'expansion'"):
        simulate_responses(
            planar3, questions, pops, 5, {"closeness": {"contraction": 1.0}}, 0.0, ParticipantVariation()
        )


def test_the_simulation_records_who_judged_by_the_euclidean_metric(planar3, questions, tmp_path):
    """The recorded ids are the participants whose metric is I/sqrt(d), round(share * n) per cell; metadata.yaml keeps
    them and `euclidean_minded` reads them back."""
    pops = {c: ground_truth.populations("planar3")[c] for c in ("naturalness", "closeness")}
    shares = {
        "naturalness": {"contraction": 0.3, "expansion": 0.6},
        "closeness": {"contraction": 0.0, "expansion": 1.0},
    }
    variation = {c: {t: ParticipantVariation(0.2, 30, s) for t, s in per.items()} for c, per in shares.items()}
    sim = simulate_responses(planar3, questions, pops, 10, 1.0, 0.05, variation, seed=2)
    euclidean = torch.eye(3, dtype=torch.float64) / 3**0.5
    for (criterion, task), metrics in sim.metrics.items():
        judged = tuple(p for p, m in zip(sim.participants, metrics) if torch.equal(m, euclidean))
        assert sim.euclidean_minded[criterion, task] == judged and len(judged) == round(shares[criterion][task] * 10)
    metadata = {
        "robot": "planar3",
        "dof": 3,
        "m": 4,
        "criteria": list(pops),
        "joint_names": list(planar3.joint_names),
        "created": {"command": "pytest", "seed": 4, "date": "2024-01-01"},
        "simulated": True,
        "ground_truth": {"seed": 2, "euclidean_minded": sim.euclidean_minded_record()},
    }
    data = load_dataset(write_dataset(tmp_path / "ds", questions, sim.responses, metadata).path)
    for cell, ids in sim.euclidean_minded.items():
        assert euclidean_minded(data, *cell) == ids
    with pytest.raises(MetricLearnError, match="has no cell criterion 'similarity', task 'contraction'"):
        euclidean_minded(data, "similarity", "contraction")
    # a copy with the first five participants keeps the whole record; the reader gives those of its own participants
    first = sim.responses[sim.responses["participant_id"].isin(sim.participants[:5])]
    part = load_dataset(write_dataset(tmp_path / "part", questions, first, metadata).path)
    for cell, ids in sim.euclidean_minded.items():
        assert euclidean_minded(part, *cell) == tuple(p for p in ids if p in sim.participants[:5])
    assert any(len(euclidean_minded(part, *cell)) < len(ids) for cell, ids in sim.euclidean_minded.items())
    del metadata["ground_truth"]["euclidean_minded"]
    bare = write_dataset(tmp_path / "bare", questions, sim.responses, metadata)
    with pytest.raises(MetricLearnError, match=r"no ground_truth.euclidean_minded; .*regenerate it with .*'pytest'"):
        euclidean_minded(bare, "naturalness", "contraction")


def test_the_expected_answers_mix_the_groups_and_average_the_variation(planar3, questions):
    """Without variation: the two groups' choice probabilities mixed in the share, exactly; with it, the mean over
    independently drawn participants (another seed) to Monte Carlo precision."""
    costs, correlations = ground_truth.populations("planar3")["naturalness"]["contraction"]
    _, starts, choices = question_tensors(questions, planar3.joint_names, 4, 2)
    exact = expected_answer_probabilities(
        costs, correlations, starts, choices, planar3.continuous, 1.5, 0.05, ParticipantVariation(euclidean_share=0.6)
    )
    own = choice_probabilities(metric_from(costs, correlations), starts, choices, planar3.continuous, 1.5, 0.05)
    euclidean = choice_probabilities(
        torch.eye(3, dtype=torch.float64) / 3**0.5, starts, choices, planar3.continuous, 1.5, 0.05
    )
    torch.testing.assert_close(exact, 0.4 * own + 0.6 * euclidean, rtol=1e-12, atol=0)
    varied = ParticipantVariation(0.25, 50, 0.6)
    averaged = expected_answer_probabilities(
        costs, correlations, starts, choices, planar3.continuous, 1.5, 0.05, varied
    )
    people = participant_metrics(costs, correlations, varied, 20_000, torch.Generator().manual_seed(7))
    reference = choice_probabilities(people[:, None], starts, choices, planar3.continuous, 1.5, 0.05).mean(0)
    torch.testing.assert_close(averaged, reference, rtol=0, atol=0.01)  # ~5 standard errors of either mean
    assert (averaged - exact).abs().max() > 0.01  # the variation changes the answers
    torch.testing.assert_close(averaged.sum(-1), torch.ones(len(questions), dtype=torch.float64), rtol=0, atol=1e-12)
