"""The KL tables of a sweep's jobs, as the paper's Tables I and II (used by `metriclearn.reports.sweep_tables` and
`metriclearn.reports.sweep_report`).

The jobs are read and checked by `metriclearn.reports.sweep_jobs` (`load_jobs`; `Job`, `find_jobs`,
`inspect_job` and `load_jobs` are importable from here too): complete, current, intact and
converged (``converged: false`` runs are marked ``*`` in the tables).

`kl_tables` makes per robot a table with one row per (criterion, task) and the summed KL
divergence of the Euclidean metric and of each learned metric family, from the complete,
current and intact jobs. Jobs of ``metriclearn-evaluate evaluation=cv`` add, beside those
training columns, the held-out KL of each family and of the baselines on the same held-out
questions (``held-out Euclidean``, ``fair Euclidean``, ``chance``, ``truth``: the simulation's own answer
model). Evaluations without
a KL table (bootstrap, recovery) are inspected, not tabled.

>>> records = pd.DataFrame({"robot": ["planar3"] * 2, "criterion": ["naturalness"] * 2, "task": ["contraction"] * 2,
...                         "column": ["diagonal", "full"], "kl_euclidean": [8.5, 8.5], "kl_learned": [3.0, 2.1],
...                         "n_questions": [18, 18], "converged": [True, False], "file": ["a", "b"]})
>>> print(to_markdown(kl_tables(records)["planar3"], marked={("naturalness", "contraction", "full")}))
| criterion | task | questions | Euclidean | diagonal | full |
|---|---|---:|---:|---:|---:|
| naturalness | contraction | 18 | 8.5000 | 3.0000 | 2.1000* |
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import pandas as pd

from metriclearn.errors import MetricLearnError
from metriclearn.learning.run_directory import METRICS_FILE
from metriclearn.reports.sweep_jobs import HELDOUT_COLUMNS, Job, find_jobs, inspect_job, load_jobs

__all__ = [
    "PAPER_CRITERIA",
    "PAPER_TASKS",
    "Job",
    "column_label",
    "find_jobs",
    "formatted_cells",
    "inspect_job",
    "kl_tables",
    "load_jobs",
    "records_frame",
    "to_markdown",
]

PAPER_CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
PAPER_TASKS = ("contraction", "expansion")


def column_label(record: dict) -> str:
    """The table column of a run: its metric family, plus its normalisation and options when not the defaults; a
    mixture run (``metric=mixture``) by its components, ``mixture (full, euclidean)``."""
    if record["metric"] == "mixture":
        return f"mixture ({', '.join(c['label'] for c in record['components'])})"
    extras = [f"{k}={v}" for k, v in sorted((record.get("metric_options") or {}).items()) if v is not None]
    if record["normalization"] != "frobenius":
        extras.insert(0, record["normalization"])
    return record["metric"] + (f" ({', '.join(extras)})" if extras else "")


def records_frame(jobs: Sequence[Job]) -> pd.DataFrame:
    """One row per tabled job: robot, criterion, task, column, KLs (training; held-out from cv jobs, else NaN),
    n_questions, converged, file."""
    rows = [
        {
            "robot": r["robot"],
            "criterion": r["criterion"],
            "task": r["task"] or "both",
            "column": column_label(r),
            "kl_euclidean": r.get("kl_euclidean", r.get("kl_train_euclidean")),
            "kl_learned": r.get("kl_learned", r.get("kl_train_learned")),
            "kl_heldout_learned": r.get("kl_heldout_learned"),
            **{key: r.get(key) for key in HELDOUT_COLUMNS},
            "n_questions": r["n_questions"],
            "converged": r.get("converged", True),
            "file": str(job.folder / METRICS_FILE),
        }
        for job in jobs
        if job.tabled
        for r in [job.record]
    ]
    return pd.DataFrame(
        rows,
        columns=[
            "robot",
            "criterion",
            "task",
            "column",
            "kl_euclidean",
            "kl_learned",
            "kl_heldout_learned",
            *HELDOUT_COLUMNS,
            "n_questions",
            "converged",
            "file",
        ],
    ).astype({"kl_heldout_learned": float, **{k: float for k in HELDOUT_COLUMNS}})


def _order(values: Sequence[str], preferred: Sequence[str]) -> list[str]:
    present = set(values)
    return [v for v in preferred if v in present] + sorted(present - set(preferred))


def kl_tables(records: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per robot, a table indexed by (criterion, task) with columns questions, Euclidean and one per family."""
    _refuse_duplicates(records)
    return {robot: _robot_table(robot, group) for robot, group in records.groupby("robot", sort=True)}


