"""Recovery and power: a planted metric is recovered from many simulated participants, and less so from few.

The shipped planar3 contraction questions (18) are the pool unless a test needs the generator;
planar3's population metrics come from `metriclearn.simulation.ground_truth`.
"""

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

from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.directions import constrained_directions
from metriclearn.evaluation.power_study import CellWriter, PowerOptions, read_matrix
from metriclearn.evaluation.recovery import planted_claims, recovery_table
from metriclearn.evaluation.recovery_scores import alignment, participants_needed, scaled_error
from metriclearn.plots import recovery_figure, save_png
from metriclearn.reports.power_report import write_power_study
from metriclearn.simulation.ground_truth import populations
from metriclearn.simulation.simulate import metric_from

REPO = Path(__file__).resolve().parents[1]

DIAGONAL = torch.diag(torch.tensor([1.0, 2.0, 1.0], dtype=torch.float64))
TRUTH = metric_from(*populations("planar3")["naturalness"]["contraction"])  # correlations 0.99 and 0.5
PAPER_MODEL = {"lapse": 0.0, "cost_log_sd": 0.0}  # everyone answers by the planted metric, no lapses


@pytest.fixture(scope="module")
def pool() -> tuple[torch.Tensor, torch.Tensor]:
    data = load_dataset(REPO / "datasets" / "planar3_sim")
    _, start, choices = data.tensors()
    rows = torch.tensor([i for i, task in enumerate(data.questions["task"]) if task == "contraction"])
    return start[rows], choices[rows]


def test_alignment_and_scaled_error_are_scale_free_and_related():
    fitted = torch.stack([DIAGONAL * 7, torch.eye(3, dtype=torch.float64)])
    a, e = alignment(DIAGONAL, fitted), scaled_error(DIAGONAL, fitted)
    assert a[0].item() == pytest.approx(1.0, abs=1e-15) and e[0].item() == pytest.approx(0.0, abs=1e-7)
    assert a[1].item() == pytest.approx(4 / math.sqrt(6) / math.sqrt(3), abs=1e-15)
    torch.testing.assert_close(
        e, (2 - 2 * a).clamp(min=0).sqrt(), atol=1e-7, rtol=0
    )  # unit matrices: |a-b|^2 = 2 - 2<a,b>


def test_many_participants_recover_a_planted_diagonal_metric_with_the_shipped_lapses(pool):
    table = recovery_table(
        "planar3", DIAGONAL, ["diagonal"], [2000], [18], replicates=3, seed=0, pool=pool, criterion="naturalness"
    )
    row = table.iloc[0]
    assert row["alignment_low"] > 0.99 and row["converged"] == 1.0 and row["claim:cost[elbow] is largest"] == 1.0


def test_many_participants_recover_the_full_ground_truth_under_the_papers_model(pool):
    table = recovery_table(
        "planar3",
        TRUTH,
        ["full"],
        [2000],
        [18],
        replicates=3,
        seed=0,
        pool=pool,
        criterion="naturalness",
        correlation_df=50,
        **PAPER_MODEL,
    )
    assert table.iloc[0]["alignment_low"] > 0.99


def test_lapses_the_fit_does_not_model_cap_the_full_truths_recovery(pool):
    # 5% uniformly random answers flatten the frequencies; with ||M||_F = 1 and beta = 1 the fit can only
    # flatten its own by bending M, so even 2000 participants stop short of 0.99 (docs/evaluation.md)
    table = recovery_table(
        "planar3", TRUTH, ["full"], [2000], [18], replicates=3, seed=0, pool=pool, lapse=0.05, cost_log_sd=0.0
    )
    assert 0.97 < table.iloc[0]["alignment_mean"] < 0.99


