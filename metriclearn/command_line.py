"""The command lines' error convention, without Hydra or Lightning: a `MetricLearnError` is one stderr line, exit code 2.

>>> with command_line_errors():
...     print("fine")
fine
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

from metriclearn.errors import MetricLearnError

__all__ = ["command_line_errors"]


@contextlib.contextmanager
def command_line_errors() -> Iterator[None]:
    """A MetricLearnError ends the command with its message alone: one line on stderr, exit code 2.

    Hydra would print a traceback and exit with 1; SystemExit passes through its job runner and
    its error report (both catch Exception). With HYDRA_FULL_ERROR=1 the error goes on as usual.
    """
    try:
        yield
    except MetricLearnError as exc:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(" ".join(str(exc).splitlines()), file=sys.stderr, flush=True)
        raise SystemExit(2) from None
