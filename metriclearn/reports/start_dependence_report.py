"""The start-dependence experiment (the paper's Fig. "constantproblems") written to a folder: tables, metrics, figures.

`write_start_dependence` runs `metriclearn.analysis.start_dependence.start_dependence` on jaco7's
three bands of shoulder-yaw starts (`REGIONS`) and writes

- ``heldout.csv``: draw, fit (a band or "pooled"), eval_region, kl (summed held-out KL), converged;
- ``summary.csv``: per quantity (each band's corr[joint_2, joint_4], the held-out KL with its own,
  the pooled and the worst other band's metric, the alignments between band metrics, the KL lost
  by the pooled metric) the mean and a 95% Student-t interval over draws (`summary_table`);
- ``metrics.json``: the settings and every draw's fitted matrices;
- ``start_dependence.png`` / ``.pdf``: the held-out KL of each fit per band
  (`metriclearn.plots.start_dependence_chart`), and ``start_dependence_metrics.png`` / ``.pdf``:
  the first draw's metric tiles.

``scripts/start_dependence.py`` is its command line.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from metriclearn.analysis.start_dependence import REGIONS, StartDependence, start_dependence, summary_table
from metriclearn.errors import MetricLearnError
from metriclearn.plots import metric_grid, save_figure
from metriclearn.plots.start_dependence_chart import heldout_bars_figure

__all__ = ["StartDependenceRun", "write_start_dependence"]


@dataclass(frozen=True)
class StartDependenceRun:
    """questions per band (half train, half held out), independent draws of questions, the visual-similarity
    rationality beta (1/m^2), the sd of the choices' joint steps (rad), the seed and the family fitted per band."""

    questions: int = 150
    draws: int = 3
    beta: float = 2.0
    step: float = 0.6
    seed: int = 0
    family: str = "full"


def _save_figures(result: StartDependence, out: Path) -> None:
    save_figure(metric_grid(list(result.metrics[0].items()), columns=4), out / "start_dependence_metrics")
    save_figure(heldout_bars_figure(result.heldout), out / "start_dependence")


def write_start_dependence(run: StartDependenceRun, out: str | Path) -> pd.DataFrame:
    """Run the experiment, write the folder `out` (created); returns the summary table.

    Settings out of range and a folder that cannot be created are MetricLearnErrors.
    """
    out = Path(out)
    result = start_dependence("jaco7", REGIONS, **asdict(run))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MetricLearnError(f"--out {str(out)!r}: cannot create it ({exc.strerror})") from None
    result.heldout.to_csv(out / "heldout.csv", index=False)
    table = summary_table(result.summary)
    table.to_csv(out / "summary.csv", index=False)
    record = {
        "settings": {"out": str(out)} | asdict(run),
        "regions": REGIONS,
        "metrics": [{fit: m.tolist() for fit, m in draw.items()} for draw in result.metrics],
    }
    (out / "metrics.json").write_text(json.dumps(record, indent=1))
    _save_figures(result, out)
    return table