def _refuse_duplicates(records: pd.DataFrame) -> None:
    """MetricLearnError naming the runs when two fit the same column to the same (robot, criterion, task)."""
    duplicated = records[records.duplicated(["robot", "criterion", "task", "column"], keep=False)]
    if not len(duplicated):
        return
    first = duplicated.iloc[0]
    files = duplicated[
        (duplicated[["robot", "criterion", "task", "column"]] == first[["robot", "criterion", "task", "column"]]).all(
            axis=1
        )
    ]["file"].tolist()
    raise MetricLearnError(
        f"runs {files} all fit {first['column']} to {first['robot']} {first['criterion']} {first['task']}; "
        "summarise sweeps that differ in other keys separately"
    )


def _robot_table(robot: str, group: pd.DataFrame) -> pd.DataFrame:
    """One robot's table (`kl_tables`), in the paper's order of criteria and tasks; MetricLearnError when its runs
    disagree on a cell's Euclidean KL (they saw other questions)."""
    keys = ["criterion", "task"]
    baseline = group.groupby(keys).agg(
        euclidean_min=("kl_euclidean", "min"),
        euclidean_max=("kl_euclidean", "max"),
        questions=("n_questions", "first"),
    )
    spread = baseline["euclidean_max"] - baseline["euclidean_min"]
    if (spread > 1e-9 * baseline["euclidean_max"].abs()).any():
        criterion, task = spread.idxmax()
        files = group[(group.criterion == criterion) & (group.task == task)]["file"].tolist()
        raise MetricLearnError(
            f"runs {files} disagree on the Euclidean KL of {robot} {criterion} {task}, so they used "
            "different questions (another dataset or split); summarise them separately"
        )
    learned = group.pivot(index=keys, columns="column", values="kl_learned")
    families = _order(learned.columns, ("euclidean", "diagonal", "full"))
    parts = [
        baseline[["questions"]],
        baseline[["euclidean_max"]].rename(columns={"euclidean_max": "Euclidean"}),
        learned[families],
    ]
    if "kl_heldout_learned" in group and group["kl_heldout_learned"].notna().any():  # cv jobs: held-out beside training
        heldout = group.pivot(index=keys, columns="column", values="kl_heldout_learned")[families]
        present = [key for key in HELDOUT_COLUMNS if key in group and group[key].notna().any()]
        parts += [group.groupby(keys)[present].first().rename(columns=HELDOUT_COLUMNS), heldout.add_prefix("held-out ")]
    table = pd.concat(parts, axis=1)
    index = [
        (c, t)
        for c in _order(group.criterion, PAPER_CRITERIA)
        for t in _order(group.task, PAPER_TASKS)
        if (c, t) in table.index
    ]
    return table.loc[index]


def formatted_cells(table: pd.DataFrame, marked: Collection[tuple[str, str, str]] = ()) -> pd.DataFrame:
    """A (criterion, task)-indexed table as text: criterion and task columns, questions as an integer, KLs to 4
    decimals, missing ones n/a, `marked` (criterion, task, column) cells with a ``*`` (not converged)."""
    rows = [
        {
            "criterion": criterion,
            "task": task,
            **{
                c: str(int(row[c]))
                if c == "questions"
                else ("n/a" if pd.isna(row[c]) else f"{row[c]:.4f}" + ("*" if (criterion, task, c) in marked else ""))
                for c in table.columns
            },
        }
        for (criterion, task), row in table.iterrows()
    ]
    return pd.DataFrame(rows, columns=["criterion", "task", *table.columns])


def to_markdown(table: pd.DataFrame, marked: Collection[tuple[str, str, str]] = ()) -> str:
    """A (criterion, task)-indexed table as a GitHub markdown table (`formatted_cells`; no `tabulate` needed)."""
    cells = formatted_cells(table, marked)
    lines = ["| " + " | ".join(cells.columns) + " |", "|---|---|" + "---:|" * (len(cells.columns) - 2)]
    lines += ["| " + " | ".join(row) + " |" for row in cells.itertuples(index=False)]
    return "\n".join(lines)
