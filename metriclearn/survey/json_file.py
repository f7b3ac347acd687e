"""A JSON file a user hands the survey (a stimuli manifest, an answers file), read with errors that name it.

>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "x.json")
>>> read_json_file(path, "an answers file", "expected the file the survey page saved")  # doctest: +ELLIPSIS
Traceback (most recent call last):
  ...
metriclearn.errors.MetricLearnError: an answers file ...x.json' does not exist; expected the file the survey page saved
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from metriclearn.errors import MetricLearnError

__all__ = ["parse_json", "read_json_file"]


def parse_json(text: str, where: str, hint: str) -> Any:
    """`text` parsed as JSON; anything Python's parser refuses or cannot hold raises, naming `where` and the `hint`:
    malformed JSON, nesting too deep for the parser, an integer of more digits than Python converts, a lone UTF-16
    surrogate (``"\\ud800"``, which no UTF-8 text, SQLite included, can store)."""
    try:
        value = json.loads(text)
        json.dumps(value, ensure_ascii=False).encode("utf-8")
    except RecursionError:
        raise MetricLearnError(f"{where}: JSON nested too deeply; {hint}") from None
    except UnicodeEncodeError:
        raise MetricLearnError(
            f"{where}: the JSON holds a lone surrogate (a '\\ud800'-style escape that is no character); {hint}"
        ) from None
    except ValueError as exc:  # JSONDecodeError, and the integer-digit limit of int()
        raise MetricLearnError(f"{where}: not valid JSON ({str(exc)[:200]}); {hint}") from None
    return value


def read_json_file(path: str | Path, what: str, hint: str) -> Any:
    """The parsed content of `path`; a missing file or one that is not UTF-8 JSON raises, naming `what` and the `hint`."""
    path = Path(path)
    if not path.is_file():
        raise MetricLearnError(f"{what} {str(path)!r} does not exist; {hint}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MetricLearnError(f"{path}: not a UTF-8 JSON file ({exc}); {hint}") from None
    return parse_json(text, str(path), hint)
