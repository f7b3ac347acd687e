"""A sweep summarised in the layout of the paper's Tables I and II: per robot a CSV and a markdown table, every job
reported.

`summarize_sweep` checks each job folder (``.hydra/`` or a ``metrics.json``) from its files
(complete, current, intact, converged: `metriclearn.reports.sweep_summary`). Per robot it makes
a table with one row per (criterion, task) and the summed KL divergence of the Euclidean metric
and of each learned metric family (not-converged runs marked ``*``), from the complete, current
and intact jobs, and saves it as ``kl_table_<robot>.csv``; cv jobs add the held-out columns. A mixture run
(``metric=mixture``) is a column of its own, its KL that of the answer frequencies it predicts.
Then per robot the runs' log-likelihood per answer, with the mixtures' BIC, weights and betas
(`metriclearn.reports.likelihood_table`), saved as ``likelihood_table_<robot>.csv``.
Its text lists the tables, then every job that has a problem, with the problem. Evaluations
without a KL table (bootstrap, recovery) are counted, not tabled. ``scripts/summarize_sweep.py``
is its command line.

>>> summarize_sweep("no/such/sweep")
Traceback (most recent call last):
...
metriclearn.errors.MetricLearnError: sweep directory 'no/such/sweep' does not exist
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from metriclearn.reports.likelihood_table import likelihood_markdown, likelihood_tables
from metriclearn.reports.sweep_summary import Job, kl_tables, load_jobs, records_frame, to_markdown

__all__ = ["SweepSummary", "summarize_sweep"]


@dataclass(frozen=True)
class SweepSummary:
    """tables: robot -> its KL table; likelihoods: robot -> its likelihood table (`likelihood_tables`); jobs: every job found; tabled: how many are in the tables; text: the
    tables in markdown (each with the CSV it was saved to), then the jobs with problems."""

    tables: dict[str, pd.DataFrame]
    likelihoods: dict[str, pd.DataFrame]
    jobs: list[Job]
    tabled: int
    text: str

    @property
    def flagged(self) -> list[Job]:
        """The jobs with a problem (incomplete, stale, damaged or not converged)."""
        return [job for job in self.jobs if job.problems]


def _table_text(robot: str, table: pd.DataFrame, records: pd.DataFrame, csv: Path) -> str:
    unconverged = records[(records.robot == robot) & ~records.converged.astype(bool)]
    marked = set(zip(unconverged.criterion, unconverged.task, unconverged.column))
    note = "\n\n\\* not converged" if marked else ""
    heldout = (
        " (training; held-out: each question scored by the fold that did not see it)"
        if any(c.startswith("held-out") for c in table.columns)
        else ""
    )
    return (
        f"## {robot}: summed KL divergence, Euclidean vs learned{heldout}\n\n"
        f"{to_markdown(table, marked)}{note}\n\n(saved {csv})\n"
    )


def _likelihood_text(robot: str, table: pd.DataFrame, csv: Path) -> str:
    return (
        f"## {robot}: log-likelihood of the training answers per answer (nats; higher fits better), mixtures\n\n"
        f"{likelihood_markdown(table)}\n\n(saved {csv})\n"
    )


def summarize_sweep(sweep_dir: str | Path, out: str | Path | None = None) -> SweepSummary:
    """The sweep's tables, each written to `out` (default: the sweep directory) as ``kl_table_<robot>.csv``."""
    sweep_dir = Path(sweep_dir)
    jobs = load_jobs(sweep_dir)
    records = records_frame(jobs)
    tables = kl_tables(records) if len(records) else {}
    out = Path(out) if out is not None else sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    parts = []
    for robot, table in tables.items():
        csv = out / f"kl_table_{robot}.csv"
        table.to_csv(csv)
        parts.append(_table_text(robot, table, records, csv))
    likelihoods = likelihood_tables(jobs)
    for robot, table in likelihoods.items():
        csv = out / f"likelihood_table_{robot}.csv"
        table.to_csv(csv, index=False)
        parts.append(_likelihood_text(robot, table, csv))
    flagged = [job for job in jobs if job.problems]
    parts.append(f"## jobs: {len(jobs)} found, {len(records)} in the tables, {len(flagged)} with problems")
    parts += [
        f"- {job.folder}: {'; '.join(job.problems)}{'' if job.tabled else ' (not in the tables)'}" for job in flagged
    ]
    return SweepSummary(tables, likelihoods, jobs, len(records), "\n".join(parts))
