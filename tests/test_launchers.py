"""Sweeps through Hydra's launchers: one grid, the same fits through basic, joblib and cluster (SLURM); an evaluation
through submitit_local.

The basic launcher's sweep runs in this process (`checks.hydra_in_process`: the command line's
Hydra without an interpreter of its own); the joblib and cluster sweeps are the console script
as a user runs it, each job a process of its own. The cluster launcher runs against
tests/fake_slurm.py's sbatch, srun and sacct: the submitit plugin's SLURM code path as on a
cluster, with the batch script it writes, but no scheduler. submitit_local, the same plugin's
local launcher, runs the evaluation's sweep (the last test), its results those of a direct run.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from metriclearn.cli.train import RunDirectoryCallback
from metriclearn.cli.train import main as train_main
from metriclearn.learning.run_directory import runs_under
from metriclearn.reports.sweep_tables import summarize_sweep

from checks import compose_config, hydra_in_process, job_folder
from fake_slurm import install as install_fake_slurm

# a corner of the paper's grid (Tables I/II) on the shipped planar3 data: two jobs, so each launcher runs several
GRID = ("criterion=naturalness,similarity",)
#: its jobs' folders: the job number, then what the job overrides
JOBS = ("0-criterion=naturalness", "1-criterion=similarity")
# each launcher's own keys (the subprocess timeout bounds a stuck job)
LAUNCHERS = {
    "basic": (),
    "joblib": ("hydra.launcher.n_jobs=2",),
    "cluster": ("hydra.launcher.partition=cpu", "hydra.launcher.account=my_lab"),
}
# the evaluation's launcher, which kills a stuck job
SUBMITIT_LOCAL = ("hydra/launcher=submitit_local", "hydra.launcher.timeout_min=5")


def _config(*overrides: str):
    """The composed config with its hydra node, as the command line's callbacks get it."""
    return compose_config("config", *overrides, return_hydra_config=True)


def _command() -> list[str]:
    script = shutil.which("metriclearn-train")
    return [script] if script else [sys.executable, "-m", "metriclearn.cli.train"]


def _arguments(launcher: str, sweep: Path) -> list[str]:
    return [
        "-m",
        *GRID,
        f"hydra/launcher={launcher}",
        *LAUNCHERS[launcher],
        f"hydra.sweep.dir={sweep}",
        "logger=none",
        "trainer.enable_progress_bar=false",
    ]


def _records(sweep: Path) -> list[dict]:
    return [json.loads((sweep / job / "metrics.json").read_text()) for job in JOBS]


def _sweep(launcher: str, sweep: Path, cwd: Path, path: str) -> list[dict]:
    """The grid through `launcher` into `sweep` (the console script, as a user runs it); the jobs' metrics.json records."""
    result = subprocess.run(
        [*_command(), *_arguments(launcher, sweep)],
        cwd=cwd,
        env={**os.environ, "HYDRA_FULL_ERROR": "1", "PATH": path},
        capture_output=True,
        text=True,
        timeout=240,
    )
    # submitit's jobs write their output and errors to .submitit/<job id>/ logs, not to the sweep's stderr
    job_errors = "".join(p.read_text()[-2000:] for p in sorted(sweep.glob(".submitit/*/*.err")))
    assert result.returncode == 0, f"{launcher}: {result.stderr[-3000:]}\n{job_errors}"
    return _records(sweep)


