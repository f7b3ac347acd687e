"""Power analysis: how many participants recover a planted metric, per family and number of questions.

    python scripts/power.py --robot planar3 --criterion naturalness --task contraction \\
        --planted ground_truth --families full,diagonal --participants 5,10,20,50,100,200,500,1000 \\
        --questions 18,36,72,200 --replicates 50 --seed 0 --out power/planar3

plants a metric (``ground_truth``: the population metric recorded in the dataset's
metadata.yaml for the criterion and task; or a file: a run's metrics.json, a JSON matrix, a
.npy or a text matrix), simulates `replicates` studies per grid cell with the dataset's recorded
simulation settings (beta, lapse, participant variation; each can be overridden), fits each
family (`metriclearn.evaluation.recovery.recovery_table`) and writes

- DIR/power.csv: the table, one row per (participants, questions, family), each cell's rows
  appended (flushed and fsynced) as soon as it is fitted, so an interrupted run keeps every
  finished cell;
- DIR/power.png: alignment against participants (`metriclearn.plots.recovery_figure`);
- DIR/settings.json: the command, the planted metric and the simulation settings;

and prints the table and the participants needed for alignment 0.95 and 0.99 per family at
``--at-questions`` (default 36), read from the 2.5% percentile (97.5% of studies reach it) and
from the mean.

Time on one thread (the shared two-core development machine, other work running), the grid
above (8 participant counts x 4 question counts x 2 families): with the default 20 replicates,
planar3 naturalness contraction 47 s of CPU (1.8 min wall) and jaco7 naturalness expansion
3.4 min of CPU (5.5 min wall); with 50 replicates 53 s and 4.8 min of CPU. Generating the 200
questions takes 9 s (planar3) and 40 s (jaco7, IK); jaco7's 28-parameter full fits take the
rest. 20 replicates put the 2.5% percentile near the smallest of 20 studies, so its
"participants needed" comes out up to one grid step more cautious than with 50.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.fit_claims import paper_claims
from metriclearn.evaluation.recovery import participants_needed, planted_claims, recorded_simulation, recovery_table
from metriclearn.plots import recovery_figure, save_png

TABLE, FIGURE, SETTINGS = "power.csv", "power.png", "settings.json"


def _ints(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated integers, e.g. 5,10,20") from None


def _df(text: str) -> int | str:
    """An integer, or 'none' (everyone the population correlations); not given: the dataset's."""
    if text.lower() in ("none", "null"):
        return "none"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer or none") from None


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="planar3", choices=sorted(robots.ROBOTS))
    parser.add_argument("--criterion", default="naturalness")
    parser.add_argument("--task", default="contraction", choices=["contraction", "expansion"])
    parser.add_argument(
        "--planted",
        default="ground_truth",
        help="'ground_truth' (the dataset's population metric) or a metrics.json / .json / .npy / text matrix",
    )
    parser.add_argument(
        "--dataset",
        type=Path,
        help="dataset whose metadata.yaml gives the ground truth and the simulation "
        "settings (default: the shipped <robot>_sim)",
    )
    parser.add_argument("--families", default="full,diagonal", help="comma-separated metric families")
    parser.add_argument("--participants", type=_ints, default=[5, 10, 20, 50, 100, 200, 500, 1000])
    parser.add_argument("--questions", type=_ints, default=[18, 36, 72, 200])
    parser.add_argument(
        "--replicates", type=int, default=20, help="studies per cell (the numbers in docs/evaluation.md: 50)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beta", type=float, help="default: the dataset's simulation")
    parser.add_argument("--lapse", type=float, help="default: the dataset's simulation")
    parser.add_argument(
        "--euclidean-share", type=float, help="share of Euclidean-minded participants; default: the dataset's"
    )
    parser.add_argument("--cost-log-sd", type=float, help="default: the dataset's simulation")
    parser.add_argument("--correlation-df", type=_df, help="an integer or none; default: the dataset's")
    parser.add_argument("--claim", action="append", default=[], help="a further claim to check (repeatable)")
    parser.add_argument(
        "--at-questions", type=int, default=36, help="questions at which to answer 'participants needed'"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, required=True, help="folder for power.csv, power.png, settings.json")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing power.csv")
    parser.add_argument("--no-progress", action="store_true")
    return parser.parse_args(argv)


def read_matrix(path: Path) -> torch.Tensor:
    """A (d, d) matrix from a run's metrics.json (key 'matrix'), a JSON list of rows, a .npy or a text file."""
    try:
        if path.suffix == ".json":
            record = json.loads(path.read_text())
            values = record["matrix"] if isinstance(record, dict) else record
        elif path.suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        else:
            text = path.read_text()
            values = np.loadtxt(path, delimiter="," if "," in text else None, ndmin=2)
        return torch.tensor(np.asarray(values, dtype=np.float64), dtype=torch.float64)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MetricLearnError(
            f"--planted {str(path)!r}: expected 'ground_truth', a metrics.json with a 'matrix' key, "
            f"a JSON list of rows, a .npy or a text matrix ({type(exc).__name__}: {exc})"
        ) from None


