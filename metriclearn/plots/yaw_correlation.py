"""The fitted corr[joint_2, joint_4] as a function of the shoulder yaw, one panel per study size.

Each panel (a factor of `metriclearn.analysis.study_sizes`) shows the conditional metric's
curve over yaw in [-pi, pi] (mean over the draws, its 95% interval shaded), the per-band
constants at their bands' centres with their 95% intervals as error bars, and the one constant
metric's correlation as a dashed line: the table is `size_verdict.correlation_intervals`'.

>>> import pandas as pd
>>> table = pd.DataFrame({"factor": [1, 1, 1], "model": ["constant", "per-band", "conditional"],
...                       "where": ["all", "yaw 0", "curve"], "yaw": [float("nan"), 0.0, 0.0],
...                       "mean": [0.0, -0.5, -0.4], "lower": [-0.1, -0.7, -0.6], "upper": [0.1, -0.3, -0.2]})
>>> len(yaw_correlation_figure(table).axes)
1
"""

from __future__ import annotations

import math

import pandas as pd
from matplotlib.figure import Figure

__all__ = ["yaw_correlation_figure"]


def _panel(ax, cell: pd.DataFrame, label: str) -> None:
    curve = cell[cell["model"] == "conditional"].sort_values("yaw")
    if not curve.empty:
        ax.plot(curve["yaw"], curve["mean"], color="tab:orange", label="conditional")
        ax.fill_between(curve["yaw"], curve["lower"], curve["upper"], color="tab:orange", alpha=0.25, linewidth=0)
    bands = cell[cell["model"] == "per-band"]
    error = [bands["mean"] - bands["lower"], bands["upper"] - bands["mean"]]
    ax.errorbar(bands["yaw"], bands["mean"], yerr=error, fmt="o", color="black", capsize=3, label="per-band")
    for _, row in cell[cell["model"] == "constant"].iterrows():
        ax.axhline(row["mean"], color="gray", linestyle="--", label="constant")
    ax.axhline(0.0, color="lightgray", linewidth=0.5)
    ax.set_xlim(-math.pi - 0.3, math.pi + 0.3)  # the band at pi keeps its error bar
    ax.set_ylim(-1.0, 1.0)
    ax.set_xticks([-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi], ["-π", "-π/2", "0", "π/2", "π"])
    ax.set_title(label, fontsize=9)
    ax.set_xlabel("shoulder yaw (joint_3), rad")


def yaw_correlation_figure(intervals: pd.DataFrame) -> Figure:
    """One panel per factor of intervals (factor, model, where, yaw, mean, lower, upper)."""
    factors = sorted(intervals["factor"].unique())
    figure = Figure(figsize=(3.2 * len(factors), 3.2), layout="constrained")
    axes = figure.subplots(1, len(factors), sharey=True, squeeze=False)[0]
    for ax, factor in zip(axes, factors):
        _panel(ax, intervals[intervals["factor"] == factor], f"{factor}x the paper's study")
    axes[0].set_ylabel("corr[joint_2, joint_4]")
    axes[0].legend(fontsize=7, loc="lower left")
    return figure
