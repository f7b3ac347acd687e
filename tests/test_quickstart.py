"""The README's Quickstart: its main command, run as a new user runs it, prints the block the README shows."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_block() -> list[str]:
    """The first fenced block after the `<!-- main-command -->` command's own block: what the command prints."""
    text = README.read_text(encoding="utf-8")
    after = text.split("<!-- main-command -->", 1)[1]
    blocks = re.findall(r"```[a-z]*\n(.*?)```", after, flags=re.S)
    command, printed = blocks[0].strip(), blocks[1]
    assert command == "pip install -e . && metriclearn-train", command
    return printed.rstrip("\n").splitlines()


def test_the_quickstart_prints_what_the_readme_shows(tmp_path):
    expected = readme_block()
    script = shutil.which("metriclearn-train")
    command = [script] if script else [sys.executable, "-m", "metriclearn.cli.train"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    first = next(k for k, line in enumerate(lines) if line.startswith(expected[0].split(":")[0]))
    # every printed number to the digits the README shows: a stale README fails here
    assert lines[first : first + len(expected)] == expected
