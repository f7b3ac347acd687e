"""Check that a change keeps the benchmarks' answers and speed: an earlier revision against this tree.

    python scripts/compare_revisions.py BASE [--rounds 4] [--skip-training]

BASE (a commit) is checked out into a temporary git worktree. The two trees then take turns
(base, this tree, base, this tree, ...) running the same work in fresh processes, each with its
own package on the path:

- projection: the benchmark's problem sets (`bench_projection.random_problems`, seed 0: 20,000
  planar3 and 2,000 jaco7 problems) through `metriclearn.project` with its defaults, timed;
- training: the paper's 48-run grid through `metriclearn-train -m` on joblib, timed; every
  run's metrics.json is kept;
- evaluation: `metriclearn-evaluate` on the planar3 full naturalness contraction cell, cross-validated
  and with a 20-replicate participant bootstrap; every number of its JSON and CSV files is kept.

Alternating, in the order base, this tree, this tree, base, base, ..., keeps the comparison fair
on a machine whose speed drifts. The report gives each
round's seconds, the ratios of the medians and of the fastest runs (a busy machine only
slows a run down), and compares the answers: per projection field, whether
they are bit-identical or how many entries differ by more than 1e-12 (and the largest
difference); per training run, the largest difference of M, the KLs and the other numbers of
metrics.json (keys that exist in only one revision are listed, not compared).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import torch

ROOT = Path(__file__).resolve().parents[1]
PROJECTION_SIZES = {"planar3": 20000, "jaco7": 2000}
#: The evaluations compared (the value of their first override names the run folder).
EVALUATIONS = (["evaluation=cv"], ["evaluation=bootstrap", "evaluation.replicates=20", "evaluation.chunk=20"])
GRID = [
    "dataset=planar3_sim,jaco7_sim",
    "metric=euclidean,diagonal,full",
    "criterion=naturalness,similarity,closeness,predictability",
    "task=contraction,expansion",
]
#: Runs one tree's projections (argv: its root, the problems file, the output file).
PROJECTION_RUNNER = """
import sys, time, torch
root, problems, out = sys.argv[1:4]
sys.path.insert(0, root)
import metriclearn
from metriclearn.constraints import EndEffectorPosition
assert metriclearn.__file__.startswith(root), metriclearn.__file__
torch.set_num_threads(2)
answers = {}
for name, (M, q_start, target) in torch.load(problems).items():
    robot = metriclearn.robots.load(name)
    start = time.perf_counter()
    result = metriclearn.project(robot, M, q_start, EndEffectorPosition(target))
    answers[name + " seconds"] = time.perf_counter() - start
    answers[name] = dict(vars(result))
torch.save(answers, out)
"""


def write_problems(path: Path) -> None:
    """The benchmark's problem sets, made by this tree's bench_projection, for both trees to solve."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import bench_projection

    from metriclearn import robots

    torch.save(
        {name: bench_projection.random_problems(robots.load(name), n, 0) for name, n in PROJECTION_SIZES.items()}, path
    )


def run_projections(tree: Path, problems: Path, out: Path) -> dict:
    environment = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run(
        [sys.executable, "-c", PROJECTION_RUNNER, str(tree), str(problems), str(out)],
        check=True,
        env=environment,
        cwd=tree,
    )
    return torch.load(out)


def entry_point(tree: Path, name: str) -> str:
    """The module of a command line in `tree`: metriclearn.cli.NAME since the package layout, metriclearn.NAME before."""
    return (
        f"metriclearn.cli.{name}" if (tree / "metriclearn" / "cli" / f"{name}.py").exists() else f"metriclearn.{name}"
    )


