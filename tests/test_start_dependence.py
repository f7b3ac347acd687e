"""The start-dependence experiment: its questions, its participants and its tables."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from metriclearn import MetricLearnError, robots
from metriclearn.analysis.start_dependence import REGIONS, region_questions, start_dependence, visual_probabilities
from metriclearn.questions.generator import admissible
from metriclearn.reports.start_dependence_report import StartDependenceRun, write_start_dependence

from checks import gen


def test_region_questions_hold_the_band_and_the_filters(jaco7):
    joint, centre, half = REGIONS["yaw pi"]
    start, choices = region_questions(jaco7, REGIONS["yaw pi"], 6, 4, 0.6, gen(5))
    offset = robots.wrap_angle(start[:, joint] - centre).abs()
    assert bool((offset <= half + 1e-12).all())
    for s, c in zip(start, choices):
        assert bool(admissible(jaco7, s, s[None]).all()) and bool(admissible(jaco7, s, c).all())
        assert torch.equal(c[:, 6], s[6].expand(4)) and bool((c[:, :6] != s[:6]).all())  # all move but the hand


def test_visual_probabilities_are_the_softmax_of_link_point_displacements(planar3):
    """Against the planar arm's link points written out in NumPy."""

    def points(q):
        a1, a2 = q[..., 0], q[..., 0] + q[..., 1] - math.pi
        a3 = a2 + q[..., 2] - math.pi
        p = [np.zeros(q.shape[:-1] + (2,))]
        for length, angle in zip((1.0, 0.9, 0.5), (a1, a2, a3)):
            p.append(p[-1] + length * np.stack([np.cos(angle), np.sin(angle)], -1))
        return np.stack(p, -2)

    start, choices = planar3.sample(5, gen(1)), planar3.sample(20, gen(2)).reshape(5, 4, 3)
    moved = ((points(choices.numpy()) - points(start.numpy())[:, None]) ** 2).sum((-1, -2))
    expected = np.exp(-3.0 * moved) / np.exp(-3.0 * moved).sum(-1, keepdims=True)
    np.testing.assert_allclose(visual_probabilities(planar3, start, choices, 3.0).numpy(), expected, atol=1e-12)


def test_start_dependence_tables_are_complete_and_deterministic():
    first = start_dependence(questions=10, draws=2, seed=3, family="diagonal")
    again = start_dependence(questions=10, draws=2, seed=3, family="diagonal")
    assert first.heldout.equals(again.heldout)
    assert len(first.heldout) == 2 * 4 * 3  # draws x fits (3 bands + pooled) x evaluated bands
    assert set(first.heldout["fit"]) == set(REGIONS) | {"pooled"}
    assert (first.heldout["kl"] >= 0).all() and np.isfinite(first.heldout["kl"]).all()
    row = first.summary.iloc[0]
    # the lost KL is the pooled metric's held-out KL minus each band's own, summed over the bands
    lost = sum(row[f"kl_pooled[{r}]"] - row[f"kl_own[{r}]"] for r in REGIONS)
    assert row["kl_lost_pooled"] == pytest.approx(lost)
    for a in first.metrics[0].values():
        assert torch.linalg.eigvalsh(a).min() > 0
    with pytest.raises(MetricLearnError, match="questions >= 2"):
        start_dependence(questions=1)


def test_the_tables_and_figures_are_written_and_the_command_line_refuses_bad_settings(tmp_path):
    out = tmp_path / "sd"
    table = write_start_dependence(StartDependenceRun(questions=8, draws=2, family="diagonal"), out)
    assert {
        "heldout.csv",
        "summary.csv",
        "metrics.json",
        "start_dependence.png",
        "start_dependence.pdf",
        "start_dependence_metrics.png",
    } <= {p.name for p in out.iterdir()}
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary.columns) == ["quantity", "mean", "lower", "upper"] and summary.equals(table)
    assert (summary["lower"] <= summary["mean"]).all() and (summary["mean"] <= summary["upper"]).all()
    script = Path(__file__).resolve().parents[1] / "scripts" / "start_dependence.py"
    stop = subprocess.run(
        [sys.executable, str(script), "--out", str(out), "--questions", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert stop.returncode == 2 and "questions >= 2" in stop.stderr
