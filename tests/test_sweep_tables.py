"""metriclearn.reports.sweep_tables (scripts/summarize_sweep.py) on hand-written job folders: layout, order, CSV,
conflicts, and every job reported."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.learning.run_directory import LOCK_FILE, claim
from metriclearn.reports.sweep_summary import kl_tables, load_jobs, records_frame
from metriclearn.reports.sweep_tables import summarize_sweep

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "summarize_sweep.py"


def _write(root: Path, name: str, overrides: list[str] | None = None, checkpoint: bytes = b"weights", **fields) -> Path:
    """A finished job folder as metriclearn-train leaves it: .hydra/overrides.yaml, metric.ckpt and, last, metrics.json."""
    folder = root / name
    (folder / ".hydra").mkdir(parents=True)
    overrides = [f"job={name}"] if overrides is None else overrides
    (folder / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    (folder / "metric.ckpt").write_bytes(checkpoint)
    record = {
        "robot": "planar3",
        "criterion": "naturalness",
        "task": "contraction",
        "metric": "full",
        "normalization": "frobenius",
        "metric_options": {"lkj_eta": None},
        "kl_euclidean": 8.5,
        "kl_learned": 2.0,
        "n_questions": 18,
        "converged": True,
        "gradient_norm": 1e-7,
        "overrides": overrides,
        "checkpoint": "metric.ckpt",
        "checkpoint_sha256": hashlib.sha256(checkpoint).hexdigest(),
        **fields,
    }
    (folder / "metrics.json").write_text(json.dumps(record))
    (folder / "events.out.tfevents.x").write_text("not read")
    return folder


def test_tables_follow_the_papers_layout_per_robot(tmp_path):
    _write(tmp_path, "0", criterion="closeness", task="expansion", metric="diagonal", kl_euclidean=2.7, kl_learned=1.9)
    _write(tmp_path, "1", criterion="naturalness", task="expansion", kl_euclidean=3.8, kl_learned=1.9)
    _write(tmp_path, "2", kl_learned=2.1)
    _write(tmp_path, "3", metric="diagonal", kl_learned=3.0)
    _write(tmp_path, "4", normalization="free", kl_learned=1.5)
    _write(tmp_path, "5", robot="jaco7", metric="diagonal", metric_options={}, kl_euclidean=5.1, kl_learned=3.5)
    summary = summarize_sweep(tmp_path, tmp_path / "out")
    assert summary.flagged == []  # what --strict requires
    tables = summary.tables
    planar = tables["planar3"]
    assert list(planar.index) == [
        ("naturalness", "contraction"),
        ("naturalness", "expansion"),
        ("closeness", "expansion"),
    ]
    assert list(planar.columns) == ["questions", "Euclidean", "diagonal", "full", "full (free)"]
    assert planar.loc[("naturalness", "contraction")].tolist() == [18, 8.5, 3.0, 2.1, 1.5]
    assert pd.isna(planar.loc[("closeness", "expansion"), "full"])
    printed = summary.text
    assert "| closeness | expansion | 18 | 2.7000 | 1.9000 | n/a | n/a |" in printed
    assert "## jobs: 6 found, 6 in the tables, 0 with problems" in printed and "*" not in printed
    assert tables["jaco7"].loc[("naturalness", "contraction"), "diagonal"] == 3.5
    csv = pd.read_csv(tmp_path / "out" / "kl_table_planar3.csv", index_col=[0, 1])
    assert csv.loc[("naturalness", "contraction"), "full"] == 2.1


def test_conflicting_runs_are_errors(tmp_path):
    _write(tmp_path / "dup", "a")
    _write(tmp_path / "dup", "b")
    with pytest.raises(MetricLearnError, match=r"all fit full to planar3 naturalness contraction"):
        kl_tables(records_frame(load_jobs(tmp_path / "dup")))
    _write(tmp_path / "split", "a")
    _write(tmp_path / "split", "b", metric="diagonal", kl_euclidean=7.0)
    with pytest.raises(MetricLearnError, match="disagree on the Euclidean KL"):
        kl_tables(records_frame(load_jobs(tmp_path / "split")))
    (tmp_path / "empty" / "notes").mkdir(parents=True)
    with pytest.raises(MetricLearnError, match=r"no jobs \(folders with .hydra/ or metrics.json\)"):
        load_jobs(tmp_path / "empty")
    with pytest.raises(MetricLearnError, match="does not exist"):
        load_jobs(tmp_path / "missing")


def test_every_job_is_reported_and_only_trustworthy_ones_are_tabled(tmp_path):
    sweep = tmp_path / "sweep"
    _write(sweep, "ok", metric="diagonal", kl_learned=3.0)
    _write(sweep, "unconverged", kl_learned=2.5, converged=False, gradient_norm=12.5)
    # an earlier run's metrics.json under a folder Hydra has since given another job (its overrides differ)
    stale = _write(sweep, "stale", criterion="closeness", overrides=["metric=full"])
    (stale / ".hydra" / "overrides.yaml").write_text("- metric=diagonal\n")
    (_write(sweep, "replaced", criterion="similarity") / "metric.ckpt").write_bytes(b"other weights")
    (_write(sweep, "no_checkpoint", criterion="predictability") / "metric.ckpt").unlink()
    (sweep / "killed" / ".hydra").mkdir(parents=True)
    (sweep / "killed" / LOCK_FILE).write_text("4242\n")  # nobody holds its flock: the run died
    (sweep / "failed" / ".hydra").mkdir(parents=True)
    (sweep / "torn" / ".hydra").mkdir(parents=True)
    (sweep / "torn" / "metrics.json").write_text('{"robot": "planar3", "crit')
    (sweep / "running" / ".hydra").mkdir(parents=True)
    with claim(sweep / "running"):
        summary = summarize_sweep(sweep)
        tables, printed = summary.tables, summary.text
        strict = subprocess.run(
            [sys.executable, str(SCRIPT), str(sweep), "--strict"], capture_output=True, text=True, timeout=120
        )
        assert strict.returncode == 1, strict.stderr
    table = tables["planar3"]
    assert list(table.index) == [("naturalness", "contraction")]  # the stale, replaced and unverifiable ones are out
    assert table.loc[("naturalness", "contraction")].tolist() == [18, 8.5, 3.0, 2.5]
    assert (
        "| naturalness | contraction | 18 | 8.5000 | 3.0000 | 2.5000* |" in printed and "\\* not converged" in printed
    )
    assert "## jobs: 9 found, 2 in the tables, 8 with problems" in printed
    expected = {
        "unconverged": "not converged (gradient norm 12.5)",
        "stale": "stale: metrics.json is of a run with overrides ['metric=full'], .hydra/overrides.yaml of one with "
        "['metric=diagonal'] (not in the tables)",
        "replaced": "checkpoint metric.ckpt's SHA-256 is not the one metrics.json records (replaced or damaged) (not in the tables)",
        "no_checkpoint": "checkpoint metric.ckpt is missing (not in the tables)",
        "killed": "killed: no metrics.json, and the lock of its run (pid 4242) is stale (not in the tables)",
        "failed": "incomplete: no metrics.json (the run failed or was stopped before its end) (not in the tables)",
        "torn": "metrics.json is not valid JSON",
        "running": "running (pid ",
    }
    lines = {
        line.split(": ", 1)[0].removeprefix(f"- {sweep}/"): line.split(": ", 1)[1]
        for line in printed.splitlines()
        if line.startswith("- ")
    }
    assert sorted(lines) == sorted(expected)
    assert all(lines[job].startswith(text) for job, text in expected.items()), lines


def test_metrics_json_values_of_the_wrong_type_or_nan_are_flagged_not_tabled(tmp_path):
    sweep = tmp_path / "sweep"
    _write(sweep, "ok", metric="diagonal", kl_learned=3.0)
    cases = {
        "text_kl": ({"kl_learned": "abc"}, "'kl_learned' is 'abc'; expected a number"),
        "nan_kl": (
            {"kl_learned": float("nan"), "criterion": "closeness"},
            "'kl_learned' is nan; a KL divergence is a finite number",
        ),
        "ragged": (
            {"matrix": [[1.0, 0.0], [0.0]], "criterion": "similarity"},
            "'matrix' is not a square list of lists",
        ),
        "robot_number": ({"robot": 5}, "'robot' is 5; expected text"),
        "bool_questions": ({"n_questions": True, "criterion": "predictability"}, "'n_questions' is True"),
    }
    for name, (fields, _) in cases.items():
        _write(sweep, name, **fields)
    jobs = {job.folder.name: job for job in load_jobs(sweep)}
    for name, (_, message) in cases.items():
        assert not jobs[name].tabled and message in jobs[name].problems[0], (name, jobs[name].problems)
    summary = summarize_sweep(sweep)
    tables = summary.tables
    assert list(tables) == ["planar3"] and list(tables["planar3"].index) == [("naturalness", "contraction")]
    printed = summary.text
    assert "n/a" not in printed and "'kl_learned' is nan" in printed


def test_the_command_line_is_one_line_and_exit_2_for_a_missing_sweep(tmp_path):
    """The script's own process: exit code 2 and one stderr line."""
    result = subprocess.run(
        [sys.executable, str(SCRIPT), str(tmp_path / "missing")], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1 and "does not exist" in result.stderr, (
        result.stderr
    )


@pytest.mark.parametrize(
    "out, message",
    [("/proc/x", "/proc/x: No such file or directory"), ("/etc/hostname/x", "a file stands where a folder is needed")],
)
def test_an_unwritable_out_is_one_line_and_exit_2(tmp_path, capsys, out, message):
    """What `scripts/summarize_sweep.py SWEEP --out OUT` prints: its body under `command_line_errors`, in-process."""
    _write(tmp_path / "sweep", "ok")
    with pytest.raises(SystemExit) as exit_info, command_line_errors():
        summarize_sweep(tmp_path / "sweep", Path(out))
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.splitlines()) == 1 and message in err and "Traceback" not in err, err
