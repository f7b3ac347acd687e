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

__all__ = ["read_json_file"]


def read_json_file(path: str | Path, what: str, hint: str) -> Any:
    """The parsed content of `path`; a missing file or one that is not UTF-8 JSON raises, naming `what` and the `hint`."""
    path = Path(path)
    if not path.is_file():
        raise MetricLearnError(f"{what} {str(path)!r} does not exist; {hint}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MetricLearnError(f"{path}: not a UTF-8 JSON file ({exc}); {hint}") from None
