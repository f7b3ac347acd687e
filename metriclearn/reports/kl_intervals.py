"""A sweep's KL as bars with 95% intervals, and its learned matrices, for `metriclearn.plots.kl_bars_figure` and the report.

From the jobs of `metriclearn.reports.sweep_summary.load_jobs`:

- training and cv jobs (the tabled ones) give the training KL of the Euclidean metric and of
  each learned family (bars ``Euclidean`` and the family's column label);
- bootstrap jobs (``metriclearn-evaluate evaluation=bootstrap``) give those bars their interval:
  the replicates' percentiles of ``kl_train_euclidean`` and ``kl_train_learned`` in
  ``replicates.csv`` at the run's confidence. A bootstrap whose cell no training or cv job has
  gives the bars itself, at the replicates' median (a note says so);
- cv jobs add ``held-out <family>`` and ``held-out fair Euclidean`` bars, with a normal interval
  of +-1.96 standard errors of the summed held-out KL (from ``cv.json``'s per-question KLs).

>>> bars, notes = sweep_bars([])
>>> list(bars.columns), notes
(['robot', 'criterion', 'task', 'bar', 'kl', 'lower', 'upper'], [])
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import percentile_intervals
from metriclearn.reports.sweep_summary import Job, column_label

__all__ = ["NORMAL_95", "learned_matrices", "start_matrices", "sweep_bars"]

NORMAL_95 = 1.959963984540054  # the standard normal's 97.5% quantile


def _cell(record: dict) -> tuple[str, str, str]:
    return record["robot"], record["criterion"], record["task"] or "both"


def _read(job: Job, name: str, expected: str):
    path = job.folder / name
    try:
        return pd.read_csv(path) if name.endswith(".csv") else json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise MetricLearnError(f"{path}: expected {expected} ({exc})") from None


def sweep_bars(jobs: Sequence[Job]) -> tuple[pd.DataFrame, list[str]]:
    """The bars (columns of `metriclearn.plots.kl_bars.BAR_COLUMNS`) and notes on where their intervals come from."""
    bars = _Bars()
    for job in jobs:
        if job.tabled:
            bars.add_training(job)
    for job in jobs:
        if job.tabled and job.record.get("evaluation") == "cv":
            bars.add_heldout(job)
    for job in jobs:
        r = job.record
        if r is not None and r.get("evaluation") == "bootstrap" and not job.problems:
            bars.add_bootstrap(job)
    return bars.frame(), bars.notes


@dataclass
class _Bars:
    """The bars found so far, by (robot, criterion, task, bar label), the first found of each kept; the notes."""

    bars: dict[tuple[str, str, str, str], dict] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def put(self, cell: tuple[str, str, str], label: str, kl, lower=math.nan, upper=math.nan) -> None:
        self.bars.setdefault(
            (*cell, label),
            {
                "robot": cell[0],
                "criterion": cell[1],
                "task": cell[2],
                "bar": label,
                "kl": kl,
                "lower": lower,
                "upper": upper,
            },
        )

    def add_training(self, job: Job) -> None:
        """A tabled job's training KL of the Euclidean and the learned metric."""
        r, cell = job.record, _cell(job.record)
        self.put(cell, "Euclidean", r.get("kl_euclidean", r.get("kl_train_euclidean")))
        self.put(cell, column_label(r), r.get("kl_learned", r.get("kl_train_learned")))

    def add_heldout(self, job: Job) -> None:
        """A cv job's held-out KL of the learned and the fair Euclidean metric, +-1.96 standard errors."""
        r, cell = job.record, _cell(job.record)
        per_question = _read(job, "cv.json", "the cv.json of metriclearn-evaluate evaluation=cv")[
            "heldout_kl_per_question"
        ]
        for method, label in (
            ("learned", f"held-out {column_label(r)}"),
            ("fair_euclidean", "held-out fair Euclidean"),
        ):
            kl = np.asarray(per_question[method], dtype=np.float64)
            se = kl.std(ddof=1) * math.sqrt(len(kl)) if len(kl) > 1 else math.nan
            self.put(cell, label, float(kl.sum()), kl.sum() - NORMAL_95 * se, kl.sum() + NORMAL_95 * se)
        self.notes.append(
            f"{job.folder}: held-out bars of {' '.join(cell)} {column_label(r)}, +-1.96 standard errors over questions"
        )

    def add_bootstrap(self, job: Job) -> None:
        """A bootstrap job's percentile intervals on the training bars of its cell (the bars themselves, at the
        replicates' median, where no training job gave them)."""
        r = job.record
        cell, confidence = _cell(r), float(r.get("confidence", 0.95))
        replicates = _read(job, "replicates.csv", "the replicates.csv of metriclearn-evaluate evaluation=bootstrap")
        keys = {"kl_train_euclidean": "Euclidean", "kl_train_learned": column_label(r)}
        missing = [key for key in keys if key not in replicates]
        if missing:
            raise MetricLearnError(
                f"{job.folder / 'replicates.csv'} has no columns {missing}; expected a bootstrap's replicates"
            )
        # the estimates are the training jobs' (below); percentile_intervals is asked for the bounds only
        intervals = percentile_intervals(dict.fromkeys(keys, math.nan), replicates, confidence).set_index("quantity")
        for key, label in keys.items():
            lower, upper = intervals.loc[key, "lower"], intervals.loc[key, "upper"]
            bar = self.bars.get((*cell, label))
            if bar is None:
                self.put(cell, label, float(replicates[key].median()), lower, upper)
                self.notes.append(
                    f"{job.folder}: no training job of {' '.join(cell)} {label}; its bar is the bootstrap replicates' median"
                )
            else:
                bar.update(lower=lower, upper=upper)
        self.notes.append(
            f"{job.folder}: {confidence:.0%} bootstrap intervals ({len(replicates)} replicates) on the training bars "
            f"of {' '.join(cell)} {column_label(r)}"
        )

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(
            list(self.bars.values()), columns=["robot", "criterion", "task", "bar", "kl", "lower", "upper"]
        )


