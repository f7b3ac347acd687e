"""The start-dependence experiment (the paper's Fig. "constantproblems"): one constant metric for every start?

    python scripts/start_dependence.py --out start_dependence/ [--questions 150] [--draws 3] [--beta 2] [--seed 0] [--family full]

For jaco7 starts in three bands of the shoulder yaw (joint_3 near 0, pi/2 and pi), participants
who judge visual similarity by how far the arm's points move answer "elbow at 90 degrees"
questions (`metriclearn.analysis.start_dependence`). A full metric is fitted per band and one to
all bands; each is scored on every band's held-out questions. Writes heldout.csv, summary.csv,
metrics.json and the figures (`metriclearn.reports.start_dependence_report`) and prints the
summary.

Bad arguments are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from metriclearn.errors import command_line_errors
from metriclearn.reports.start_dependence_report import StartDependenceRun, write_start_dependence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="folder to write (created)")
    parser.add_argument("--questions", type=int, default=150, help="questions per band (half train, half held out)")
    parser.add_argument("--draws", type=int, default=3, help="independent draws of questions")
    parser.add_argument("--beta", type=float, default=2.0, help="visual-similarity rationality, 1/m^2")
    parser.add_argument("--step", type=float, default=0.6, help="sd of the choices' joint steps, rad")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--family", default="full", help="metric family fitted per band (full, diagonal)")
    args = parser.parse_args()
    run = StartDependenceRun(args.questions, args.draws, args.beta, args.step, args.seed, args.family)
    with command_line_errors():
        table = write_start_dependence(run, args.out)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
