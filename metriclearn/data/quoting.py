"""How a validation message quotes the input and names its place: cut values, abbreviated lists, file/line/column.

Every message stays short (under 1 KB) whatever the files hold: quoted values are cut
(`shown`) and lists of expected items abbreviated (`listing`). Rows are named as `line L (data
row r)`: L counts lines as an editor does (the header is line 1) and r counts data rows from 1.

>>> location("questions.csv", 0, "task")
"questions.csv, line 2 (data row 1), column 'task'"
>>> listing(range(100))
'[0, 1, 2, 3, 4, 5, ..., 98, 99] (100 items)'
"""

from __future__ import annotations

import reprlib
from collections.abc import Sequence
from typing import NoReturn

from metriclearn.errors import MetricLearnError

__all__ = ["fail", "listing", "location", "shown"]

_SHOWN = reprlib.Repr()  # reprlib never builds the whole repr of a huge value, only what is shown
_SHOWN.maxlevel, _SHOWN.maxdict, _SHOWN.maxlist, _SHOWN.maxtuple, _SHOWN.maxset = 3, 6, 6, 6, 6
_SHOWN.maxstring = _SHOWN.maxlong = _SHOWN.maxother = 60


def shown(value: object, limit: int = 80) -> str:
    """`repr(value)`, cut to about `limit` characters with '...' (long text, lists, huge numbers)."""
    text = _SHOWN.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def listing(items: Sequence[object], limit: int = 8) -> str:
    """`[a, b, c]` with every item `shown`; of more than `limit` items, the first limit - 2, '...', the last 2
    and the count."""
    items = list(items)
    if len(items) <= limit:
        return "[" + ", ".join(map(shown, items)) + "]"
    head, tail = ", ".join(map(shown, items[: limit - 2])), ", ".join(map(shown, items[-2:]))
    return f"[{head}, ..., {tail}] ({len(items)} items)"


def location(file: str, row: int | None = None, column: str | None = None) -> str:
    """`file, line L (data row r), column 'c'` for a 0-based data row (None: the whole file/row)."""
    parts = [file]
    if row is not None:
        parts.append("line 1 (header)" if row < 0 else f"line {row + 2} (data row {row + 1})")
    if column is not None:
        parts.append(f"column {shown(column)}")
    return ", ".join(parts)


def fail(file: str, row: int | None, column: str | None, message: str) -> NoReturn:
    raise MetricLearnError(f"{location(file, row, column)}: {message}")