def test_more_participants_align_better_on_average(pool):
    table = recovery_table(
        "planar3", DIAGONAL, ["diagonal"], [5, 40, 400], [18], replicates=8, seed=0, pool=pool, **PAPER_MODEL
    )
    shortfall = 1 - table["alignment_mean"].to_numpy()
    assert shortfall[0] > shortfall[1] > 2 * shortfall[2]  # about 10x per 10x participants over seeds 0-7


def test_one_four_choice_question_constrains_three_directions(pool, planar3, jaco7):
    start, choices = pool
    continuous = planar3.continuous
    assert constrained_directions(start[:1], choices[:1], "full", continuous) == (3, 6)
    assert constrained_directions(start[:1], choices[:1], "diagonal", continuous) == (3, 3)
    assert constrained_directions(start[:1], choices[:1], "euclidean", continuous) == (1, 1)
    assert constrained_directions(start, choices, "full", continuous) == (6, 6)
    q = jaco7.sample(5, torch.Generator().manual_seed(0))
    assert constrained_directions(q[:1], q[None, 1:], "full", jaco7.continuous) == (3, 28)
    table = recovery_table("planar3", DIAGONAL, ["full"], [10], [1], replicates=2, seed=0, pool=pool)
    assert (table.iloc[0]["directions"], table.iloc[0]["entries"]) == (3, 6)


def test_directions_use_wrapped_differences_of_continuous_joints(jaco7):
    q = jaco7.sample(4, torch.Generator().manual_seed(1))
    choices = torch.stack([q[1], q[2], q[1] + 2 * math.pi * jaco7.continuous.to(torch.float64), q[3]])[None]
    # the third choice is the first turned by a full circle in every continuous joint: the same question row
    assert constrained_directions(q[:1], choices, "full", jaco7.continuous) == (2, 28)
    assert constrained_directions(q[:1], choices, "full", None)[0] == 3


def test_the_papers_claims_true_of_the_planted_metric_are_recovered(pool):
    kept = planted_claims(TRUTH, "planar3", "contraction", "naturalness", ["cost[elbow] > cost[wrist]"])
    assert "kl_gap_heldout > 0" not in kept and len(kept) == 7  # six of the paper's about M, one given
    table = recovery_table(
        "planar3",
        TRUTH,
        ["full", "diagonal"],
        [1000],
        [18],
        replicates=2,
        seed=0,
        pool=pool,
        task="contraction",
        criterion="naturalness",
        claims=["cost[elbow] > cost[wrist]"],
    )
    full, diagonal = table.set_index("family").loc["full"], table.set_index("family").loc["diagonal"]
    assert all(full[f"claim:{c}"] == 1.0 for c in kept)
    assert diagonal["claim:cost[elbow] is largest"] == 1.0 and diagonal["claim:corr[shoulder,elbow] > 0"] == 0.0
    # a diagonal truth has none of the correlation claims, so none is asked of its fits
    assert planted_claims(DIAGONAL, "planar3", "contraction", "naturalness") == ["cost[elbow] is largest"]


def test_the_table_is_deterministic_given_a_seed():
    kwargs = dict(
        families=["full", "diagonal"], participants=[20, 40], questions=[4, 6], replicates=2, criterion="naturalness"
    )
    first = recovery_table("planar3", TRUTH, seed=4, **kwargs)  # questions from queries.generate, seed 4
    pd.testing.assert_frame_equal(first, recovery_table("planar3", TRUTH, seed=4, **kwargs), check_exact=True)
    assert not first["alignment_mean"].equals(recovery_table("planar3", TRUTH, seed=5, **kwargs)["alignment_mean"])
    assert list(first[["participants", "questions", "family"]].itertuples(index=False, name=None)) == [
        (n, q, f) for n in (20, 40) for q in (4, 6) for f in ("full", "diagonal")
    ]


