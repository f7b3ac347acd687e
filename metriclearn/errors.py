"""The package's one exception type, and how a command line reports it.

`MetricLearnError` is raised for every failure a user can cause. `command_line_errors` is the
command lines' convention, without Hydra or Lightning: such an error is one stderr line, exit code 2.

>>> with command_line_errors():
...     print("fine")
fine
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["MetricLearnError", "command_line_errors"]


class MetricLearnError(ValueError):
    """Raised for every failure a user can cause: a bad file, config key, shape or target.

    Messages quote the offending input and name the file, row, column or key and the
    expected form.
    """


@contextlib.contextmanager
def command_line_errors() -> Iterator[None]:
    """A MetricLearnError, or an OSError about a file the command was given (unwritable, missing), ends the command
    with its message alone: one line on stderr, exit code 2.

    Hydra would print a traceback and exit with 1; SystemExit passes through its job runner and
    its error report (both catch Exception). With HYDRA_FULL_ERROR=1 the error goes on as usual.
    """
    try:
        yield
    except (MetricLearnError, OSError) as exc:
        # an OSError without a file name is no path the user gave (a socket, a defect): its traceback says more
        if os.environ.get("HYDRA_FULL_ERROR") == "1" or (isinstance(exc, OSError) and exc.filename is None):
            raise
        print(_message(exc), file=sys.stderr, flush=True)
        raise SystemExit(2) from None


def _message(exc: MetricLearnError | OSError) -> str:
    if isinstance(exc, MetricLearnError):
        return " ".join(str(exc).splitlines())
    # an output pointed at a place that cannot hold it (/etc/passwd/x.html, a read-only folder, /proc/x)
    target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 else str(exc.filename)
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        return f"{target}: a file stands where a folder is needed ({exc.strerror}); expected a folder or a new path"
    return f"{target}: {exc.strerror or exc}; expected a path this user can read or write"
