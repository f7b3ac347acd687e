"""The paper's figures, reproduced: every figure of `metriclearn.plots.paper_registry.FIGURES` as PNG and PDF.

    python scripts/paper_figures.py --out figures/                   # all of them
    python scripts/paper_figures.py --out figures/ --only cover tables
    python scripts/paper_figures.py --out figures/ --fast            # fewer problems, starts and replicates

Writes DIR/<name>.png and DIR/<name>.pdf (the same bytes on every run) and prints each figure's
time (wall and this process's CPU). Learned metrics are fitted to the shipped datasets here, once
per dataset: the first figure that shows one pays the fit (`cell_fits.shipped_fits`). docs/figures.md puts each beside
the paper's caption. Bad arguments (an unknown figure) are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from tqdm.auto import tqdm

from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.plots import save_figure
from metriclearn.plots.figure_settings import FAST, FigureSettings
from metriclearn.plots.paper_registry import FIGURES, draw_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="folder for the PNGs and PDFs (created)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help=f"figures to draw: {', '.join(FIGURES)}")
    parser.add_argument("--fast", action="store_true", help="the tests' settings: fewer problems and replicates")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dpi", type=int, default=150)
    args = parser.parse_args()
    names = args.only or list(FIGURES)
    unknown = [name for name in names if name not in FIGURES]
    if unknown:
        raise MetricLearnError(f"--only {' '.join(unknown)}: unknown; expected some of {', '.join(FIGURES)}")
    settings = replace(FAST if args.fast else FigureSettings(), seed=args.seed)
    progress = tqdm(names, desc="paper figures", unit="figure")
    for name in progress:
        progress.set_postfix_str(name)
        began, cpu = time.perf_counter(), time.process_time()
        png, _ = save_figure(draw_figure(name, settings), args.out / name, dpi=args.dpi)
        tqdm.write(f"{name}: {png} ({time.perf_counter() - began:.1f} s, CPU {time.process_time() - cpu:.1f} s)")


if __name__ == "__main__":
    with command_line_errors():
        main()
