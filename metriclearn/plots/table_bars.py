"""Tables I and II as bars: the Euclidean and the learned KL of every cell, fitted here, with bootstrap intervals.

Both shipped datasets are fitted with the paper's families (planar3 full, jaco7 diagonal:
`metriclearn.simulation.paper_tables.PAPER_FAMILY`) by `metriclearn.analysis.cell_fits.shipped_fits`,
each KL with the 95% percentile interval of `FigureSettings.replicates` participant resamples;
`metriclearn.plots.kl_bars_figure` puts the paper's two numbers (hatched) beside each cell.
"""

from __future__ import annotations

import pandas as pd
from matplotlib.figure import Figure

from metriclearn.analysis.cell_fits import shipped_fits
from metriclearn.plots.figure_settings import FigureSettings
from metriclearn.plots.kl_bars import kl_bars_figure
from metriclearn.simulation.paper_tables import PAPER_FAMILY

__all__ = ["tables_figure"]


def tables_figure(settings: FigureSettings) -> Figure:
    """Tables I (planar3) and II (jaco7) of the shipped simulated answers beside the paper's numbers."""
    bars = pd.concat(
        [shipped_fits(robot, settings.replicates, settings.seed).bars for robot in PAPER_FAMILY],
        ignore_index=True,
    )
    title = (
        "Tables I/II: summed KL on the shipped simulated answers, the paper's hatched\n"
        f"(95% intervals over {settings.replicates} participant resamples)"
    )
    return kl_bars_figure(bars, title=title)
