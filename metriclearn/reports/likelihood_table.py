"""A sweep's runs side by side in nats per answer: single models and mixtures, with the mixtures' weights and betas.

Every tabled training run records the log-likelihood of its training answers per answer
(``log_likelihood_per_answer``: a single model with its own scale, beta = 1 for the paper's
normalization; a mixture's marginal likelihood), so runs with any number of groups on the same
cell compare directly (higher fits better; chance is -log m). `likelihood_tables` makes per robot
one row per such run: criterion, task, the run's column (`column_label`), the log-likelihood per
answer, BIC (mixtures; n/a for a single model), the components' weights and betas (a single
model: one component, weight 1 and beta = ||M||_F) and, where the dataset records who judged by
the Euclidean metric, the share classed as recorded and the estimated vs recorded Euclidean share.
Jobs without the key (evaluations, runs of earlier versions) are left out.

>>> from pathlib import Path
>>> from metriclearn.reports.sweep_summary import Job
>>> record = {"robot": "planar3", "criterion": "naturalness", "task": "contraction", "metric": "full",
...           "normalization": "frobenius", "log_likelihood_per_answer": -1.1, "matrix": [[1.0, 0.0], [0.0, 0.0]]}
>>> print(likelihood_markdown(likelihood_tables([Job(Path("a"), record, [], True)])["planar3"]))
| criterion | task | run | log-likelihood per answer | BIC | weights | betas | classed as recorded | Euclidean share (estimated / recorded) |
|---|---|---|---:|---:|---|---|---:|---|
| naturalness | contraction | full | -1.1000 | n/a | 1 | 1.000 | n/a | n/a |
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from metriclearn.reports.sweep_summary import PAPER_CRITERIA, PAPER_TASKS, Job, column_label

__all__ = ["LIKELIHOOD_COLUMNS", "likelihood_markdown", "likelihood_tables"]

LIKELIHOOD_COLUMNS = (
    "criterion",
    "task",
    "run",
    "log-likelihood per answer",
    "BIC",
    "weights",
    "betas",
    "classed as recorded",
    "Euclidean share (estimated / recorded)",
)


def _components(record: dict) -> tuple[str, str]:
    """The weights and betas as text, in the components' order (a single model: weight 1, beta ||M||_F)."""
    if record.get("metric") == "mixture":
        parts = record["components"]
        return ", ".join(f"{c['weight']:.3f}" for c in parts), ", ".join(f"{c['beta']:.3f}" for c in parts)
    beta = math.sqrt(sum(x * x for row in record.get("matrix") or [] for x in row))
    return "1", f"{beta:.3f}" if record.get("matrix") else "n/a"


def _row(record: dict) -> dict:
    weights, betas = _components(record)
    groups = record.get("groups")
    return {
        "criterion": record["criterion"],
        "task": record["task"] or "both",
        "run": column_label(record),
        "log-likelihood per answer": float(record["log_likelihood_per_answer"]),
        "BIC": float(record["bic"]) if record.get("bic") is not None else math.nan,
        "weights": weights,
        "betas": betas,
        "classed as recorded": groups["agreement"] if groups else math.nan,
        "Euclidean share (estimated / recorded)": (
            f"{groups['euclidean_share_estimated']:.3f} / {groups['euclidean_share_recorded']:.3f}" if groups else "n/a"
        ),
    }


def _rank(row: pd.Series) -> tuple:
    criterion, task = row["criterion"], row["task"]
    return (
        PAPER_CRITERIA.index(criterion) if criterion in PAPER_CRITERIA else len(PAPER_CRITERIA),
        criterion,
        PAPER_TASKS.index(task) if task in PAPER_TASKS else len(PAPER_TASKS),
        task,
        row["run"].startswith("mixture"),
        row["run"],
    )


def likelihood_tables(jobs: Sequence[Job]) -> dict[str, pd.DataFrame]:
    """Per robot, the table of the module doc: the tabled training jobs that record a log-likelihood per answer."""
    rows: dict[str, list[dict]] = {}
    for job in jobs:
        r = job.record
        if job.tabled and r.get("evaluation") is None and r.get("log_likelihood_per_answer") is not None:
            rows.setdefault(r["robot"], []).append(_row(r))
    tables = {}
    for robot in sorted(rows):
        frame = pd.DataFrame(rows[robot], columns=list(LIKELIHOOD_COLUMNS))
        order = sorted(range(len(frame)), key=lambda i: _rank(frame.iloc[i]))
        tables[robot] = frame.iloc[order].reset_index(drop=True)
    return tables


def _cell(value: object, digits: int) -> str:
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def likelihood_markdown(table: pd.DataFrame) -> str:
    """A `likelihood_tables` table as GitHub markdown: the log-likelihood to 4 decimals, BIC to 2, the share to 3."""
    digits = {"BIC": 2, "classed as recorded": 3}
    numeric = {"log-likelihood per answer", "BIC", "classed as recorded"}
    lines = [
        "| " + " | ".join(table.columns) + " |",
        "|" + "|".join("---:" if c in numeric else "---" for c in table.columns) + "|",
    ]
    for _, row in table.iterrows():
        lines.append("| " + " | ".join(_cell(row[c], digits.get(c, 4)) for c in table.columns) + " |")
    return "\n".join(lines)
