"""Benchmark training: one fit on a shipped dataset, and the paper's 48-run grid on joblib.

Targets (CPU): one fit <= 2 s wall after import; the grid (2 robots x 4 criteria x 2 tasks x
3 metric families) <= 3 minutes on 2 cores. Baselines measured in the same run:

- fit: the same Levenberg-Marquardt fit as one `fit_batched` call (B = 1: no Lightning, logging,
  figure or checkpoint; the same iterations), so the ratio is the cost of the framework around the solver;
- grid: the ideal time, 48 in-process fits (median fit time of each family and robot) spread
  over the jobs with no process start-up, so the ratio is the sweep's overhead.

    python scripts/bench_training.py [--repeats 5] [--jobs 2] [--skip-grid] [--out DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.cli.train import CONFIG_PACKAGE, DATASETS_PACKAGE, run
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.lightning import PreferenceDataModule

DATASETS = ("planar3_sim", "jaco7_sim")
FAMILIES = ("euclidean", "diagonal", "full")
CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
TASKS = ("contraction", "expansion")


def _config(*overrides: str):
    with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
        return compose("config", overrides=["trainer.enable_progress_bar=false", *overrides])


def bare_fit(dataset: str, family: str, cfg) -> float:
    """Seconds for the same fit without Lightning: load, then one `fit_batched` call (B = 1) with the run's
    solver tolerances and iteration budget (trainer.max_epochs: one iteration per epoch)."""
    start = time.perf_counter()
    datamodule = PreferenceDataModule(cfg.dataset.path, cfg.criterion, cfg.task)
    robot = robots.load(datamodule.robot_name)
    batch = datamodule.train_dataset.batch()
    fit_batched(
        family,
        robot.dof,
        batch["start"],
        batch["choices"],
        batch["probs"][None],
        continuous=robot.continuous.tolist(),
        max_iter=cfg.trainer.max_epochs,
        tolerance_grad=cfg.solver.tolerance_grad,
        tolerance_change=cfg.solver.tolerance_change,
        gradient_tolerance=cfg.solver.gradient_tolerance,
    )
    return time.perf_counter() - start


def time_fits(repeats: int, work: Path) -> dict[tuple[str, str], tuple[float, float]]:
    """Median wall seconds of `metriclearn.cli.train.run` (TensorBoard, figure, checkpoint included) and of the bare fit."""
    results = {}
    cases = [(d, f) for d in DATASETS for f in FAMILIES]
    for dataset, family in tqdm(cases, desc="single fits"):
        cfg = _config(f"dataset={dataset}", f"metric={family}")
        fit = []
        with contextlib.redirect_stdout(io.StringIO()):  # each run prints its metric
            run(cfg, work / f"{dataset}-{family}-warm-up")  # first-call costs (lazy imports, fonts) are not per fit
            for k in range(repeats):
                start = time.perf_counter()
                run(cfg, work / f"{dataset}-{family}-{k}")
                fit.append(time.perf_counter() - start)
        bare = [bare_fit(dataset, family, cfg) for _ in range(repeats)]
        results[(dataset, family)] = (statistics.median(fit), statistics.median(bare))
    return results


def time_grid(jobs: int, out: Path) -> float:
    """Wall seconds of the 48-run sweep through the console script on the joblib launcher."""
    script = shutil.which("metriclearn-train")
    command = [script] if script else [sys.executable, "-m", "metriclearn.cli.train"]
    command += [
        "-m",
        f"dataset={','.join(DATASETS)}",
        f"metric={','.join(FAMILIES)}",
        f"criterion={','.join(CRITERIA)}",
        f"task={','.join(TASKS)}",
        "hydra/launcher=joblib",
        f"hydra.launcher.n_jobs={jobs}",
        f"hydra.sweep.dir={out}",
        "trainer.enable_progress_bar=false",
    ]
    print("$ metriclearn-train " + " ".join(command[command.index("-m", 1 if script else 3) :]), flush=True)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="fits per case for the median")
    parser.add_argument("--jobs", type=int, default=2, help="joblib workers for the grid")
    parser.add_argument("--skip-grid", action="store_true", help="only time single fits")
    parser.add_argument("--out", type=Path, default=None, help="keep the grid's sweep directory here")
    args = parser.parse_args()
    print(
        f"torch {torch.__version__}, {os.cpu_count()} CPUs, one torch thread per fit, datasets in {resources.files(DATASETS_PACKAGE)}"
    )
    torch.set_num_threads(1)  # as metriclearn-train runs (conf: threads=1), for the bare fit too
    with tempfile.TemporaryDirectory() as tmp:
        fits = time_fits(args.repeats, Path(tmp))
    print("\none fit (median wall s; target <= 2 s)  run()   fit_batched   ratio")
    for (dataset, family), (fit, bare) in fits.items():
        print(f"  {dataset:12s} {family:10s}            {fit:6.3f}   {bare:8.4f}    {fit / bare:6.1f}x")
    worst = max(fit for fit, _ in fits.values())
    print(f"  slowest fit {worst:.3f} s: {'meets' if worst <= 2.0 else 'MISSES'} the 2 s target")
    if args.skip_grid:
        return
    sweep = args.out or Path(tempfile.mkdtemp(prefix="metriclearn-grid-"))
    wall = time_grid(args.jobs, sweep)
    n = len(DATASETS) * len(FAMILIES) * len(CRITERIA) * len(TASKS)
    ideal = sum(fits[(d, f)][0] for d in DATASETS for f in FAMILIES) * len(CRITERIA) * len(TASKS) / args.jobs
    print(
        f"\ngrid: {n} runs in {wall:.1f} s wall on {args.jobs} jobs (target <= 180 s: {'meets' if wall <= 180 else 'MISSES'}); "
        f"ideal {ideal:.1f} s, ratio {wall / ideal:.2f}x"
    )
    print(f"sweep directory: {sweep}  (python scripts/summarize_sweep.py {sweep})")


if __name__ == "__main__":
    main()
