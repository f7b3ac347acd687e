"""scripts/bench_fit.py --quick runs end to end: its last line's format and the optima it reports agreeing (no timing)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_quick_run_reports_the_ratio_and_agreeing_optima():
    # one thread: the smoke test should not slow down (or be slowed by) whatever else runs on the machine
    result = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench_fit.py"), "--quick", "--threads", "1"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert re.fullmatch(r"batched vs scipy loop: \d+\.\dx", lines[-1]), lines[-1]
    assert "  both reach the same optimum on every replicate (KL within 1e-06, M within 1e-05)" in lines
    assert re.search(r"^  fit_batched, one call .* 8/8 ", result.stdout, re.MULTILINE), result.stdout  # all converged
    assert "scipy L-BFGS-B fits" in result.stderr  # the loop's progress bar
