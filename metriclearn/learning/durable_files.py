"""Files a run writes so that a kill leaves them whole: atomic replacement, fsynced appends, checksums.

`write_atomic` writes a file as a temporary in the same folder, fsyncs it and renames it over
the target, so a reader (or a killed run) sees the old file or the whole new one, never a part;
`append_text` appends whole lines and fsyncs them, and `complete_lines` reads such a file back
without a row a kill cut short.

>>> import tempfile
>>> from pathlib import Path
>>> with tempfile.TemporaryDirectory() as folder:
...     write_json(Path(folder) / "record.json", {"kl": 1.5})
...     print((Path(folder) / "record.json").read_text(), end="")
{
  "kl": 1.5
}
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["TEMPORARY", "append_text", "complete_lines", "file_sha256", "write_atomic", "write_json"]

#: write_atomic's temporary of a file, in the same folder
TEMPORARY = ".{}.tmp"


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write `path` by `write(temporary)` into a temporary of the same folder, fsync it, then rename it to `path`."""
    temporary = path.with_name(TEMPORARY.format(path.name))
    try:
        write(temporary)
        with open(temporary, "rb") as file:
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # the rename itself reaches the disk with the folder's entry
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)


def write_json(path: Path, record: Mapping[str, Any]) -> None:
    """`record` as indented JSON in `path`, written atomically (`write_atomic`)."""
    write_atomic(path, lambda temporary: temporary.write_text(json.dumps(record, indent=2) + "\n"))


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def append_text(path: Path, text: str) -> None:
    """Append `text` (whole lines) to `path` in one write and fsync it, so rows a run has appended survive its kill."""
    with open(path, "a", encoding="utf-8") as file:
        file.write(text)
        file.flush()
        os.fsync(file.fileno())


def complete_lines(path: Path) -> tuple[str, bool]:
    """The text of `path` up to its last newline, and whether anything after it (a row cut by a kill) was left out;
    ("", False) for a missing file. The cut tail is also removed from the file, so appending goes on after it."""
    if not path.exists():
        return "", False
    text = path.read_text(encoding="utf-8")
    keep = text[: text.rfind("\n") + 1]
    if keep != text:
        with open(path, "r+", encoding="utf-8") as file:
            file.truncate(len(keep.encode("utf-8")))
    return keep, keep != text
