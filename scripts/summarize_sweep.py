"""Summarise a `metriclearn-train -m` or `metriclearn-evaluate -m evaluation=cv` sweep in the layout of the paper's
Tables I and II, reporting every job.

Each job folder (``.hydra/`` or a ``metrics.json``) under SWEEP_DIR is checked from its files
(complete, current, intact, converged: `metriclearn.reports.sweep_summary`). Per robot it prints a
markdown table with one row per (criterion, task) and the summed KL divergence of the Euclidean
metric and of each learned metric family (not-converged runs marked ``*``), from the complete,
current and intact jobs, and saves it as ``kl_table_<robot>.csv``; cv jobs add the held-out
columns. Then every job that has a problem, with the problem. Evaluations without a KL table
(bootstrap, recovery) are counted, not tabled. ``--strict`` exits with code 1 when any job has
a problem.

    python scripts/summarize_sweep.py multirun/2024-01-01/12-00-00 [--out DIR] [--strict]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from metriclearn.errors import command_line_errors
from metriclearn.reports.sweep_summary import (
    Job,
    column_label,
    find_jobs,
    inspect_job,
    kl_tables,
    load_jobs,
    records_frame,
    to_markdown,
)

__all__ = [
    "Job",
    "column_label",
    "find_jobs",
    "inspect_job",
    "kl_tables",
    "load_jobs",
    "main",
    "records_frame",
    "summarize",
    "to_markdown",
]


def main(argv: Sequence[str] | None = None) -> dict[str, pd.DataFrame]:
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
    args = parser.parse_args(argv)
    with command_line_errors():
        return summarize(args.sweep_dir, args.out, args.strict)


def summarize(sweep_dir: Path, out: Path | None, strict: bool) -> dict[str, pd.DataFrame]:
    """Print the tables and the jobs with problems, write the CSVs; SystemExit(1) under `strict` when a job has one."""
    jobs = load_jobs(sweep_dir)
    records = records_frame(jobs)
    tables = kl_tables(records) if len(records) else {}
    out = out or sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    for robot, table in tables.items():
        csv = out / f"kl_table_{robot}.csv"
        table.to_csv(csv)
        unconverged = records[(records.robot == robot) & ~records.converged.astype(bool)]
        marked = set(zip(unconverged.criterion, unconverged.task, unconverged.column))
        note = "\n\n\\* not converged" if marked else ""
        heldout = (
            " (training; held-out: each question scored by the fold that did not see it)"
            if any(c.startswith("held-out") for c in table.columns)
            else ""
        )
        print(
            f"## {robot}: summed KL divergence, Euclidean vs learned{heldout}\n\n{to_markdown(table, marked)}{note}\n\n(saved {csv})\n"
        )
    flagged = [job for job in jobs if job.problems]
    print(f"## jobs: {len(jobs)} found, {len(records)} in the tables, {len(flagged)} with problems")
    for job in flagged:
        print(f"- {job.folder}: {'; '.join(job.problems)}{'' if job.tabled else ' (not in the tables)'}")
    if strict and flagged:
        print(f"--strict: {len(flagged)} of {len(jobs)} jobs have problems", file=sys.stderr)
        raise SystemExit(1)
    return tables


if __name__ == "__main__":
    main()