def test_the_grid_runs_unchanged_through_the_basic_joblib_and_cluster_launchers(tmp_path, capsys, monkeypatch):
    slurm = install_fake_slurm(tmp_path / "slurm")
    sweeps = {launcher: tmp_path / launcher for launcher in LAUNCHERS}
    path = f"{slurm}{os.pathsep}{os.environ['PATH']}"
    monkeypatch.chdir(tmp_path)  # the in-process sweep's working directory, as the console scripts' below
    # the console scripts' sweeps run while this process runs the basic one: their time is much waiting on polls
    with ThreadPoolExecutor(len(LAUNCHERS) - 1) as pool:
        running = {
            launcher: pool.submit(_sweep, launcher, sweep, tmp_path, path)
            for launcher, sweep in sweeps.items()
            if launcher != "basic"
        }
        hydra_in_process(train_main, *_arguments("basic", sweeps["basic"]))
    records = {"basic": _records(sweeps["basic"])} | {launcher: job.result() for launcher, job in running.items()}

    # the same jobs in the same folders, and the same fits bit for bit: each job is one deterministic single-thread run
    basic = records["basic"]
    assert [(r["criterion"], r["task"], r["metric"], r["converged"]) for r in basic] == [
        ("naturalness", "contraction", "full", True),
        ("similarity", "contraction", "full", True),
    ]
    for launcher, jobs in records.items():
        assert [r["overrides"][0] for r in jobs] == ["criterion=naturalness", "criterion=similarity"], launcher
        for key in ("kl_euclidean", "kl_learned", "matrix", "iterations", "checkpoint_sha256"):
            assert [r[key] for r in jobs] == [r[key] for r in basic], (launcher, key)
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "multirun").exists()  # all under hydra.sweep.dir
    assert sorted(os.listdir(sweeps["joblib"])) == sorted(os.listdir(sweeps["basic"])) == [*JOBS, "multirun.yaml"]

    # the cluster config's requests reach sbatch: one array of both jobs, one CPU and 2 GB each, no GPU asked for
    [script] = (tmp_path / "slurm").glob("sbatch_*.sh")
    requests = set(re.findall(r"^#SBATCH (\S+)$", script.read_text(), re.M))
    assert {
        "--array=0-1%2",
        "--partition=cpu",
        "--account=my_lab",
        "--time=10",
        "--cpus-per-task=1",
        "--mem=2GB",
        "--nodes=1",
        "--ntasks-per-node=1",
    } <= requests and not any("gpu" in r for r in requests)

    # submitit keeps its pickles, batch scripts and job logs in the sweep folder, beside the job folders ...
    sweep = sweeps["cluster"]
    assert sorted(os.listdir(sweep)) == [".submitit", *JOBS, "multirun.yaml"]
    logs = sorted(sweep.glob(".submitit/*/*_log.out"))
    assert len(logs) == 2 and "KL Euclidean" in "".join(p.read_text() for p in logs)

    # ... which the summary does not take for jobs: two jobs, both tabled, with the KLs of their metrics.json
    summary = summarize_sweep(sweep)
    tables, printed = summary.tables, summary.text
    assert "## jobs: 2 found, 2 in the tables, 0 with problems" in printed
    table = tables["planar3"]
    assert list(table.columns) == ["questions", "Euclidean", "full"]
    assert list(table.index) == [("naturalness", "contraction"), ("similarity", "contraction")]
    assert list(table["full"]) == [r["kl_learned"] for r in basic]
    assert list(table["Euclidean"]) == [r["kl_euclidean"] for r in basic]
    for (criterion, task), row in table.iterrows():
        assert f"| {criterion} | {task} | 18 | {row['Euclidean']:.4f} | {row['full']:.4f} |" in printed
    assert (sweep / "kl_table_planar3.csv").read_text().startswith("criterion,task,questions,Euclidean,full")

    # ... nor the run folders' rules for runs: the two jobs hold runs, .submitit/ none
    assert runs_under(sweep) == [sweep / job for job in JOBS]
    cfg = _config(f"hydra.sweep.dir={sweep}")
    with pytest.raises(SystemExit, match="2"):
        RunDirectoryCallback().on_multirun_start(config=cfg)
    assert capsys.readouterr().err.startswith(
        f"sweep directory '{sweep}' already holds 2 run(s) (e.g. '{sweep / JOBS[0]}')"
    )
    for job in JOBS:
        shutil.rmtree(sweep / job)
    assert runs_under(sweep) == []  # submitit's files alone do not refuse the next sweep into the folder
    RunDirectoryCallback().on_multirun_start(config=cfg)


def test_the_cluster_launcher_is_the_plugins_slurm_launcher_with_the_keys_a_cluster_user_sets():
    hydra = _config("hydra/launcher=cluster").hydra
    launcher = hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert {
        k: launcher[k]
        for k in (
            "partition",
            "account",
            "timeout_min",
            "cpus_per_task",
            "gpus_per_node",
            "mem_gb",
            "nodes",
            "tasks_per_node",
            "array_parallelism",
            "max_num_timeout",
            "setup",
        )
    } == {
        "partition": None,
        "account": None,
        "timeout_min": 10,
        "cpus_per_task": 1,
        "gpus_per_node": None,
        "mem_gb": 2,
        "nodes": 1,
        "tasks_per_node": 1,
        "array_parallelism": 48,
        "max_num_timeout": 0,
        "setup": None,
    }
    assert (
        launcher.submitit_folder == f"{hydra.sweep.dir}/.submitit/%j"
    )  # a key it does not set keeps the plugin's value
    # (a key of cluster.yaml that the plugin's schema lacks, a misspelling, fails the composition); each takes an override
    launcher = _config(
        "hydra/launcher=cluster",
        "hydra.launcher.partition=gpu",
        "hydra.launcher.gpus_per_node=1",
        "hydra.launcher.setup=[module load python/3.11]",
    ).hydra.launcher
    assert (launcher.partition, launcher.gpus_per_node, list(launcher.setup)) == ("gpu", 1, ["module load python/3.11"])
    assert _config("hydra/launcher=submitit_local").hydra.launcher._target_.endswith(".LocalLauncher")


def test_an_evaluation_sweeps_through_submitit_local_with_the_results_of_a_direct_run(tmp_path, monkeypatch):
    from metriclearn.cli.evaluate import main, run

    sweep = tmp_path / "sweep"
    monkeypatch.chdir(tmp_path)
    # the command line's Hydra in this process, submitit's jobs each a process of its own
    hydra_in_process(
        main,
        "-m",
        "evaluation=cv",
        "evaluation.folds=3",
        *GRID,
        *SUBMITIT_LOCAL,
        f"hydra.sweep.dir={sweep}",
        "logger=none",
        "progress=false",
    )
    jobs = [job_folder(sweep, n) for n in (0, 1)]
    assert [job.name for job in jobs] == [
        f"{n}-criterion={c},evaluation.folds=3,evaluation=cv" for n, c in enumerate(["naturalness", "similarity"])
    ]
    assert sorted(os.listdir(sweep)) == [".submitit", *(job.name for job in jobs), "multirun.yaml"]
    records = [json.loads((job / "metrics.json").read_text()) for job in jobs]
    assert [r["criterion"] for r in records] == ["naturalness", "similarity"] and all(
        (job / "cv.json").exists() for job in jobs
    )
    cfg = compose_config(
        "evaluate", "evaluation=cv", "evaluation.folds=3", "criterion=similarity", "logger=none", "progress=false"
    )
    direct = run(cfg, tmp_path / "direct")
    assert {k: v for k, v in direct.items() if k.startswith("kl_")} == {
        k: v for k, v in records[1].items() if k.startswith("kl_")
    }
