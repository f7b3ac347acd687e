"""One offline HTML report of a `metriclearn-train -m` / `metriclearn-evaluate -m` sweep, beside the paper's numbers.

    python scripts/report.py SWEEP_DIR [--effects DIR] [--out report.html] [--examples N]

What the page holds: `metriclearn.reports.sweep_report` (the KL tables beside the paper's, the
runs' log-likelihood per answer with the mixtures' BIC, weights, betas and component tiles, the
learned metrics' tiles, example solutions of the first N learned metrics, the KL bars with their
intervals, with ``--effects DIR`` that folder's effects.csv and claims.csv, and every job with a
problem).

A missing SWEEP_DIR, one with no jobs, a job without a readable metrics.json, a missing or
malformed effects.csv or claims.csv: one line on stderr naming the path and the expected form,
exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.reports.sweep_report import write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "sweep_dir", type=Path, help="a metriclearn-train -m or metriclearn-evaluate -m output directory"
    )
    parser.add_argument(
        "--effects", type=Path, default=None, help="a folder with effects.csv and claims.csv (Section III)"
    )
    parser.add_argument("--out", type=Path, default=Path("report.html"), help="the HTML file to write")
    parser.add_argument("--examples", type=int, default=4, help="learned metrics whose example solutions are drawn")
    args = parser.parse_args()
    with command_line_errors():
        if args.examples < 0:
            raise MetricLearnError(f"--examples {args.examples}; expected a number of learned metrics >= 0")
        text = write_report(args.sweep_dir, args.out, args.effects, args.examples)
    print(f"wrote {args.out} ({len(text) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