def test_questions_beyond_the_largest_q_do_not_change_the_table(pool):
    kwargs = dict(families=["diagonal"], participants=[15], questions=[3, 5], replicates=2, seed=1)
    short = (pool[0][:5], pool[1][:5])
    pd.testing.assert_frame_equal(
        recovery_table("planar3", DIAGONAL, pool=pool, **kwargs),
        recovery_table("planar3", DIAGONAL, pool=short, **kwargs),
        check_exact=True,
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"participants": [0, 10]}, r"participants=\[0, 10\]; expected a non-empty list of integers >= 1"),
        ({"participants": []}, r"participants=\[\]; expected a non-empty list"),
        ({"participants": [2.5]}, r"participants=\[2.5\]; expected a non-empty list of integers"),
        ({"questions": [19]}, r"questions=19 but the pool holds 18 questions; expected at most"),
        (
            {"families": ["cholesky"]},
            r"unknown metric family 'cholesky'; expected one of \['conditional', 'diagonal', 'euclidean', 'full'\]",
        ),
        ({"planted": -DIAGONAL}, r"planted metric .* is not positive definite .*expected an SPD \(d, d\) matrix"),
        ({"planted": DIAGONAL + torch.triu(torch.ones(3, 3), 1)}, r"is not a finite symmetric matrix; expected an SPD"),
        ({"planted": torch.eye(2)}, r"planted metric has shape \(2, 2\); expected \(3, 3\)"),
        ({"replicates": 0}, r"replicates=0; expected an integer >= 1"),
        ({"normalization": "unit"}, r"^normalization='unit'; expected one of \['frobenius', 'free'\]"),
        ({"seed": -1}, r"seed=-1; expected an integer >= 0"),
        ({"lapse": 1.5}, r"lapse=1.5; expected a probability in \[0, 1\]"),
        ({"beta": 0.0}, r"beta=0.0; expected a positive"),
        ({"correlation_df": 2}, r"correlation_df=2; expected None \(null in YAML\) or an integer >= d = 3"),
        ({"claims": ["cost[elbow] is smallest"]}, r"claim 'cost\[elbow\] is smallest' is false for the planted metric"),
        ({"claims": ["cost[knee] > 0"]}, r"unknown quantity 'cost\[knee\]'"),
        (
            {"pool": (torch.zeros(4, 3), torch.zeros(4, 2))},
            r"pool start \(4, 3\), choices \(4, 2\); expected \(n, 3\) and \(n, m, 3\)",
        ),
        ({"pool": None, "task": "reach"}, r"task='reach'; expected 'contraction' or 'expansion'"),
        (
            {"components": ["full", "euclidean"]},
            r"components=\['full', 'euclidean'\] but families=\['diagonal'\]: the components are the mixture's; "
            r"expected 'mixture' among the families",
        ),
        (
            {"families": ["mixture"], "components": ["euclidean", {"family": "euclidean", "beta": 0.0}]},
            r"components=.*: a recovery scores the mixture's free metric; expected a free full or diagonal component",
        ),
        ({"families": ["mixture"], "restarts": 0}, r"restarts=0; expected an integer >= 1 \(EM restarts per study"),
        ({"families": ["mixture"], "components": ["full", "cholesky"]}, r"unknown component family 'cholesky'"),
    ],
)
def test_every_bad_input_is_one_clear_error(pool, change, message):
    kwargs = (
        dict(
            robot="planar3",
            planted=DIAGONAL,
            families=["diagonal"],
            participants=[10],
            questions=[2],
            replicates=1,
            pool=pool,
        )
        | change
    )
    with pytest.raises(MetricLearnError, match=message):
        recovery_table(**kwargs)


MIXED = {"euclidean_share": 0.5, "lapse": 0.0, "beta": 3.0, "cost_log_sd": 0.0}  # two clear-cut groups


