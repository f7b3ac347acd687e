"""The start-dependence comparison over study sizes: finite participants, folds, paired gains and the verdict."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import torch
from scipy import stats

from metriclearn import MetricLearnError
from metriclearn.analysis.finite_study import Growth, StudySize, finite_study, sample_counts, study_size
from metriclearn.analysis.size_verdict import correlation_intervals, no_worse, paired_gains, smallest_gain
from metriclearn.analysis.start_models import FittedConditional, folds_within_bands, heldout_scores
from metriclearn.analysis.study_sizes import SizeSettings
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence
from metriclearn.reports.study_size_report import verdict_lines, write_study_sizes

from checks import gen


def test_finite_answers_match_the_exact_probabilities_in_expectation():
    """Each choice's count is Binomial(N, p): its mean over many questions is N p, within 5 standard errors."""
    probs = torch.softmax(torch.randn(1, 4, generator=gen(0), dtype=torch.float64), -1).expand(2000, 4)
    counts = sample_counts(probs, 7, gen(1))
    assert torch.equal(counts.sum(-1), torch.full((2000,), 7.0))
    p = probs[0].numpy()
    se = np.sqrt(7 * p * (1 - p) / 2000)
    assert np.all(np.abs(counts.mean(0).numpy() - 7 * p) < 5 * se)
    assert torch.equal(counts, sample_counts(probs, 7, gen(1)))  # seeded
    with pytest.raises(MetricLearnError, match="participants=0"):
        sample_counts(probs, 0, gen(1))


def test_study_sizes_grow_the_paper_study_by_participants_or_questions():
    assert study_size(1, Growth.QUESTIONS) == StudySize(36, 20) == study_size(1, Growth.PARTICIPANTS)
    assert study_size(10, Growth.QUESTIONS) == StudySize(360, 20)
    assert study_size(10, Growth.PARTICIPANTS) == StudySize(36, 200)
    with pytest.raises(MetricLearnError, match="factor 0"):
        study_size(0, Growth.QUESTIONS)


def test_folds_are_stratified_by_band():
    band = torch.tensor([0] * 5 + [1] * 4 + [2] * 3)
    fold = folds_within_bands(band, 3)
    for b in range(3):
        assert sorted(fold[band == b].tolist()) == sorted((torch.arange(int((band == b).sum())) % 3).tolist())
    with pytest.raises(MetricLearnError, match="band 2 has 3 questions"):
        folds_within_bands(band, 4)


class _PooledFit:
    """A start-dependent fitter that fits the pooled constant metric and gives it for every start; it keeps its fits."""

    def __init__(self, continuous: list[bool]):
        self.continuous, self.matrices = continuous, []

    def __call__(self, start, choices, probs, weights) -> FittedConditional:
        fit = fit_batched(
            "diagonal", 7, start, choices, probs[None], weights[None], self.continuous, normalization="free"
        )
        self.matrices.append(fit.matrices[0])
        return FittedConditional(lambda q: fit.matrices[0].expand(len(q), 7, 7), bool(fit.converged[0]))


def test_a_conditional_that_is_the_pooled_fit_scores_as_the_constant():
    """Such a conditional is paired exactly with the constant metric, and the scores are the KL and log-likelihood
    written out from the held-out log-probabilities."""
    study = finite_study(StudySize(18, 6), seed=2)
    cont = study.continuous.tolist()
    pooled = _PooledFit(cont)
    heldout = heldout_scores(study, folds=2, family="diagonal", conditional=pooled)
    scores = heldout.scores.set_index("model")
    for column in ("kl", "loglik_per_answer"):
        assert scores.loc["conditional", column] == pytest.approx(scores.loc["constant", column], rel=1e-9)
    fold = folds_within_bands(study.band, 2)
    logp = torch.empty_like(study.exact)
    for f, m in enumerate(pooled.matrices):
        logp[fold == f] = choice_log_probabilities(m, study.start, study.choices, cont)[fold == f]
    assert scores.loc["constant", "kl"] == pytest.approx(float(kl_divergence(study.exact, logp).sum()), rel=1e-9)
    expected = float((study.counts * logp).sum() / (18 * 6))
    assert scores.loc["constant", "loglik_per_answer"] == pytest.approx(expected, rel=1e-9)
    curve = heldout.correlations[heldout.correlations["model"] == "conditional"]
    constant_corr = heldout.correlations.set_index("model").loc["constant", "corr"]
    assert np.allclose(curve["corr"], constant_corr) and curve["yaw"].min() == -math.pi


def _gains(lower: list[float], upper: list[float]) -> pd.DataFrame:
    return pd.DataFrame(
        {"factor": [1, 3, 10], "model": "conditional", "quantity": "kl", "mean": 0.0, "lower": lower, "upper": upper}
    )


def test_the_verdict_reads_the_paired_intervals():
    gains = _gains([-2.0, -0.1, 0.3], [1.0, 0.5, 0.9])
    assert smallest_gain(gains, "conditional", "kl") == 10 and no_worse(gains, "conditional", "kl", 1)
    assert smallest_gain(_gains([-2.0, 0.0, -0.3], [1.0, 0.5, 0.9]), "conditional", "kl") is None  # 0 is not above
    worse = _gains([-2.0, 0.1, 0.3], [-0.5, 0.5, 0.9])
    assert not no_worse(worse, "conditional", "kl", 1) and smallest_gain(worse, "conditional", "kl") == 3
    lines = verdict_lines(_gains([-2.0, -0.1, -0.3], [1.0, 0.5, 0.9]))
    assert lines[0].endswith(": none up to 10x") and lines[1].endswith("is no worse than constant")
    with pytest.raises(MetricLearnError, match="no paired gain of model 'mixture'"):
        smallest_gain(gains, "mixture", "kl")


def test_paired_gains_are_student_t_intervals_of_the_paired_differences():
    rng = np.random.default_rng(0)
    kl = rng.normal(10, 1, (4, 2))
    scores = pd.DataFrame(
        {
            "factor": 1,
            "draw": np.repeat(np.arange(4), 2),
            "model": ["constant", "per-band"] * 4,
            "kl": kl.ravel(),
            "loglik_per_answer": -kl.ravel() / 10,
        }
    )
    row = paired_gains(scores).set_index("quantity").loc["kl"]
    gain = kl[:, 0] - kl[:, 1]
    half = stats.t.ppf(0.975, 3) * gain.std(ddof=1) / 2
    assert row["mean"] == pytest.approx(gain.mean()) and row["upper"] - row["mean"] == pytest.approx(half)
    corr = pd.DataFrame(
        {"factor": 1, "draw": [0, 1], "model": "constant", "where": "all", "yaw": math.nan, "corr": [0.1, 0.3]}
    )
    interval = correlation_intervals(corr).iloc[0]
    assert interval["mean"] == pytest.approx(0.2) and math.isnan(interval["yaw"])


def test_the_folder_holds_the_tables_and_the_figure(tmp_path):
    settings = SizeSettings(factors=(1,), draws=2, family="diagonal")
    gains, lines = write_study_sizes(settings, tmp_path / "sizes", progress=False)
    written = {p.name for p in (tmp_path / "sizes").iterdir()}
    assert {"scores.csv", "gains.csv", "correlations.csv", "metrics.json", "yaw_correlation.png"} <= written
    record = json.loads((tmp_path / "sizes" / "metrics.json").read_text())
    assert record["settings"]["growth"] == "questions" and record["verdict"] == lines == []
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "sizes" / "gains.csv"), gains)
    assert set(gains["model"]) == {"per-band"}
