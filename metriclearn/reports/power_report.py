"""A power study's folder: its table and settings (`metriclearn.evaluation.power_study`) and its figure.

`write_power_study` runs the study into a folder (``settings.json``, then ``power.csv`` a cell at a
time) and draws ``power.png``, the alignment against participants per family and number of
questions (`metriclearn.plots.recovery_figure`). ``scripts/power.py`` is its command line.
"""

from __future__ import annotations

from pathlib import Path

from metriclearn.evaluation.power_study import PowerOptions, PowerStudy, run_power_study
from metriclearn.plots import recovery_figure, save_png

__all__ = ["FIGURE", "write_power_study"]

FIGURE = "power.png"


def write_power_study(
    options: PowerOptions, out: str | Path, overwrite: bool = False, command: str = "", progress: bool = True
) -> PowerStudy:
    """`run_power_study` into `out`, then its figure as `out`/power.png."""
    out = Path(out)
    study = run_power_study(options, out, overwrite, command, progress)
    title = f"{study.inputs.robot.name} {options.criterion} {options.task}: recovery of the planted metric"
    save_png(recovery_figure(study.table, title=title), out / FIGURE)
    return study