def test_the_mixtures_free_metric_recovers_what_the_single_model_bends_toward_the_euclidean_group(pool):
    settings = dict(robot="planar3", planted=TRUTH, participants=[16], questions=[10], replicates=2, seed=0, pool=pool)
    both = recovery_table(families=["mixture", "full"], restarts=1, **settings, **MIXED)
    mixture, single = both.iloc[0], both.iloc[1]
    # half the participants judge by I / sqrt(3): the pooled fit is pulled toward it, the mixture's free metric is not
    assert single["alignment_high"] < 0.9 < 0.98 < mixture["alignment_low"]
    assert mixture["reached_0.95"] == 1.0 and single["reached_0.95"] == 0.0
    assert mixture["euclidean_weight_mean"] == pytest.approx(0.5, abs=0.05)  # 8 of each study's 16
    assert math.isnan(single["euclidean_weight_mean"]) and mixture["converged"] == 1.0
    assert (mixture["directions"], mixture["entries"]) == (6, 6)  # its free component's family, full
    # the same simulated studies: the single model's row as in a table without the mixture
    alone = recovery_table(families=["full"], **settings, **MIXED)
    pd.testing.assert_frame_equal(both.iloc[[1]].reset_index(drop=True), alone)


def _table(family: str, low: list[float], mean: list[float]) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "family": family,
            "participants": [5, 50, 500, 5000][: len(low)],
            "questions": 36,
            "alignment_low": low,
            "alignment_mean": mean,
        }
    )


def test_participants_needed_reads_the_lower_bound_and_needs_every_larger_n_to_reach():
    table = pd.concat(
        [
            _table("full", [0.90, 0.96, 0.94, 0.995], [0.95, 0.98, 0.99, 0.999]),
            _table("diagonal", [0.6, 0.7, 0.7, 0.7], [0.6, 0.7, 0.7, 0.7]),
        ]
    )
    low = participants_needed(table, 36)
    assert low["participants"].tolist() == [5000, 5000, None, None]  # the dip at 500 does not count 50 as reached
    assert low["largest_in_grid"].tolist() == [5000] * 4 and low["statistic"].eq("low").all()
    assert participants_needed(table, 36, statistic="mean")["participants"].tolist() == [5, 500, None, None]
    with pytest.raises(MetricLearnError, match=r"questions=18 is not in the table; it has questions \[36\]"):
        participants_needed(table, 18)
    with pytest.raises(MetricLearnError, match=r"statistic='median'; expected 'low'"):
        participants_needed(table, 36, statistic="median")


def test_figure_has_a_line_per_family_and_questions_and_a_deterministic_png(tmp_path):
    table = pd.concat(
        [
            _table(f, [0.9, 0.95, 0.97], [0.93, 0.97, 0.99]).assign(questions=q, alignment_high=1.0)
            for f in ("full", "diagonal")
            for q in (18, 36)
        ]
    )
    figure = recovery_figure(table)
    ax = figure.axes[0]
    assert ax.get_xscale() == "log" and len(ax.get_lines()) == 4 + 2 and len(ax.collections) == 4
    assert sorted(line.get_ydata()[0] for line in ax.get_lines()[4:]) == [0.95, 0.99]
    first, second = (
        save_png(figure, tmp_path / "a.png").read_bytes(),
        save_png(recovery_figure(table), tmp_path / "b.png").read_bytes(),
    )
    assert (
        first == second
        and first.startswith(b"\x89PNG")
        and b"Software" not in first
        and b"matplotlib" not in first.lower()
    )
    with pytest.raises(MetricLearnError, match=r"missing \['alignment_high'\]"):
        recovery_figure(table.drop(columns="alignment_high"))


def test_power_study_appends_each_cell_and_writes_table_figure_and_answer(tmp_path):
    np.save(tmp_path / "planted.npy", DIAGONAL.numpy())
    out = tmp_path / "run"
    options = PowerOptions(
        planted=str(tmp_path / "planted.npy"),
        families=("diagonal",),
        participants=(20, 40),
        questions=(3,),
        replicates=2,
    )
    study = write_power_study(options, out, progress=False)
    table = study.table
    pd.testing.assert_frame_equal(pd.read_csv(out / "power.csv"), table, check_dtype=False)
    assert (out / "power.png").read_bytes().startswith(b"\x89PNG") and (out / "settings.json").exists()
    printed = study.text(at_questions=36)
    assert "participants needed for alignment 0.95 and 0.99 at 3 questions (nearest in the grid to 36)" in printed
    assert "'lapse': 0.05" in printed  # the shipped dataset's simulation settings
    with pytest.raises(MetricLearnError, match=r"power.csv exists; expected a new folder, or --overwrite"):
        write_power_study(options, out, progress=False)


