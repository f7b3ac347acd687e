"""Summarise a `metriclearn-train -m` or `metriclearn-evaluate -m evaluation=cv` sweep in the layout of the paper's
Tables I and II, reporting every job.

Prints, per robot, the markdown KL table of `metriclearn.reports.sweep_tables.summarize_sweep`
(saved as ``kl_table_<robot>.csv`` in --out, default SWEEP_DIR; a mixture run, ``metric=mixture``,
is a column of its own), per robot the runs' log-likelihood per answer with the mixtures' BIC,
weights and betas (``likelihood_table_<robot>.csv``), then every job that has a problem, with the
problem. ``--strict`` exits with code 1 when any job has a problem; a missing
sweep or an unwritable --out is one stderr line and exit code 2.

    python scripts/summarize_sweep.py multirun/2024-01-01/12-00-00 [--out DIR] [--strict]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from metriclearn.errors import command_line_errors
from metriclearn.reports.sweep_tables import summarize_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "sweep_dir", type=Path, help="a metriclearn-train -m or metriclearn-evaluate -m output directory"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="where to write kl_table_<robot>.csv (default: SWEEP_DIR)"
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="exit with code 1 when any job is incomplete, stale, damaged or not converged",
    )
    args = parser.parse_args()
    with command_line_errors():
        summary = summarize_sweep(args.sweep_dir, args.out)
    print(summary.text)
    if args.strict and summary.flagged:
        print(f"--strict: {len(summary.flagged)} of {len(summary.jobs)} jobs have problems", file=sys.stderr)
        raise SystemExit(1)


if __name__ == "__main__":
    main()
