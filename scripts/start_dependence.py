"""The start-dependence experiment (the paper's Fig. "constantproblems"): one constant metric for every start?

    python scripts/start_dependence.py --out start_dependence/ [--questions 150] [--draws 3] [--beta 2] [--seed 0] [--family full]

For jaco7 starts in three bands of the shoulder yaw (joint_3 near 0, pi/2 and pi), participants
who judge visual similarity by how far the arm's points move answer "elbow at 90 degrees"
questions (`metriclearn.analysis.start_dependence`). A full metric is fitted per band and one to
all bands; each is scored on every band's held-out questions. Writes:

- ``heldout.csv``: draw, fit (a band or "pooled"), eval_region, kl (summed held-out KL), converged;
- ``summary.csv``: per quantity (`start_dependence.summarize`: each band's corr[joint_2, joint_4],
  the held-out KL with its own, the pooled and the worst other band's metric, the alignments between
  band metrics, the KL lost by the pooled metric) the mean and a 95% Student-t interval over draws;
- ``metrics.json``: the settings and every draw's fitted matrices;
- ``start_dependence.png`` / ``.pdf``: the band metrics' tiles and the held-out KL of each fit per band.

Bad arguments are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from metriclearn.analysis.start_dependence import REGIONS, start_dependence
from metriclearn.analysis.t_intervals import mean_interval
from metriclearn.errors import MetricLearnError, command_line_errors


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="folder to write (created)")
    parser.add_argument("--questions", type=int, default=150, help="questions per band (half train, half held out)")
    parser.add_argument("--draws", type=int, default=3, help="independent draws of questions")
    parser.add_argument("--beta", type=float, default=2.0, help="visual-similarity rationality, 1/m^2")
    parser.add_argument("--step", type=float, default=0.6, help="sd of the choices' joint steps, rad")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--family", default="full", help="metric family fitted per band (full, diagonal)")
    return parser.parse_args(argv)


def summary_table(summary: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for column in summary.columns.drop("draw"):
        mean, low, high = mean_interval(summary[column].to_numpy(dtype=np.float64))
        rows.append({"quantity": column, "mean": mean, "lower": low, "upper": high})
    return pd.DataFrame(rows)


def figure(result, out: Path) -> None:
    from matplotlib.figure import Figure

    from metriclearn.plots import metric_grid, save_figure

    save_figure(metric_grid(list(result.metrics[0].items()), columns=4), out / "start_dependence_metrics")
    table = result.heldout.pivot_table(index="eval_region", columns="fit", values="kl", aggfunc="mean")
    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.add_subplot()
    width = 0.8 / len(table.columns)
    for k, fit in enumerate(table.columns):
        ax.bar(np.arange(len(table)) + k * width, table[fit], width, label=f"fitted on {fit}")
    ax.set_xticks(np.arange(len(table)) + 0.4 - width / 2, [f"held out: {r}" for r in table.index])
    ax.set_ylabel("summed held-out KL")
    ax.legend(fontsize=8)
    save_figure(fig, out / "start_dependence")


def main(argv: list[str] | None = None) -> pd.DataFrame:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    with command_line_errors():
        return run(args)


def run(args: argparse.Namespace) -> pd.DataFrame:
    result = start_dependence(
        "jaco7",
        REGIONS,
        args.questions,
        beta=args.beta,
        step=args.step,
        draws=args.draws,
        seed=args.seed,
        family=args.family,
    )
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MetricLearnError(f"--out {str(args.out)!r}: cannot create it ({exc.strerror})") from None
    result.heldout.to_csv(args.out / "heldout.csv", index=False)
    table = summary_table(result.summary)
    table.to_csv(args.out / "summary.csv", index=False)
    record = {
        "settings": vars(args) | {"out": str(args.out)},
        "regions": REGIONS,
        "metrics": [{fit: m.tolist() for fit, m in draw.items()} for draw in result.metrics],
    }
    (args.out / "metrics.json").write_text(json.dumps(record, indent=1))
    figure(result, args.out)
    print(table.to_string(index=False))
    return table


if __name__ == "__main__":
    main()