def test_the_power_command_line_writes_what_the_study_of_its_options_writes(tmp_path):
    """scripts/power.py's arguments become the options: its folder and printout are those of `write_power_study`."""
    np.save(tmp_path / "planted.npy", DIAGONAL.numpy())
    argv = ["--planted", str(tmp_path / "planted.npy"), "--families", " diagonal,", "--participants", "20,40"]
    argv += ["--questions", "3", "--replicates", "2", "--seed", "4", "--lapse", "0.1", "--correlation-df", "none"]
    result = subprocess.run(
        [sys.executable, "scripts/power.py", *argv, "--out", str(tmp_path / "cli"), "--no-progress"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    options = PowerOptions(
        planted=str(tmp_path / "planted.npy"),
        families=("diagonal",),
        participants=(20, 40),
        questions=(3,),
        replicates=2,
        seed=4,
        simulation={"lapse": 0.1, "correlation_df": "none"},
    )
    study = write_power_study(options, tmp_path / "package", progress=False)
    assert (tmp_path / "cli" / "power.csv").read_text() == (tmp_path / "package" / "power.csv").read_text()
    settings = json.loads((tmp_path / "cli" / "settings.json").read_text())
    assert settings["simulation"]["lapse"] == 0.1 and settings["simulation"]["correlation_df"] is None
    assert settings["command"].startswith("python scripts/power.py --planted")
    assert {**settings, "command": ""} == {
        **json.loads((tmp_path / "package" / "settings.json").read_text()),
        "command": "",
    }
    assert study.text(36) in result.stdout and result.stdout.rstrip().endswith("settings.json")


def test_power_cell_writer_keeps_every_finished_cell(tmp_path):
    writer = CellWriter(tmp_path / "power.csv")
    cells = [pd.DataFrame({"family": ["full"], "participants": [n], "alignment_mean": [0.5]}) for n in (5, 10)]
    writer(cells[0])
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "power.csv"), cells[0])  # readable after the first cell alone
    writer(cells[1])
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "power.csv"), pd.concat(cells, ignore_index=True))


def test_power_study_reads_planted_matrices_and_names_a_bad_file(tmp_path):
    (tmp_path / "metrics.json").write_text('{"matrix": [[1.0, 0.0], [0.0, 2.0]]}')
    (tmp_path / "m.csv").write_text("1,0\n0,2\n")
    for name in ("metrics.json", "m.csv"):
        torch.testing.assert_close(
            read_matrix(tmp_path / name), torch.tensor([[1.0, 0.0], [0.0, 2.0]], dtype=torch.float64)
        )
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(MetricLearnError, match=r"--planted '.*bad.json': expected 'ground_truth', a metrics.json"):
        read_matrix(tmp_path / "bad.json")


def test_a_study_too_large_for_memory_is_refused_naming_what_it_needs(pool):
    from metriclearn.evaluation.recovery_studies import available_memory

    available = available_memory()
    assert available is not None and available > 0
    # 10^9 participants x 18 questions x 4 choices x 40 bytes: about 2,900 GB
    with pytest.raises(
        MetricLearnError,
        match=r"participants=1000000000: simulating one study needs about 2880\.0 GB of "
        r"memory \(1,000,000,000 participants x 18 questions x 4 choices\)",
    ):
        recovery_table("planar3", TRUTH, ["full"], [10**9], [18], replicates=3, seed=0, pool=pool)
