"""A dataset table's header, cells and row checks: each problem raised naming its file, line and column.

`check_header` refuses a repeated, missing or unexpected column; `parse_cells` types a raw text
table column by column (text, 64-bit integers, finite numbers) and raises on the first bad
cell in reading order; `first_failure` raises for the earliest row that fails one of a list
of row-level `Check`s (at that row, the leftmost column's).

>>> import pandas as pd
>>> parse_cells("q.csv", pd.DataFrame({"id": ["1", "2"], "x": ["0.5", "-1e3"]}), {"id": "int", "x": "float"}).dtypes.tolist()
[dtype('int64'), dtype('float64')]
>>> parse_cells("q.csv", pd.DataFrame({"id": ["1", "+2"]}), {"id": "int"})
Traceback (most recent call last):
    ...
metriclearn.errors.MetricLearnError: q.csv, line 3 (data row 2), column 'id': value '+2' is not an integer written in ASCII digits (e.g. 2 or -1)
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from metriclearn.data.quoting import fail, listing, shown

__all__ = ["Check", "check_header", "first_failure", "parse_cells"]

#: An integer cell: ASCII digits, an optional minus (not "+2", a full-width "２" or a padded " 2").
_INTEGER = re.compile(r"-?[0-9]+")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)
_INT64 = (-(2**63), 2**63 - 1)

#: One row-level check: (column label, column position, failing rows, message for a failing row).
Check = tuple[str, int, np.ndarray, Callable[[int], str]]


def check_header(file: str, header: Sequence[str], expected: Sequence[str], context: str) -> None:
    """Raise on a repeated, missing or unexpected column (in that order)."""
    seen: set[str] = set()
    for name in header:
        if name in seen:
            fail(file, -1, name, f"column {shown(name)} appears twice")
        seen.add(name)
    columns = f"expected the columns {listing(expected, 20)} ({context})"  # planar3's 20 in full
    for name in expected:
        if name not in seen:
            fail(file, -1, name, f"missing column {shown(name)}; {columns}")
    known = set(expected)
    for name in header:
        if name not in known:
            fail(file, -1, name, f"unexpected column {shown(name)}; {columns}")


def _integer_problem(v: str) -> str | None:
    if not _INTEGER.fullmatch(v):
        return (
            "empty cell; expected an integer"
            if v == ""
            else f"value {shown(v)} is not an integer written in ASCII digits (e.g. 2 or -1)"
        )
    # more than 19 digits cannot be int64 (and int() of thousands of digits is refused by Python itself)
    if len(v.lstrip("-").lstrip("0")) > 19 or not _INT64[0] <= int(v) <= _INT64[1]:
        return f"value {shown(v)} is outside the 64-bit integer range {_INT64[0]}..{_INT64[1]}"
    return None


#: An integer cell that is int64 whatever its digits: at most 18 of them (the rest go through `_integer_problem`).
_SHORT_INTEGER = r"-?[0-9]{1,18}"


def _float_problem(v: str, number: float) -> str:
    """Why a cell that did not parse to a finite number `number` is bad."""
    if v == "":
        return "empty cell; expected a finite number"
    if _NAN.fullmatch(v.strip()):
        return f"value {shown(v)} is NaN; expected a finite number"
    if np.isnan(number):
        return f"value {shown(v)} is not a number"
    return f"value {shown(v)} is infinite; expected a finite number"


def _cell_problems(text: pd.Series, kind: str) -> tuple[np.ndarray, Callable[[int], str], pd.Series]:
    """Parse one column of raw text: (bad mask, the reason of a bad row, parsed values). The cells are checked
    column-wide; only a bad cell's reason is worded."""
    values = text.to_numpy(dtype=object)
    if kind == "str":
        return values == "", lambda i: "empty cell; expected a non-empty text", text.astype(str)
    if kind == "int":
        short = text.str.fullmatch(_SHORT_INTEGER).to_numpy(dtype=bool)
        problems = {i: _integer_problem(values[i]) for i in np.flatnonzero(~short)}
        bad = np.zeros(len(values), dtype=bool)
        bad[[i for i, problem in problems.items() if problem is not None]] = True
        parsed = np.zeros(len(values), dtype=np.int64)
        parsed[short] = values[short].astype(np.int64)
        for i, problem in problems.items():
            if problem is None:  # 19 digits within the range
                parsed[i] = int(values[i])
        return bad, problems.__getitem__, pd.Series(parsed, dtype="int64")
    parsed = pd.to_numeric(text, errors="coerce").astype("float64")
    numbers = parsed.to_numpy()
    return ~np.isfinite(numbers), lambda i: _float_problem(values[i], numbers[i]), parsed


def parse_cells(file: str, raw: pd.DataFrame, kinds: Mapping[str, str]) -> pd.DataFrame:
    """Typed copy of a raw text table; raises on the first bad cell in reading order.

    Args:
        raw: the data rows as text, columns as in the file.
        kinds: column -> "str", "int" (int64) or "float".
    """
    parsed, bad, reasons = {}, [], []
    for name in raw.columns:
        mask, why, parsed[name] = _cell_problems(raw[name].reset_index(drop=True), kinds[name])
        bad.append(mask)
        reasons.append(why)
    if raw.columns.size and len(raw):
        grid = np.stack(bad, axis=1)
        if grid.any():
            row, col = np.argwhere(grid)[0]
            fail(file, int(row), raw.columns[col], reasons[col](int(row)))
    return pd.DataFrame(parsed, columns=list(raw.columns))


def first_failure(file: str, checks: Sequence[Check]) -> None:
    """Raise for the earliest failing row; at that row, the check with the leftmost column."""
    best: tuple[int, int, int] | None = None
    for index, (_, position, mask, _) in enumerate(checks):
        rows = np.flatnonzero(mask)
        if rows.size and (best is None or (rows[0], position, index) < best):
            best = (int(rows[0]), position, index)
    if best is not None:
        row, _, index = best
        column, _, _, message = checks[index]
        fail(file, row, column, message(row))
