"""Figures in the paper's style (matplotlib, no pyplot state): metric heat-maps, bootstrap intervals, power curves.

Inside: `metric_heatmap` (M as the paper's tiles: joint costs on the diagonal, correlations
off it; also a command line, ``python -m metriclearn.plots.metric_heatmap RUN/metrics.json``),
`interval_figure` (a bootstrap's 95% intervals per quantity, `metriclearn-evaluate evaluation=bootstrap`),
`recovery_figure` (alignment of a recovered metric against participants, `scripts/power.py`)
and `save_png` (a PNG without the Software metadata entry).
`metriclearn.plots` is imported on first use, so ``import metriclearn`` needs no matplotlib; a
`metriclearn-train` run logs the heat-map to TensorBoard at its end
(`metriclearn.tensorboard_summary.TensorBoardSummary`).

>>> from metriclearn.plots import metric_heatmap
>>> metric_heatmap([[1.0, 0.5], [0.5, 2.0]]).axes[0].get_title() != ""
True
"""

from metriclearn.plots.intervals import interval_figure
from metriclearn.plots.metric_heatmap import metric_heatmap
from metriclearn.plots.recovery import recovery_figure, save_png

__all__ = ["interval_figure", "metric_heatmap", "recovery_figure", "save_png"]
