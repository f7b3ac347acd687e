"""`metriclearn-evaluate`: its files, its config errors, and a bootstrap interrupted and resumed."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from metriclearn import MetricLearnError
from metriclearn.cli.evaluate import main, run
from metriclearn.data import load_dataset
from metriclearn.reports.sweep_tables import summarize_sweep

from checks import compose_config, hydra_in_process, job_folder

_SCRIPT = shutil.which("metriclearn-evaluate")
COMMAND = [_SCRIPT] if _SCRIPT else [sys.executable, "-m", "metriclearn.cli.evaluate"]


def _compose(*overrides: str):
    return compose_config("evaluate", "logger=none", "progress=false", *overrides)


def test_cv_writes_cv_json_and_metrics_json(tmp_path):
    record = run(_compose("evaluation=cv", "evaluation.folds=loqo"), tmp_path, ["evaluation.folds=loqo"])
    cv = json.loads((tmp_path / "cv.json").read_text())
    assert cv["n_folds"] == 18 and sorted(q for fold in cv["fold_questions"] for q in fold) == cv["question_ids"]
    assert all(len(fold) == 1 for fold in cv["fold_questions"])
    methods = {"learned", "fair_euclidean", "euclidean", "chance", "truth", "population_metric"}
    assert set(cv["heldout_kl_per_question"]) == methods
    for method, per_question in cv["heldout_kl_per_question"].items():
        assert abs(sum(per_question) - cv[f"kl_heldout_{method}"]) <= 1e-9 * max(1.0, cv[f"kl_heldout_{method}"])
    assert json.loads((tmp_path / "metrics.json").read_text()) == record
    assert record["evaluation"] == "cv" and record["overrides"] == ["evaluation.folds=loqo"]
    # the paper's training KL beside the held-out one: more on held-out questions, never less than the training fit's
    assert record["kl_heldout_learned"] > record["kl_train_learned"]
    assert record["kl_gap_heldout"] == pytest.approx(
        record["kl_heldout_euclidean"] - record["kl_heldout_learned"], rel=1e-12
    )


def test_bootstrap_writes_intervals_claims_and_a_figure(tmp_path):
    record = run(
        _compose(
            "evaluation=bootstrap",
            "evaluation.replicates=12",
            "evaluation.chunk=5",
            "evaluation.folds=3",
            "dataset=jaco7_sim",
            "metric=diagonal",
            "task=expansion",
            "+evaluation.claims=['cost[joint_7] < 0.5']",
        ),
        tmp_path,
    )
    intervals = pd.read_csv(tmp_path / "intervals.csv")
    assert list(intervals.columns) == ["quantity", "estimate", "lower", "upper"]
    assert {"M[joint_4,joint_4]", "cost[joint_4]", "kl_gap_heldout", "kl_gap_heldout_fair"} <= set(
        intervals["quantity"]
    )
    assert not any(
        q.startswith("corr[") or q == "M[joint_4,joint_5]" for q in intervals["quantity"]
    )  # zero in a diagonal M
    assert (intervals["lower"] <= intervals["upper"]).all()
    claims = pd.read_csv(tmp_path / "claims.csv")
    assert list(claims.columns) == ["claim", "probability"]
    assert (
        claims["claim"].tolist()[-1] == "cost[joint_7] < 0.5" and "cost[joint_4] is largest" in claims["claim"].tolist()
    )
    assert claims["probability"].between(0, 1).all()
    replicates = pd.read_csv(tmp_path / "replicates.csv")
    assert replicates["replicate"].tolist() == list(range(12))
    assert (tmp_path / "intervals.png").read_bytes().startswith(b"\x89PNG")
    assert record["replicates"] == 12 and record["claims"] == claims.to_dict(orient="records")


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["evaluation=bootstrap", "evaluation.replicates=0"], r"^evaluation.replicates=0; expected an integer >= 1$"),
        (
            ["evaluation=cv", "evaluation.folds=19"],
            r"^evaluation.folds=19; expected an integer in 2..18 \(the number of questions\) or 'loqo'$",
        ),
        (["evaluation=cv", "evaluation.folds=1"], r"^evaluation.folds=1; expected an integer in 2..18"),
        (
            ["evaluation=cv", "evaluation.folds=half"],
            r"^evaluation.folds='half'; expected an integer in 2..18, 'loqo' \(leave one question out\) or, for evaluation=cv, 'participants'",
        ),
        (
            ["evaluation=bootstrap", "+evaluation.claims=['cost[elbw] is largest']"],
            r"^claim 'cost\[elbw\] is largest' names unknown quantity 'cost\[elbw\]'; the quantities are M\[shoulder,shoulder\], ",
        ),
        (
            ["evaluation=bootstrap", "+evaluation.claims=['the elbow is expensive']"],
            r"^claim 'the elbow is expensive' is not understood",
        ),
        (
            ["evaluation=bootstrap", "evaluation.confidence=95"],
            r"^evaluation.confidence=95; expected a number in \(0, 1\)$",
        ),
        (
            ["evaluation=cv", "resume=true", "overwrite=true"],
            r"^overwrite=true and resume=true both given; use one of them$",
        ),
    ],
)
def test_a_malformed_evaluation_config_is_one_clear_error(tmp_path, overrides, message):
    with pytest.raises(MetricLearnError, match=message):
        run(_compose(*overrides), tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            ["metric=conditional", "metric.options.joints=[3]"],
            r"metric\.options\.joints=\[3\]; expected .* in \[0, 2\]",
        ),
        (["metric=full", "metric.options.lkj_eta=-2"], r"metric\.options\.lkj_eta must be a positive number"),
        (["metric=diagonal", "metric.normalization=unit"], r"metric\.normalization='unit'; expected one of"),
    ],
)
def test_a_refused_metric_option_names_its_key(tmp_path, overrides, message):
    with pytest.raises(MetricLearnError, match=f"^{message}"):
        run(_compose("evaluation=cv", *overrides), tmp_path / "run")
    assert not (tmp_path / "run" / "cv.json").exists()


def test_the_command_line_reports_a_bad_key_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    result = subprocess.run(
        [*COMMAND, "evaluation=bootstrap", "evaluation.replicates=0", f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (result.returncode, result.stderr) == (2, "evaluation.replicates=0; expected an integer >= 1\n")


#: a bootstrap that appends its replicates in chunks of 3
BOOTSTRAP = ("evaluation=bootstrap", "evaluation.replicates=12", "evaluation.chunk=3", "evaluation.folds=3")


def test_an_interrupted_bootstrap_loses_no_finished_replicate_and_resumes_to_the_same_result(tmp_path):
    whole = tmp_path / "whole"
    run(_compose(*BOOTSTRAP), whole)
    expected = pd.read_csv(whole / "replicates.csv")

    # the kill is the point here: a real process, killed between chunks
    folder = tmp_path / "interrupted"
    command = [*COMMAND, *BOOTSTRAP, "logger=none", "progress=false", f"hydra.run.dir={folder}"]
    process = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = folder / "replicates.csv"
    deadline = time.monotonic() + 240
    try:
        while not (rows.exists() and rows.read_text().count("\n") >= 1 + 6):  # two chunks appended
            assert process.poll() is None and time.monotonic() < deadline, (
                "the bootstrap ended or stalled before two chunks"
            )
            time.sleep(0.05)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    kept = pd.read_csv(rows)
    assert 6 <= len(kept) < 12 and not (folder / "metrics.json").exists()
    pd.testing.assert_frame_equal(kept, expected.iloc[: len(kept)])  # what was appended is the finished replicates

    with pytest.raises(MetricLearnError, match="resume=true to go on from it"):
        run(_compose(*BOOTSTRAP), folder)
    run(_compose(*BOOTSTRAP, "resume=true"), folder)
    pd.testing.assert_frame_equal(pd.read_csv(rows), expected)
    for name in ("intervals.csv", "claims.csv"):
        assert (folder / name).read_text() == (whole / name).read_text()
    # a finished evaluation is not resumed
    with pytest.raises(MetricLearnError, match=r"already holds a run \(metrics.json"):
        run(_compose(*BOOTSTRAP, "resume=true"), folder)


def test_resuming_with_other_settings_is_refused(tmp_path):
    folder = tmp_path / "run"
    run(_compose("evaluation=bootstrap", "evaluation.replicates=3", "evaluation.folds=3"), folder)
    (folder / "metrics.json").unlink()  # as if it had been interrupted at its very end
    with pytest.raises(MetricLearnError, match=r"cannot resume the bootstrap in .*: it was of other seed \(seed=0\)"):
        run(
            _compose("evaluation=bootstrap", "evaluation.replicates=3", "evaluation.folds=3", "seed=1", "resume=true"),
            folder,
        )


def test_a_cv_sweep_is_summarised_with_training_and_held_out_columns_side_by_side(tmp_path, monkeypatch):
    sweep = tmp_path / "sweep"
    monkeypatch.chdir(tmp_path)
    hydra_in_process(  # the command line's sweep, in this process
        main,
        "-m",
        "evaluation=cv",
        "evaluation.folds=3",
        "criterion=naturalness,closeness",
        "task=contraction",
        "logger=none",
        "progress=false",
        f"hydra.sweep.dir={sweep}",
    )
    summary = summarize_sweep(sweep)
    assert summary.flagged == []  # what --strict requires
    table = summary.tables["planar3"]
    assert list(table.columns) == [
        "questions",
        "Euclidean",
        "full",
        "held-out Euclidean",
        "held-out fair Euclidean",
        "held-out chance",
        "held-out truth",
        "held-out full",
    ]
    for job in (job_folder(sweep, 0), job_folder(sweep, 1)):
        cv = json.loads((job / "cv.json").read_text())
        row = table.loc[(json.loads((job / "metrics.json").read_text())["criterion"], "contraction")]
        assert row["full"] == cv["kl_train_learned"] and row["held-out full"] == cv["kl_heldout_learned"]
        assert (
            row["held-out fair Euclidean"] == cv["kl_heldout_fair_euclidean"]
            and row["Euclidean"] == cv["kl_train_euclidean"]
        )
    assert "## jobs: 2 found, 2 in the tables, 0 with problems" in summary.text


def test_recovery_writes_its_table_and_figure_and_names_the_participants_needed(tmp_path):
    record = run(
        _compose(
            "evaluation=recovery",
            "evaluation.participants=[5,200]",
            "evaluation.questions=[18,36]",
            "evaluation.replicates=4",
            "evaluation.families=[full]",
        ),
        tmp_path,
    )
    table = pd.read_csv(tmp_path / "recovery.csv")
    assert sorted(zip(table["participants"], table["questions"])) == [(5, 18), (5, 36), (200, 18), (200, 36)]
    assert (tmp_path / "recovery.png").read_bytes().startswith(b"\x89PNG")
    recorded = load_dataset("datasets/planar3_sim").metadata[
        "ground_truth"
    ]  # the dataset's, for naturalness contraction
    assert record["simulation"] == {
        "beta": recorded["beta"]["naturalness"]["contraction"],
        "lapse": 0.05,
        "cost_log_sd": 0.25,
        "correlation_df": 50,
        "euclidean_share": recorded["variation"]["euclidean_share"]["naturalness"]["contraction"],
    }
    assert [(r["family"], r["threshold"]) for r in record["participants_needed"]] == [("full", 0.95), ("full", 0.99)]
    more = table[table["questions"] == 36].set_index("participants")["alignment_mean"]
    assert more[200] > more[5]
    with pytest.raises(MetricLearnError, match=r"^evaluation=recovery plants one task's metric; set task=contraction"):
        run(_compose("evaluation=recovery", "task=null"), tmp_path / "both")
    with pytest.raises(MetricLearnError, match=r"^evaluation.at_questions=50; expected one of evaluation.questions="):
        run(_compose("evaluation=recovery", "evaluation.at_questions=50"), tmp_path / "at")


def _first_participants(tmp_path: Path, count: int) -> Path:
    from metriclearn.data import write_dataset

    data = load_dataset(Path(__file__).resolve().parents[1] / "datasets" / "planar3_sim")
    kept = sorted(data.responses["participant_id"].unique())[:count]
    folder = tmp_path / f"first_{count}"
    write_dataset(folder, data.questions, data.responses[data.responses["participant_id"].isin(kept)], data.metadata)
    return folder


def test_a_bootstrap_refuses_one_participant_and_warns_under_ten(tmp_path):
    one = _first_participants(tmp_path, 1)
    with pytest.raises(MetricLearnError, match=r"has 1 participant\(s\) .*needs at least 2 .*zero-width intervals"):
        run(
            _compose("evaluation=bootstrap", "evaluation.replicates=4", "evaluation.folds=3", f"dataset.path={one}"),
            tmp_path / "one",
        )
    assert not (tmp_path / "one" / "replicates.csv").exists()
    three = _first_participants(tmp_path, 3)
    with pytest.warns(RuntimeWarning, match="only 3 participants"):
        record = run(
            _compose("evaluation=bootstrap", "evaluation.replicates=4", "evaluation.folds=3", f"dataset.path={three}"),
            tmp_path / "three",
        )
    assert record["replicates"] == 4


def test_resuming_checks_the_files_it_resumes(tmp_path):
    folder = tmp_path / "run"
    settings = ("evaluation=bootstrap", "evaluation.replicates=3", "evaluation.folds=3")
    run(_compose(*settings), folder)
    (folder / "metrics.json").unlink()  # as if it had been interrupted at its very end
    original = (folder / "replicates.csv").read_text()
    for bad, message in [("abc", "is not a number"), ("nan", "is not a finite number")]:
        table = pd.read_csv(folder / "replicates.csv", dtype=str)
        table.loc[1, "kl_gap_heldout"] = bad
        table.to_csv(folder / "replicates.csv", index=False)
        with pytest.raises(
            MetricLearnError, match=rf"replicates.csv, line 3, column 'kl_gap_heldout': '{bad}' {message}"
        ):
            run(_compose(*settings, "resume=true"), folder)
        (folder / "replicates.csv").write_text(original)
    (folder / "bootstrap.json").write_text("{broken")
    with pytest.raises(MetricLearnError, match=r"bootstrap.json is not the JSON record a bootstrap writes"):
        run(_compose(*settings, "resume=true"), folder)