def run_grid(tree: Path, sweep: Path) -> float:
    environment = {**os.environ, "PYTHONPATH": str(tree)}
    # its own configs: an editable install would otherwise supply this tree's as metriclearn.conf
    command = [
        sys.executable,
        "-m",
        entry_point(tree, "train"),
        f"--config-path={tree / 'conf'}",
        "-m",
        *GRID,
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep}",
        "trainer.enable_progress_bar=false",
    ]
    start = time.perf_counter()
    subprocess.run(command, check=True, env=environment, cwd=tree, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def run_evaluations(tree: Path, folder: Path) -> dict[str, torch.Tensor]:
    """Every number of the evaluations' JSON and CSV files, keyed by file and field."""
    environment = {**os.environ, "PYTHONPATH": str(tree)}
    for evaluation in EVALUATIONS:
        subprocess.run(
            [
                sys.executable,
                "-m",
                entry_point(tree, "evaluate"),
                f"--config-path={tree / 'conf'}",
                *evaluation,
                "progress=false",
                f"hydra.run.dir={folder / evaluation[0].split('=')[1]}",
            ],
            check=True,
            env=environment,
            cwd=tree,
            stdout=subprocess.DEVNULL,
        )
    numbers = {}
    for file in sorted(folder.rglob("*.json")):
        flat = pd.json_normalize(json.loads(file.read_text())).iloc[0].to_dict()
        numbers |= {
            f"{file.relative_to(folder)} {key}": n for key, value in flat.items() if (n := _numbers(value)) is not None
        }
    for file in sorted(folder.rglob("*.csv")):
        frame = pd.read_csv(file).select_dtypes("number")
        numbers |= {
            f"{file.relative_to(folder)} {column}": torch.tensor(frame[column].to_numpy(), dtype=torch.float64)
            for column in frame
        }
    return numbers


def compare_evaluations(old: dict, new: dict) -> list[str]:
    shared = [key for key in old if key in new and old[key].shape == new[key].shape]
    lines = [f"evaluation: {len(shared)} numeric fields in both, {len(set(old) ^ set(new))} in one only"]
    lines += [f"  {compare_tensors(key, old[key], new[key])}" for key in shared if not torch.equal(old[key], new[key])]
    lines.append("  every other shared field bit-identical")
    return lines


def compare_tensors(label: str, old: torch.Tensor, new: torch.Tensor) -> str:
    if torch.equal(old, new):
        return f"{label}: bit-identical"
    if not old.is_floating_point():
        return f"{label}: {int((old != new).sum())} of {old.numel()} differ"
    both = torch.isfinite(old) & torch.isfinite(new)
    gap = (old - new).abs()[both]
    worst = float(gap.max()) if gap.numel() else 0.0
    finite = int((torch.isfinite(old) != torch.isfinite(new)).sum())
    return f"{label}: {int((gap > 1e-12).sum())} of {old.numel()} differ by > 1e-12 (largest {worst:.2e})" + (
        f", {finite} finite in one only" if finite else ""
    )


def compare_projections(old: dict, new: dict) -> list[str]:
    lines = []
    for name in PROJECTION_SIZES:
        lines.append(f"projection {name}:")
        lines += [f"  {compare_tensors(key, old[name][key], new[name][key])}" for key in old[name] if key in new[name]]
    return lines


def _numbers(value) -> torch.Tensor | None:
    try:
        return torch.tensor(value, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        return None


def compare_grids(old: Path, new: Path) -> list[str]:
    def records(sweep: Path) -> dict:
        found = {}
        for file in sweep.rglob("metrics.json"):
            record = json.loads(file.read_text())
            found[tuple(sorted(record["overrides"]))] = record
        return found

    before, after = records(old), records(new)
    lines = [f"training: {len(before)} runs before, {len(after)} after"]
    worst: dict[str, tuple[float, float]] = {}  # field -> largest absolute and relative difference
    only = set()
    for key in sorted(set(before) & set(after)):
        a, b = before[key], after[key]
        only |= set(a) ^ set(b)
        for field in set(a) & set(b):
            x, y = _numbers(a[field]), _numbers(b[field])
            if x is not None and y is not None and x.shape == y.shape and x.numel():
                gap = (x - y).abs()
                relative = gap / torch.maximum(x.abs(), y.abs()).clamp_min(1e-300)
                old_gap, old_relative = worst.get(field, (0.0, 0.0))
                worst[field] = (max(old_gap, float(gap.max())), max(old_relative, float(relative.max())))
            elif a[field] != b[field] and field not in ("dataset", "checkpoint"):
                worst[field] = (float("nan"), float("nan"))
    lines += [
        f"  {field}: largest difference {gap:.3g} (relative {relative:.3g})"
        for field, (gap, relative) in sorted(worst.items())
        if gap != 0.0
    ]
    lines.append(f"  every other shared number bit-identical; keys in one revision only: {sorted(only) or 'none'}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("base", help="the earlier revision (a commit or ref)")
    parser.add_argument("--rounds", type=int, default=4, help="alternating rounds of base and this tree")
    parser.add_argument("--skip-training", action="store_true", help="only the projection problem sets")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="metriclearn-compare-") as tmp:
        work = Path(tmp)
        base = work / "base"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.base],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        try:
            trees = {"base": base, "this tree": ROOT}
            seconds = {(label, what): [] for label in trees for what in ("planar3", "jaco7", "grid")}
            answers, sweeps, evaluations = {}, {}, {}
            problems = work / "problems.pt"
            write_problems(problems)
            for round_ in range(args.rounds):
                # base first in even rounds, this tree first in odd ones: a drift of the machine's speed cancels
                for label, tree in list(trees.items())[:: 1 if round_ % 2 == 0 else -1]:
                    answers[label] = run_projections(tree, problems, work / f"{label}-{round_}.pt")
                    for name in PROJECTION_SIZES:
                        seconds[label, name].append(answers[label][name + " seconds"])
                    if not args.skip_training:
                        sweeps[label] = work / f"grid-{label.replace(' ', '-')}-{round_}"
                        seconds[label, "grid"].append(run_grid(tree, sweeps[label]))
                        evaluations[label] = run_evaluations(
                            tree, work / f"evaluate-{label.replace(' ', '-')}-{round_}"
                        )
                    print(
                        f"round {round_ + 1} {label}: "
                        + ", ".join(
                            f"{what} {seconds[label, what][-1]:.2f} s"
                            for what in ("planar3", "jaco7", "grid")
                            if seconds[label, what]
                        ),
                        flush=True,
                    )
            for what in ("planar3", "jaco7", "grid"):
                if seconds["base", what]:
                    before, after = seconds["base", what], seconds["this tree", what]
                    print(
                        f"{what}: median {statistics.median(before):.2f} s before, {statistics.median(after):.2f} s after "
                        f"(ratio {statistics.median(after) / statistics.median(before):.2f}); "
                        f"fastest {min(before):.2f} s and {min(after):.2f} s (ratio {min(after) / min(before):.2f})"
                    )
            print("\n".join(compare_projections(answers["base"], answers["this tree"])))
            if sweeps:
                print("\n".join(compare_grids(sweeps["base"], sweeps["this tree"])))
                print("\n".join(compare_evaluations(evaluations["base"], evaluations["this tree"])))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=True)


if __name__ == "__main__":
    main()
