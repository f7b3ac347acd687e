"""Summarise a `metriclearn-train -m` sweep in the layout of the paper's Tables I and II.

Reads every ``metrics.json`` under SWEEP_DIR (never the logs) and prints, per robot, a
markdown table with one row per (criterion, task) and the summed KL divergence of the
Euclidean metric and of each learned metric family; each table is also saved as
``kl_table_<robot>.csv``.

    python scripts/summarize_sweep.py multirun/2024-01-01/12-00-00 [--out DIR]

>>> records = pd.DataFrame({"robot": ["planar3"] * 2, "criterion": ["naturalness"] * 2, "task": ["contraction"] * 2,
...                         "column": ["diagonal", "full"], "kl_euclidean": [8.5, 8.5], "kl_learned": [3.0, 2.1],
...                         "n_questions": [18, 18], "file": ["a", "b"]})
>>> print(to_markdown(kl_tables(records)["planar3"]))
| criterion | task | questions | Euclidean | diagonal | full |
|---|---|---:|---:|---:|---:|
| naturalness | contraction | 18 | 8.5000 | 3.0000 | 2.1000 |
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from metriclearn.errors import MetricLearnError

__all__ = ["column_label", "kl_tables", "load_records", "main", "to_markdown"]

PAPER_CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
PAPER_TASKS = ("contraction", "expansion")
_REQUIRED = ("robot", "criterion", "task", "metric", "normalization", "kl_euclidean", "kl_learned", "n_questions")


def column_label(record: dict) -> str:
    """The table column of a run: its metric family, plus its normalisation and options when not the defaults."""
    extras = [f"{k}={v}" for k, v in sorted((record.get("metric_options") or {}).items()) if v is not None]
    if record["normalization"] != "frobenius":
        extras.insert(0, record["normalization"])
    return record["metric"] + (f" ({', '.join(extras)})" if extras else "")


def load_records(sweep_dir: str | Path) -> pd.DataFrame:
    """One row per metrics.json under `sweep_dir`: robot, criterion, task, column, KLs, n_questions, file."""
    root = Path(sweep_dir)
    if not root.is_dir():
        raise MetricLearnError(f"sweep directory {str(root)!r} does not exist")
    rows = []
    for file in sorted(root.rglob("metrics.json")):
        try:
            record = json.loads(file.read_text())
        except ValueError as exc:
            raise MetricLearnError(f"{file}: not valid JSON ({exc})") from None
        missing = [key for key in _REQUIRED if key not in record]
        if missing:
            raise MetricLearnError(f"{file}: missing keys {missing}; expected a metrics.json written by metriclearn-train")
        rows.append({"robot": record["robot"], "criterion": record["criterion"], "task": record["task"] or "both",
                     "column": column_label(record), "kl_euclidean": record["kl_euclidean"],
                     "kl_learned": record["kl_learned"], "n_questions": record["n_questions"], "file": str(file)})
    if not rows:
        raise MetricLearnError(f"no metrics.json under {str(root)!r}; expected the output of metriclearn-train -m")
    return pd.DataFrame(rows)


def _order(values: Sequence[str], preferred: Sequence[str]) -> list[str]:
    present = set(values)
    return [v for v in preferred if v in present] + sorted(present - set(preferred))


def kl_tables(records: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per robot, a table indexed by (criterion, task) with columns questions, Euclidean and one per family."""
    duplicated = records[records.duplicated(["robot", "criterion", "task", "column"], keep=False)]
    if len(duplicated):
        first = duplicated.iloc[0]
        files = duplicated[(duplicated[["robot", "criterion", "task", "column"]] == first[["robot", "criterion", "task", "column"]])
                           .all(axis=1)]["file"].tolist()
        raise MetricLearnError(f"runs {files} all fit {first['column']} to {first['robot']} {first['criterion']} {first['task']}; "
                               "summarise sweeps that differ in other keys separately")
    tables = {}
    for robot, group in records.groupby("robot", sort=True):
        keys = ["criterion", "task"]
        baseline = group.groupby(keys).agg(euclidean_min=("kl_euclidean", "min"), euclidean_max=("kl_euclidean", "max"),
                                           questions=("n_questions", "first"))
        spread = baseline["euclidean_max"] - baseline["euclidean_min"]
        if (spread > 1e-9 * baseline["euclidean_max"].abs()).any():
            criterion, task = spread.idxmax()
            files = group[(group.criterion == criterion) & (group.task == task)]["file"].tolist()
            raise MetricLearnError(f"runs {files} disagree on the Euclidean KL of {robot} {criterion} {task}, so they used "
                                   "different questions (another dataset or split); summarise them separately")
        learned = group.pivot(index=keys, columns="column", values="kl_learned")
        table = pd.concat([baseline[["questions"]], baseline[["euclidean_max"]].rename(columns={"euclidean_max": "Euclidean"}),
                           learned[_order(learned.columns, ("euclidean", "diagonal", "full"))]], axis=1)
        index = [(c, t) for c in _order(group.criterion, PAPER_CRITERIA) for t in _order(group.task, PAPER_TASKS)
                 if (c, t) in table.index]
        tables[robot] = table.loc[index]
    return tables


def to_markdown(table: pd.DataFrame) -> str:
    """A (criterion, task)-indexed table as a GitHub markdown table, KLs to 4 decimals (no `tabulate` needed)."""
    columns = list(table.columns)
    lines = ["| criterion | task | " + " | ".join(columns) + " |",
             "|---|---|" + "---:|" * len(columns)]
    for (criterion, task), row in table.iterrows():
        cells = [str(int(row[c])) if c == "questions" else ("n/a" if pd.isna(row[c]) else f"{row[c]:.4f}") for c in columns]
        lines.append(f"| {criterion} | {task} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict[str, pd.DataFrame]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="a metriclearn-train -m output directory")
    parser.add_argument("--out", type=Path, default=None, help="where to write kl_table_<robot>.csv (default: SWEEP_DIR)")
    args = parser.parse_args(argv)
    tables = kl_tables(load_records(args.sweep_dir))
    out = args.out or args.sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    for robot, table in tables.items():
        csv = out / f"kl_table_{robot}.csv"
        table.to_csv(csv)
        print(f"## {robot}: summed KL divergence, Euclidean vs learned\n\n{to_markdown(table)}\n\n(saved {csv})\n")
    return tables


if __name__ == "__main__":
    main()
