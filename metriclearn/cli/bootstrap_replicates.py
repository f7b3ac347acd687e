"""A bootstrap's replicates.csv, appended chunk by chunk and resumed after an interruption (`append_replicates`).

``bootstrap.json`` records what is being bootstrapped (the identity); a resumed run must be of
the same identity, and every cell of the rows it keeps is checked (a bad one names its line and
column). A last row cut by the interruption is fitted again.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from metriclearn.errors import MetricLearnError
from metriclearn.learning.durable_files import append_text, complete_lines, write_json

__all__ = ["append_replicates"]


def append_replicates(
    path: Path,
    identity: dict[str, Any],
    total: int,
    chunk: int,
    progress: bool,
    fitted: Callable[[list[int]], pd.DataFrame],
) -> pd.DataFrame:
    """Replicates 0..total-1 by number: those an interrupted bootstrap of the same `identity` appended to `path`
    (checked), the others fitted `chunk` at a time by `fitted(replicates)` and appended; bootstrap.json records the
    identity first."""
    folder = path.parent
    done = _finished_replicates(folder, identity)
    finished = set() if done is None else set(done["replicate"].tolist())
    write_json(folder / "bootstrap.json", identity)
    todo = [r for r in range(total) if r not in finished]
    with tqdm(total=total, initial=total - len(todo), desc="bootstrap replicates", disable=not progress) as bar:
        for start in range(0, len(todo), chunk):
            rows = fitted(todo[start : start + chunk])
            header = not path.exists() or path.stat().st_size == 0
            append_text(path, rows.to_csv(index=False, header=header))
            bar.update(len(rows))
    replicates = pd.read_csv(path)
    return replicates[replicates["replicate"] < total].sort_values("replicate")


def _finished_replicates(folder: Path, identity: dict[str, Any]) -> pd.DataFrame | None:
    """The rows an interrupted bootstrap of the same data and model appended; None when there are none."""
    recorded = folder / "bootstrap.json"
    if not recorded.exists():
        return None
    try:
        earlier = json.loads(recorded.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise MetricLearnError(
            f"cannot resume the bootstrap: {recorded} is not the JSON record a bootstrap writes "
            f"({str(exc)[:200]}); use overwrite=true or another folder"
        ) from None
    if not isinstance(earlier, dict):
        earlier = {}
    if earlier != identity:
        changed = sorted(key for key in identity if earlier.get(key) != identity[key])
        raise MetricLearnError(
            f"cannot resume the bootstrap in {str(folder)!r}: it was of other {', '.join(changed)} "
            f"({', '.join(f'{key}={earlier.get(key)!r}' for key in changed)}); use overwrite=true or another folder"
        )
    text, cut = complete_lines(folder / "replicates.csv")
    if cut:
        print(
            f"resuming: the last row of {folder / 'replicates.csv'} was cut by the interruption; its replicates run again"
        )
    return _checked_replicates(folder / "replicates.csv", text) if text.strip() else None


def _checked_replicates(path: Path, text: str) -> pd.DataFrame:
    """The rows of an interrupted bootstrap's replicates.csv, every cell checked (a replicate number, the drawn
    participants, a converged flag, finite numbers elsewhere); a bad cell raises naming its line and column."""
    table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    missing = [name for name in ("replicate", "participants", "converged") if name not in table.columns]
    if missing:
        raise MetricLearnError(f"cannot resume the bootstrap: {path} has no column {missing[0]!r}; use overwrite=true")
    rows = pd.DataFrame(index=table.index)
    for column in table.columns:
        for line, cell in zip(range(2, len(table) + 2), table[column]):
            try:
                _parse_cell(column, cell)
            except ValueError as exc:
                raise MetricLearnError(
                    f"cannot resume the bootstrap: {path}, line {line}, column {column!r}: "
                    f"{cell[:40]!r} is not {exc}; use overwrite=true or mend the file"
                ) from None
        rows[column] = [_parse_cell(column, cell) for cell in table[column]]
    repeated = rows["replicate"][rows["replicate"].duplicated()]
    if len(repeated):
        raise MetricLearnError(
            f"cannot resume the bootstrap: {path}, line {int(repeated.index[0]) + 2}: replicate "
            f"{int(repeated.iloc[0])} is there twice; use overwrite=true"
        )
    return rows


def _parse_cell(column: str, cell: str) -> Any:
    """One replicates.csv cell by its column: ValueError names the form expected."""
    if column == "participants":
        if not cell:
            raise ValueError("the participants drawn")
        return cell
    if column == "converged":
        if cell not in ("True", "False"):
            raise ValueError("True or False")
        return cell == "True"
    if column == "replicate":
        if not cell.isascii() or not cell.isdigit():
            raise ValueError("a replicate number (an integer >= 0)")
        return int(cell)
    try:
        value = float(cell)
    except ValueError:
        raise ValueError("a number") from None
    if not math.isfinite(value):
        raise ValueError("a finite number")
    return value
