"""metriclearn.analysis (with its tables, `effect_tables`, and their command line scripts/metric_effects.py): the
measured effects of a metric, against constructed cases and independent computations."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from scipy import stats

import metriclearn
from metriclearn.analysis import (
    EffectSettings,
    draw_task,
    from_checkpoint,
    from_matrix,
    measure_effects,
    named_metric,
    quantity_names,
    summarize,
)
from metriclearn.analysis.draws import draw_pairs
from metriclearn.analysis.effect_tables import effect_settings, write_effect_tables
from metriclearn.analysis.effects import KEYS, draw_seeds
from metriclearn.analysis.measures import distinct_count, jumped, near_tie
from metriclearn.analysis.paper_claims import COLUMNS, judge_claims
from metriclearn.analysis.t_intervals import mean_interval, t_quantile
from metriclearn.constraints import EndEffectorPosition
from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import add_checksum
from metriclearn.model.metrics import Diagonal
from metriclearn.questions.generator import fits_task, valid_pose

REPO = Path(__file__).resolve().parents[1]

SMALL = EffectSettings(n_starts=12, n_targets=2, draws=2, seed=3)


def project(robot, name, starts, targets):
    return metriclearn.project(robot, named_metric(robot, name).matrix, starts, EndEffectorPosition(targets))


# -- families -------------------------------------------------------------------------------------------------------
def test_cost_and_correlation_families_put_their_value_on_the_named_joints(planar3, jaco7):
    cheap = named_metric(planar3, "cheap_elbow:10").matrix
    assert torch.allclose(cheap, torch.diag(torch.tensor([1.0, 0.1, 1.0], dtype=torch.float64)) / math.sqrt(2.01))
    expensive = named_metric(jaco7, "expensive_elbow:4").matrix.diagonal()
    assert torch.allclose(expensive / expensive.min(), torch.tensor([1, 1, 1, 4, 1, 1, 1], dtype=torch.float64))
    for name, sign in (("positive_shoulder_wrist:0.8", 1), ("negative_shoulder_wrist:0.8", -1)):
        m = named_metric(jaco7, name).matrix  # shoulder = joint_2 (index 1), wrist = joint_6 (index 5)
        assert m[1, 5] / (m[1, 1] * m[5, 5]).sqrt() == pytest.approx(sign * 0.8)
        off = m - torch.diag(m.diagonal())
        off[1, 5] = off[5, 1] = 0
        assert off.abs().max() == 0 and torch.linalg.matrix_norm(m) == pytest.approx(1)
    assert named_metric(planar3, "expensive_wrist").name == "expensive_wrist:10"  # the default factor


@pytest.mark.parametrize(
    "spec, words",
    [
        ("cheap_knee:10", "unknown family 'cheap_knee'"),
        ("cheap_elbow:0.5", "factor 0.5 is out of range"),
        ("cheap_elbow:ten", "factor 'ten' is not a number"),
        ("expensive_wrist:inf", "out of range"),
        ("positive_elbow_wrist:1", "strength 1 is out of range"),
        ("euclidean:2", "takes no value"),
    ],
)
def test_bad_metric_names_are_refused_quoting_them(planar3, spec, words):
    with pytest.raises(MetricLearnError, match=f"metric '{spec}'.*{words}"):
        named_metric(planar3, spec)


def test_given_matrices_must_be_spd_of_the_robots_size(planar3):
    assert from_matrix(planar3, 3 * torch.eye(3), "three").matrix.diagonal().tolist() == pytest.approx([3**-0.5] * 3)
    with pytest.raises(MetricLearnError, match=r"shape \(2, 2\)"):
        from_matrix(planar3, torch.eye(2), "small")
    with pytest.raises(MetricLearnError, match="not symmetric positive definite"):
        from_matrix(planar3, -torch.eye(3), "negative")


def write_checkpoint(folder: Path, dof: int, continuous: list[bool]) -> tuple[Path, torch.Tensor]:
    costs = torch.arange(1.0, dof + 1, dtype=torch.float64)
    trained = Diagonal.from_matrix(torch.diag(costs / costs.norm()), continuous)
    checkpoint = {
        "hyper_parameters": {
            "metric": "diagonal",
            "dof": dof,
            "continuous": continuous,
            "normalization": "frobenius",
            "metric_options": {},
        },
        "state_dict": {f"metric.{k}": v for k, v in trained.state_dict().items()},
    }
    add_checksum(checkpoint)
    path = folder / "metric.ckpt"
    torch.save(checkpoint, path)
    return path, trained.matrix().detach()


def test_a_checkpoint_gives_its_learned_metric_for_its_own_robot_only(planar3, jaco7, tmp_path):
    path, matrix = write_checkpoint(tmp_path, 3, [True, False, False])
    learned = from_checkpoint(planar3, path)
    assert learned.name == f"learned:{path}" and learned.family == "given"
    assert torch.allclose(learned.matrix, matrix / torch.linalg.matrix_norm(matrix))
    with pytest.raises(MetricLearnError, match="metric of 3 joints.*expected jaco7's 7 joints"):
        from_checkpoint(jaco7, path)


# -- draws ----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("task", ["contraction", "expansion"])
def test_draws_follow_the_question_generators_task_definition(planar3, task):
    draw = draw_task(planar3, task, 30, 3, 0.01, torch.Generator().manual_seed(1))
    assert set(planar3.task(draw.starts, draw.targets)) == {task}
    assert (valid_pose(planar3, draw.starts) & fits_task(planar3, task, draw.starts, draw.targets)).all()
    starts = draw.collapse_starts
    assert fits_task(planar3, task, starts, draw.collapse_targets[:, None].expand(-1, 30, -1)).all()
    assert (draw.perturbed - draw.starts).norm(dim=-1).tolist() == pytest.approx([0.01] * 30)
    assert torch.equal(draw.collapse_targets, draw.targets[:3])


# -- ill-conditioning -----------------------------------------------------------------------------------------------
def symmetric_contractions() -> tuple[torch.Tensor, torch.Tensor]:
    """Straight-elbow, straight-wrist starts with the target on the arm's line: the feasible set is symmetric under
    the reflection about that line, which fixes the start, so every minimum has a mirror twin of the same cost."""
    s0 = torch.linspace(-3.0, 3.0, 12, dtype=torch.float64)
    starts = torch.stack([s0, torch.full_like(s0, math.pi), torch.full_like(s0, math.pi)], -1)
    return starts, 1.5 * torch.stack([s0.cos(), s0.sin()], -1)


def test_near_ties_and_jumps_are_detected_where_the_reflection_makes_two_minima_tie(planar3):
    starts, targets = symmetric_contractions()
    assert set(planar3.task(starts, targets)) == {"contraction"}
    result = project(planar3, "expensive_shoulder:1000", starts, targets)
    assert near_tie(result, 0.05).all()
    # a tiny push of the elbow either way decides the branch: the solutions of the two pushes are far apart
    push = torch.tensor([0.0, 1e-3, 0.0], dtype=torch.float64)
    up, down = (project(planar3, "expensive_shoulder:1000", starts + s * push, targets).q for s in (1, -1))
    assert jumped(planar3, up, down, 0.1).all()
    assert (jumped(planar3, result.q, up, 0.1) | jumped(planar3, result.q, down, 0.1)).all()
    assert not jumped(planar3, up, up + 0.05, 0.1).any()


def test_no_ill_conditioning_for_euclidean_expansions(planar3):
    starts, targets = draw_pairs(planar3, "expansion", 200, torch.Generator().manual_seed(5))
    result = project(planar3, "euclidean", starts, targets)
    assert near_tie(result, 0.05).double().mean() < 0.05
    moved = torch.where(starts + 1e-3 > planar3.upper, starts - 1e-3, starts + 1e-3)  # a start the arm can hold
    perturbed = project(planar3, "euclidean", moved, targets)
    assert jumped(planar3, result.q, perturbed.q, 0.1).double().mean() < 0.02


# -- collapse -------------------------------------------------------------------------------------------------------
def test_cheap_wrist_and_expensive_elbow_collapse_where_an_expensive_wrist_keeps_starts_apart(planar3):
    target = torch.tensor([1.0, 0.3], dtype=torch.float64)
    wrist = torch.linspace(2.0, 3.1, 30, dtype=torch.float64)  # starts that differ in the wrist alone
    starts = torch.stack([torch.full_like(wrist, 0.3), torch.full_like(wrist, math.pi - 0.3), wrist], -1)
    assert set(planar3.task(starts, target.expand(30, -1))) == {"contraction"}
    counts = {
        name: distinct_count(planar3, project(planar3, name, starts, target).q, 1e-3)
        for name in ("cheap_wrist:1000", "expensive_elbow:1000", "expensive_wrist:1000", "euclidean")
    }
    assert counts["cheap_wrist:1000"] <= 2 and counts["expensive_elbow:1000"] <= 2
    assert counts["expensive_wrist:1000"] == 30 and counts["euclidean"] == 30


def test_distinct_count_against_a_direct_count(planar3):
    q = torch.tensor(
        [[0.0, 1.0, 2.0], [0.0005, 1.0, 2.0], [math.pi - 1e-4, 1.0, 2.0], [-math.pi + 1e-4, 1.0, 2.0], [0.0, 1.5, 2.0]],
        dtype=torch.float64,
    )
    assert distinct_count(planar3, q, 1e-3) == 3  # rows 0-1 within 5e-4, rows 2-3 across the shoulder's wrap
    assert distinct_count(planar3, q, 1e-5) == 5


# -- effects against independent computations -----------------------------------------------------------------------
def planar_points(q: np.ndarray, lengths=(1.0, 0.9, 0.5)) -> np.ndarray:
    """Elbow, wrist and hand points of the planar arm (relative elbow and wrist, pi = straight): (N, 3, 2)."""
    angles = np.cumsum(q - np.array([0.0, np.pi, np.pi]), axis=-1)
    steps = np.stack([np.cos(angles), np.sin(angles)], -1) * np.array(lengths)[:, None]
    return np.cumsum(steps, axis=-2)


def test_displacement_and_distances_match_an_independent_computation(planar3):
    per_draw = measure_effects(planar3, [named_metric(planar3, "cheap_shoulder:10")], SMALL, progress=False)
    generator = torch.Generator().manual_seed(draw_seeds(SMALL.seed, SMALL.draws)[0])
    draw = draw_task(planar3, "contraction", SMALL.n_starts, SMALL.n_targets, SMALL.perturbation, generator)
    starts = draw.starts.numpy()
    q = {
        name: project(planar3, name, draw.starts, draw.targets).q.numpy() for name in ("euclidean", "cheap_shoulder:10")
    }
    row = per_draw[
        (per_draw["draw"] == 0) & (per_draw["task"] == "contraction") & (per_draw["metric"] == "cheap_shoulder:10")
    ]
    row = row.iloc[0]
    difference = q["cheap_shoulder:10"] - starts
    difference[:, 0] = (difference[:, 0] + np.pi) % (2 * np.pi) - np.pi  # the shoulder is continuous
    for j, name in enumerate(planar3.joint_names):
        assert row[f"displacement_{name}"] == pytest.approx(np.abs(difference[:, j]).mean(), rel=1e-9)
    between = q["cheap_shoulder:10"] - q["euclidean"]
    between[:, 0] = (between[:, 0] + np.pi) % (2 * np.pi) - np.pi
    assert row["joint_distance_to_euclidean"] == pytest.approx(np.linalg.norm(between, axis=1).mean(), rel=1e-9)
    points = np.linalg.norm(planar_points(q["cheap_shoulder:10"]) - planar_points(q["euclidean"]), axis=-1)
    assert row["workspace_distance_to_euclidean"] == pytest.approx(points.mean(), rel=1e-9)
    flipped = (q["cheap_shoulder:10"][:, 1] < np.pi) != (starts[:, 1] < np.pi)
    assert row["branch_change_share"] == pytest.approx(flipped.mean())
    euclidean = per_draw[(per_draw["metric"] == "euclidean")]
    assert (euclidean["joint_distance_to_euclidean"] == 0).all() and (euclidean["feasible_share"] == 1).all()


def test_effects_are_deterministic_given_the_seed(planar3):
    metrics = [named_metric(planar3, "positive_elbow_wrist:0.9")]
    first, again = (measure_effects(planar3, metrics, SMALL, progress=False) for _ in range(2))
    pd.testing.assert_frame_equal(first, again)
    other = measure_effects(planar3, metrics, EffectSettings(n_starts=12, n_targets=2, draws=2, seed=4), progress=False)
    assert not np.allclose(other["displacement_elbow"], first["displacement_elbow"])


def test_summary_means_and_t_intervals_over_draws(planar3):
    per_draw = measure_effects(planar3, [], EffectSettings(n_starts=8, n_targets=1, draws=3), progress=False)
    table = summarize(per_draw)
    values = per_draw[per_draw["task"] == "expansion"]["euclidean_displacement_elbow"].to_numpy()
    row = table[table["task"] == "expansion"].iloc[0]
    low, high = stats.t.interval(0.95, 2, loc=values.mean(), scale=stats.sem(values))
    assert (
        row["euclidean_displacement_elbow"],
        row["euclidean_displacement_elbow_lo"],
        row["euclidean_displacement_elbow_hi"],
    ) == pytest.approx((values.mean(), low, high), rel=1e-9)


@pytest.mark.parametrize("df", [1, 2, 3, 4, 7, 10, 31])
def test_t_quantile_matches_scipy(df):
    assert t_quantile(0.975, df) == pytest.approx(stats.t.ppf(0.975, df), rel=1e-10)
    assert t_quantile(0.9, df) == pytest.approx(stats.t.ppf(0.9, df), rel=1e-10)


def test_bad_settings_are_refused():
    with pytest.raises(MetricLearnError, match="draws=1"):
        EffectSettings(draws=1).check()
    with pytest.raises(MetricLearnError, match="n_targets=3"):
        EffectSettings(n_starts=2, n_targets=3).check()
    with pytest.raises(MetricLearnError, match="jump_threshold=0"):
        EffectSettings(jump_threshold=0).check()
    with pytest.raises(MetricLearnError, match="at least 2 draws"):
        mean_interval([1.0])


# -- claims ---------------------------------------------------------------------------------------------------------
def synthetic(rows: list[tuple[str, str, str, float, float, float]]) -> pd.DataFrame:
    """A per-draw table: (metric, family, task, distance, near-tie share, distinct per start) over 3 draws, jittered."""
    out = []
    for metric, family, task, distance, tie, distinct in rows:
        for draw, jitter in enumerate((-0.01, 0.0, 0.01)):
            out.append(
                {
                    "robot": "planar3",
                    "metric": metric,
                    "family": family,
                    "task": task,
                    "draw": draw,
                    "joint_distance_to_euclidean": distance + jitter if distance else 0.0,
                    "near_tie_share": tie + jitter,
                    "jump_share": 0.0,
                    "distinct_per_start": distinct + jitter,
                }
            )
    return pd.DataFrame(out)


def test_claim_verdicts_follow_their_rules():
    table = synthetic(
        [
            ("euclidean", "euclidean", "contraction", 0, 0.02, 0.9),
            ("euclidean", "euclidean", "expansion", 0, 0.02, 0.9),
            ("expensive_shoulder:10", "expensive_shoulder", "contraction", 1.0, 0.30, 0.9),
            ("expensive_shoulder:10", "expensive_shoulder", "expansion", 0.1, 0.02, 0.9),
            ("cheap_wrist:10", "cheap_wrist", "contraction", 1.0, 0.02, 0.2),
            ("cheap_wrist:10", "cheap_wrist", "expansion", 0.8, 0.02, 0.85),
        ]
    )
    verdicts = judge_claims(table).set_index("claim")["verdict"]
    assert list(judge_claims(table).columns) == list(COLUMNS)
    # expensive shoulder: expansion 0.1 of contraction; cheap wrist: 0.8, more than BARELY
    assert verdicts["expansion_barely_depends_on_metric"] == (
        "partly: 1 of 2 cases hold, 1 more in direction only (not: cheap_wrist:10)"
    )
    assert verdicts["expensive_shoulder_ill_conditions_contraction"] == "holds"
    # cheap wrist: 0.2 of Euclidean's distinct solutions on contraction; on expansion fewer, but 0.94 of them
    assert verdicts["cheap_wrist_and_expensive_elbow_collapse"] == (
        "partly: 1 of 2 cases hold, 1 more in direction only (not: cheap_wrist:10 expansion)"
    )
    assert verdicts["expensive_wrist_keeps_starts_apart"] == "not measured (needs expensive_wrist)"
    both = table.copy()
    both.loc[(both["metric"] == "expensive_shoulder:10") & (both["task"] == "expansion"), "near_tie_share"] += 0.3
    assert judge_claims(both).set_index("claim")["verdict"]["expensive_shoulder_ill_conditions_contraction"] == (
        "partly: 1 of 2 cases hold (not: expensive_shoulder:10 expansion)"
    )
    wrist = synthetic(
        [("expensive_wrist:10", "expensive_wrist", task, 1.0, 0.02, 0.2) for task in ("contraction", "expansion")]
    )
    assert judge_claims(pd.concat([table, wrist])).set_index("claim")["verdict"][
        "expensive_wrist_keeps_starts_apart"
    ] == ("does not hold")


# -- the tables written to a folder (effect_tables) and their command line -------------------------------------------
def test_the_tables_are_written_end_to_end(planar3, tmp_path):
    checkpoint, _ = write_checkpoint(tmp_path, 3, [True, False, False])
    out = tmp_path / "out"
    write_effect_tables(
        "planar3",
        effect_settings("planar3", starts=10, targets=2, draws=2, seed=1),
        out,
        ["cheap_wrist", "expensive_shoulder:50"],
        [checkpoint],
        progress=False,
    )
    table = pd.read_csv(out / "effects.csv")
    quantities = quantity_names(planar3)
    assert list(table.columns) == [*KEYS, "draws"] + [f"{q}{s}" for q in quantities for s in ("", "_lo", "_hi")]
    assert (
        table["metric"].tolist()
        == ["euclidean", "cheap_wrist:10", "expensive_shoulder:50", f"learned:{checkpoint}"] * 2
    )
    assert not table.isna().any().any() and (table["draws"] == 2).all()
    assert (table[[f"{q}_lo" for q in quantities]].to_numpy() <= table[quantities].to_numpy() + 1e-12).all()
    assert list(pd.read_csv(out / "claims.csv").columns) == list(COLUMNS)
    assert len(pd.read_csv(out / "effects_draws.csv")) == 16
    record = json.loads((out / "effects.json").read_text())
    assert record["settings"]["draw_seeds"] == draw_seeds(1, 2) and record["settings"]["n_starts"] == 10
    assert np.allclose(record["metrics"]["cheap_wrist:10"]["matrix"], named_metric(planar3, "cheap_wrist").matrix)
    assert record["settings"]["tie_tolerance"] == 0.05 and record["joint_roles"] == {
        "shoulder": 0,
        "elbow": 1,
        "wrist": 2,
    }


@pytest.mark.parametrize(
    "arguments, words",
    [
        ({"metrics": ["cheap_knee"]}, "unknown family 'cheap_knee'"),
        ({"metrics": ["cheap_wrist:0"]}, "factor 0 is out"),
        ({"checkpoints": ["missing.ckpt"]}, "'missing.ckpt' does not exist"),
        ({"draws": 1}, "draws=1"),
    ],
)
def test_bad_input_is_refused_with_one_error_before_anything_is_written(tmp_path, arguments, words):
    settings = effect_settings("planar3", draws=arguments.get("draws"))
    given = {key: value for key, value in arguments.items() if key != "draws"}
    with pytest.raises(MetricLearnError, match=words):
        write_effect_tables("planar3", settings, tmp_path, progress=False, **given)
    assert not (tmp_path / "effects.csv").exists()


def test_script_reports_a_checkpoint_for_another_robot_on_one_line_with_exit_code_2(tmp_path):
    checkpoint, _ = write_checkpoint(tmp_path, 3, [True, False, False])
    result = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "metric_effects.py"),
            "--robot",
            "jaco7",
            "--checkpoint",
            str(checkpoint),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "expected jaco7's 7 joints" in result.stderr