def learned_matrices(jobs: Sequence[Job]) -> dict[str, list[tuple[str, list[list[float]], list[str]]]]:
    """Per robot, (title, M, joint names) of every tabled job's learned metric (cv jobs' from cv.json), Euclidean left
    out, and mixture runs too (no single metric: the report draws their components apart)."""
    found: dict[str, list] = {}
    for job in jobs:
        r = job.record
        if not job.tabled or r["metric"] in ("euclidean", "mixture"):
            continue
        matrix = r.get("matrix") or _read(job, "cv.json", "the cv.json of metriclearn-evaluate evaluation=cv")["matrix"]
        title = f"{r['criterion']} {r['task'] or 'both'}\n{column_label(r)}" + (
            " (cv)" if r.get("evaluation") == "cv" else ""
        )
        found.setdefault(r["robot"], []).append((title, matrix, r["joint_names"]))
    return found


def start_matrices(jobs: Sequence[Job]) -> list[tuple[str, list[tuple[str, list[list[float]]]], list[str]]]:
    """(title, [(start label, M)], joint names) of every tabled conditional cv job: its fit's M at the reference
    starts (cv.json's ``matrices_at_starts``; its learned metric in `learned_matrices` is their mean over the
    questions' starts)."""
    found = []
    for job in jobs:
        r = job.record
        if not job.tabled or r["metric"] != "conditional" or r.get("evaluation") != "cv":
            continue
        at = _read(job, "cv.json", "the cv.json of metriclearn-evaluate evaluation=cv").get("matrices_at_starts") or {}
        if at:
            title = f"{r['robot']} {r['criterion']} {r['task'] or 'both'} {column_label(r)} ({job.folder.name})"
            found.append((title, list(at.items()), r["joint_names"]))
    return found
