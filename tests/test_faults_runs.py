"""Faults of `metriclearn-train` runs: a run killed with SIGKILL mid-training, and two runs racing for one folder.

Both start real `metriclearn-train` processes. A killed run leaves no metrics.json and a stale
lock, so the summary reports it as killed and a rerun into its folder is refused with a message
naming the folder and the dead pid, until overwrite=true replaces it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from metriclearn.cli.train import run
from metriclearn.errors import MetricLearnError
from metriclearn.learning.durable_files import file_sha256
from metriclearn.learning.run_directory import LOCK_FILE, lock_state
from metriclearn.reports.sweep_tables import summarize_sweep

from checks import compose_config

REPO = Path(__file__).resolve().parents[1]
_SCRIPT = shutil.which("metriclearn-train")
COMMAND = [_SCRIPT] if _SCRIPT else [sys.executable, "-m", "metriclearn.cli.train"]
# a run that goes on after its fit has ended, until it is killed or reaches max_epochs: Lightning's min_epochs holds
# the Trainer to its epochs when the learner asks it to stop
ENDLESS = ["+trainer.min_epochs=1000000", "trainer.enable_progress_bar=false"]


def _wait_for(condition, process: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, f"metriclearn-train ended early with exit code {process.returncode}"
        assert time.monotonic() < deadline, "metriclearn-train did not start training in time"
        time.sleep(0.05)


def test_a_run_killed_mid_training_leaves_no_result_and_its_folder_is_refused_until_overwrite(
    planar3_dataset, tmp_path
):
    sweep = tmp_path / "sweep"
    folder = sweep / "0"
    with open(tmp_path / "stderr.txt", "w") as stderr:
        process = subprocess.Popen(
            [
                *COMMAND,
                f"hydra.run.dir={folder}",
                f"dataset.path={planar3_dataset}",
                *ENDLESS,
                "trainer.max_epochs=1000000",
            ],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
    try:
        # the TensorBoard event file appears when the fit starts; its iterations are then being written
        _wait_for(lambda: any((folder / "tensorboard").glob("events.out.tfevents.*")), process)
        time.sleep(0.5)
        assert lock_state(folder) == ("running", str(process.pid))
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert process.returncode == -signal.SIGKILL
    assert not (folder / "metrics.json").exists() and not list(folder.glob(".*.tmp"))
    assert lock_state(folder) == ("stale", str(process.pid))

    # the summary reports the job as killed, tables nothing, and flags it (what makes --strict exit 1:
    # tests/test_sweep_tables.py runs the command line)
    summary = summarize_sweep(sweep)
    assert summary.tables == {}
    assert f"- {folder}: killed: no metrics.json, and the lock of its run (pid {process.pid}) is stale" in summary.text
    assert [job.folder for job in summary.flagged] == [folder]

    cfg = compose_config(
        "config", f"dataset.path={planar3_dataset}", "logger=none", "trainer.enable_progress_bar=false"
    )
    refusal = (
        rf"run directory '{re.escape(str(folder))}' already holds an incomplete run: its process \(pid {process.pid}\) "
        r"ended without writing metrics.json \(stale lock file .metriclearn.lock\); pass overwrite=true"
    )
    with pytest.raises(MetricLearnError, match=refusal):
        run(cfg, folder)
    assert lock_state(folder) == ("stale", str(process.pid))  # the refusal leaves the killed run's mark
    cfg.overwrite = True
    record = run(cfg, folder)
    assert (
        not (folder / "tensorboard").exists() and not (folder / LOCK_FILE).exists()
    )  # nothing of the killed run is left
    assert json.loads((folder / "metrics.json").read_text()) == record and record["converged"]


def test_two_concurrent_runs_into_one_folder_cannot_both_succeed(planar3_dataset, tmp_path):
    folder = tmp_path / "run"
    processes = {
        seed: subprocess.Popen(
            [
                *COMMAND,
                f"hydra.run.dir={folder}",
                f"dataset.path={planar3_dataset}",
                "logger=none",
                *ENDLESS,
                "trainer.max_epochs=20",
                f"seed={seed}",
            ],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    }
    results = {seed: (p.wait(timeout=300), p.stderr.read()) for seed, p in processes.items()}
    [winner] = [seed for seed, (code, _) in results.items() if code == 0]
    [(code, stderr)] = [result for seed, result in results.items() if seed != winner]
    # the loser is refused, whether it found the winner running or finished, in one line naming the folder
    assert code == 2 and stderr.count("\n") == 1, stderr
    assert stderr.startswith(f"run directory '{folder}' ")
    assert ("is in use by a running metriclearn-train" in stderr) or ("already holds a run (metrics.json" in stderr), (
        stderr
    )

    # the folder holds the winner's run alone: its metrics, checkpoint and Hydra record (the loser wrote nothing)
    record = json.loads((folder / "metrics.json").read_text())
    assert record["seed"] == winner and record["checkpoint_sha256"] == file_sha256(folder / "metric.ckpt")
    assert f"seed={winner}" in yaml.safe_load((folder / ".hydra" / "overrides.yaml").read_text())
    assert not (folder / LOCK_FILE).exists() and sorted(os.listdir(folder)) == [
        ".hydra",
        "metric.ckpt",
        "metrics.json",
        "train.log",
    ]