def simulation_settings(args: argparse.Namespace, metadata: dict[str, Any]) -> dict[str, Any]:
    """beta, lapse, cost_log_sd, correlation_df, euclidean_share: given on the command line, else the dataset's recorded ones."""
    return recorded_simulation(
        metadata,
        args.criterion,
        args.task,
        beta=args.beta,
        lapse=args.lapse,
        cost_log_sd=args.cost_log_sd,
        correlation_df=args.correlation_df,
        euclidean_share=args.euclidean_share,
    )


def planted_metric(args: argparse.Namespace, metadata: dict[str, Any], dataset: Path) -> torch.Tensor:
    if args.planted != "ground_truth":
        return read_matrix(Path(args.planted))
    try:
        return torch.tensor(
            metadata["ground_truth"]["populations"][args.criterion][args.task]["metric"], dtype=torch.float64
        )
    except (KeyError, TypeError):
        raise MetricLearnError(
            f"{dataset}/metadata.yaml has no ground_truth.populations.{args.criterion}.{args.task}.metric; "
            "expected a simulated dataset of that criterion and task, or --planted FILE"
        ) from None


class CellWriter:
    """Appends each finished cell's rows to power.csv, flushed and fsynced, the header with the first."""

    def __init__(self, path: Path):
        self.path, self.first = path, True
        path.write_text("")

    def __call__(self, rows: pd.DataFrame) -> None:
        with self.path.open("a", newline="") as file:
            rows.to_csv(file, header=self.first, index=False)
            file.flush()
            os.fsync(file.fileno())
        self.first = False


def answer(table: pd.DataFrame, at: int) -> str:
    """'participants needed' at `at` questions (or the nearest in the grid), by the lower bound and the mean."""
    grid = sorted(set(table["questions"]))
    used = min(grid, key=lambda q: (abs(q - at), q))
    low, mean = (participants_needed(table, used, statistic=s) for s in ("low", "mean"))
    largest = int(table["participants"].max())
    lines = [
        f"participants needed for alignment 0.95 and 0.99 at {used} questions"
        + ("" if used == at else f" (nearest in the grid to {at})")
        + ":",
        f"{'family':<10} {'alignment':>9}  {'2.5% percentile >= it':>22}  {'mean >= it':>12}",
    ]
    for (_, a), (_, b) in zip(low.iterrows(), mean.iterrows()):
        fmt = lambda n: f"{n}" if n is not None and not pd.isna(n) else f"not reached (<= {largest})"  # noqa: E731
        lines.append(
            f"{a['family']:<10} {a['threshold']:>9g}  {fmt(a['participants']):>22}  {fmt(b['participants']):>12}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> pd.DataFrame:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    robot = robots.load(args.robot)
    dataset = args.dataset or Path(str(resources.files("metriclearn.datasets") / f"{args.robot}_sim"))
    metadata = load_dataset(dataset).metadata
    if metadata.get("robot") != robot.name:
        raise MetricLearnError(
            f"--dataset {str(dataset)!r} is for robot {metadata.get('robot')!r}; expected {robot.name!r}"
        )
    planted = planted_metric(args, metadata, dataset)
    settings = simulation_settings(args, metadata)
    families = [f.strip() for f in args.families.split(",") if f.strip()]
    args.out.mkdir(parents=True, exist_ok=True)
    if (args.out / TABLE).exists() and not args.overwrite:
        raise MetricLearnError(f"{args.out / TABLE} exists; expected a new folder, or --overwrite to replace it")
    kept = planted_claims(planted, robot, args.task, args.criterion, args.claim)
    dropped = [c for c in paper_claims(robot.name, args.task, args.criterion) if c not in kept]
    (args.out / SETTINGS).write_text(
        json.dumps(
            {
                "command": shlex.join(["python", "scripts/power.py", *argv]),
                "robot": robot.name,
                "criterion": args.criterion,
                "task": args.task,
                "dataset": str(dataset),
                "planted": planted.tolist(),
                "families": families,
                "participants": args.participants,
                "questions": args.questions,
                "replicates": args.replicates,
                "seed": args.seed,
                "simulation": settings,
                "claims": kept,
                "paper_claims_not_checked": dropped,
            },
            indent=2,
        )
        + "\n"
    )
    table = recovery_table(
        robot,
        planted,
        families,
        args.participants,
        args.questions,
        args.replicates,
        args.seed,
        task=args.task,
        criterion=args.criterion,
        claims=args.claim,
        threads=args.threads,
        progress=not args.no_progress,
        on_cell=CellWriter(args.out / TABLE),
        **settings,
    )
    save_png(
        recovery_figure(table, title=f"{robot.name} {args.criterion} {args.task}: recovery of the planted metric"),
        args.out / FIGURE,
    )
    with pd.option_context("display.width", 250, "display.max_columns", None, "display.float_format", "{:.4f}".format):
        print(table.to_string(index=False))
    print(
        f"\nsimulation: {settings}; paper claims not checked (about the evaluation, or false of the planted metric): "
        f"{dropped or 'none'}"
    )
    print(answer(table, args.at_questions))
    print(f"\nwrote {args.out / TABLE}, {args.out / FIGURE}, {args.out / SETTINGS}")
    return table


if __name__ == "__main__":
    try:
        main()
    except MetricLearnError as exc:  # the project's command-line convention: the message alone, exit code 2
        print(" ".join(str(exc).splitlines()), file=sys.stderr, flush=True)
        raise SystemExit(2) from None
