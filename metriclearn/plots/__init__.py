"""Figures in the paper's style (matplotlib, no pyplot state): metric heat-maps.

>>> from metriclearn.plots import metric_heatmap
>>> metric_heatmap([[1.0, 0.5], [0.5, 2.0]]).axes[0].get_title() != ""
True
"""

from metriclearn.plots.metric_heatmap import metric_heatmap

__all__ = ["metric_heatmap"]
