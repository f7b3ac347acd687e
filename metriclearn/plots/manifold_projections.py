"""Projections onto planar3's solution manifold under two metrics: the cheap shoulder on both tasks, the correlations.

The paper's Figs. "CheapShoulder" and "Correlation" show, in C-space, a target's solution curve
(the manifold, `metriclearn.plots.solution_curve.curve_points`, drawn black) and many starts
(black dots) joined to their Euclidean (gray) and their metric's (orange) nearest solutions
(`metriclearn.project`), each segment along start + t wrap(solution - start) and cut at the
shoulder's seam (`seam_segments`). For a correlated metric the direction of least cost, M's
eigenvector of the smallest eigenvalue, is drawn at each start as a green arrow: the metric's
projections run along it. Every panel's subtitle gives the mean absolute joint change of each
metric's solutions, the numbers behind "more shoulder, less wrist".

>>> CORRELATIONS[-1]
'negative_elbow_wrist:0.9'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from metriclearn import robots
from metriclearn.analysis.draws import draw_pairs, draw_starts_for
from metriclearn.analysis.families import named_metric
from metriclearn.analysis.figure_problems import SolutionPair, compare_metrics
from metriclearn.constraints import EndEffectorPosition
from metriclearn.plots.arm_drawing import ARM_STYLES
from metriclearn.plots.figure_settings import FigureSettings
from metriclearn.plots.solution_curve import curve_pieces, curve_points, seam_segments
from metriclearn.robots import PlanarArm

__all__ = ["CORRELATIONS", "ManifoldPanel", "cheap_shoulder_manifolds", "correlation_manifolds", "manifold_figure"]

#: The correlated metrics of Fig. "Correlation".
CORRELATIONS = ("positive_shoulder_elbow:0.9", "positive_elbow_wrist:0.9", "negative_elbow_wrist:0.9")
GREEN = "#2ca02c"
ARROW_LENGTH = 1.2  # rad


@dataclass(frozen=True)
class ManifoldPanel:
    """One target (2,), its starts' Euclidean and metric solutions (`SolutionPair`), the metric (3, 3) and its name;
    `arrows`: draw the metric's direction of least cost at the starts."""

    target: torch.Tensor
    pair: SolutionPair
    metric: torch.Tensor
    name: str
    title: str
    arrows: bool = False


def _segments(ax: Axes, arm: PlanarArm, pair: SolutionPair, ends: torch.Tensor, colour: str) -> None:
    ax.add_collection3d(Line3DCollection(seam_segments(arm, pair.starts, ends), colors=colour, linewidths=0.8))
    xyz = ends.numpy()
    ax.scatter(
        xyz[:, 0], xyz[:, 1], xyz[:, 2], color=colour, s=18, edgecolors="black", linewidths=0.3, depthshade=False
    )


def _least_cost(ax: Axes, panel: ManifoldPanel) -> None:
    """M's cheapest direction (its eigenvector of the smallest eigenvalue) as an arrow through every start."""
    direction = torch.linalg.eigh(panel.metric).eigenvectors[:, 0].numpy() * ARROW_LENGTH
    s = panel.pair.starts.numpy() - direction / 2
    ax.quiver(
        s[:, 0],
        s[:, 1],
        s[:, 2],
        *np.broadcast_to(direction, s.shape).T,
        color=GREEN,
        linewidths=1.6,
        arrow_length_ratio=0.25,
    )


def _mean_change(pair: SolutionPair, ends: torch.Tensor, arm: PlanarArm) -> str:
    change = arm.wrap(ends - pair.starts).abs().mean(0)
    return " ".join(f"{name} {value:.2f}" for name, value in zip(arm.joint_names, change.tolist()))


def _draw(ax: Axes, arm: PlanarArm, panel: ManifoldPanel) -> None:
    s, points = curve_points(arm, panel.target)
    pieces, _ = curve_pieces(arm, s, points)
    ax.add_collection3d(Line3DCollection(pieces, colors="black", linewidths=2.0))
    _segments(ax, arm, panel.pair, panel.pair.euclidean, ARM_STYLES["euclidean"]["color"])
    _segments(ax, arm, panel.pair, panel.pair.metric, ARM_STYLES["metric"]["color"])
    starts = panel.pair.starts.numpy()
    ax.scatter(starts[:, 0], starts[:, 1], starts[:, 2], color="black", s=8, depthshade=False)
    if panel.arrows:
        _least_cost(ax, panel)
    ax.set_xlim(-math.pi, math.pi)
    ax.set_ylim(float(arm.lower[1]), float(arm.upper[1]))
    ax.set_zlim(float(arm.lower[2]), float(arm.upper[2]))
    for axis, name in zip("xyz", arm.joint_names):
        getattr(ax, f"set_{axis}label")(name, fontsize=8, labelpad=-4)
    ax.tick_params(labelsize=6, pad=-2)
    ax.view_init(elev=22.0, azim=-58.0)
    ax.set_box_aspect(None, zoom=0.9)  # room inside the axes for the z label, which the layout does not see
    subtitle = (
        f"mean |change|, Euclidean: {_mean_change(panel.pair, panel.pair.euclidean, arm)}\n"
        f"{panel.name}: {_mean_change(panel.pair, panel.pair.metric, arm)}"
    )
    ax.set_title(f"{panel.title}\n{subtitle}", fontsize=7)


def manifold_figure(panels: Sequence[ManifoldPanel], rows: int, title: str, panel_size: float = 4.2) -> Figure:
    """The panels in a grid of `rows` rows, 3-D C-space axes each, one legend."""
    arm = robots.load("planar3")
    columns = -(-len(panels) // rows)
    figure = Figure(figsize=(panel_size * columns, panel_size * rows + 0.5), layout="constrained")
    for k, panel in enumerate(panels):
        _draw(figure.add_subplot(rows, columns, k + 1, projection="3d"), arm, panel)
    handles = [
        Line2D([], [], color="black", linewidth=2.0, label="solution manifold"),
        Line2D([], [], color="black", marker="o", linestyle="none", markersize=3, label="starts"),
        Line2D([], [], color=ARM_STYLES["euclidean"]["color"], marker="o", label="Euclidean projections"),
        Line2D([], [], color=ARM_STYLES["metric"]["color"], marker="o", label="the metric's projections"),
    ]
    if any(p.arrows for p in panels):
        handles.append(Line2D([], [], color=GREEN, label="direction of least cost"))
    ncols = len(handles) if columns > 1 else 2
    figure.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize=7, frameon=False)
    figure.suptitle(title, fontsize=9)
    return figure


def _panels(
    task: str, specs: Sequence[str], settings: FigureSettings, offset: int, arrows: bool
) -> list[ManifoldPanel]:
    """`settings.curve_starts` seeded starts of `task` for one seeded target, projected with Euclidean and each metric
    of `specs` (one panel each, in one batched projection)."""
    arm = robots.load("planar3")
    generator = settings.generator(offset)
    _, targets = draw_pairs(arm, task, 1, generator)
    starts = draw_starts_for(arm, task, targets[0], settings.curve_starts, generator)
    metrics = [named_metric(arm, spec) for spec in specs]
    pairs = compare_metrics(arm, torch.stack([m.matrix for m in metrics]), starts, EndEffectorPosition(targets[0]))
    return [
        ManifoldPanel(
            targets[0],
            pair,
            m.matrix,
            m.name,
            f"{task} target ({targets[0, 0]:.2f}, {targets[0, 1]:.2f}), {m.name}",
            arrows,
        )
        for m, pair in zip(metrics, pairs)
    ]


def cheap_shoulder_manifolds(settings: FigureSettings) -> Figure:
    """Fig. "CheapShoulder": a contraction target (top) and an expansion target (bottom), cheap shoulder vs Euclidean."""
    panels = [
        panel
        for k, task in enumerate(("contraction", "expansion"))
        for panel in _panels(task, ["cheap_shoulder:10"], settings, 30 + k, False)
    ]
    return manifold_figure(panels, rows=2, title="a cheap shoulder (orange) against Euclidean (gray)", panel_size=4.6)


def correlation_manifolds(settings: FigureSettings) -> Figure:
    """Fig. "Correlation": one contraction target, each correlated metric of `CORRELATIONS` with its cheap direction."""
    panels = _panels("contraction", CORRELATIONS, settings, 40, True)
    return manifold_figure(panels, rows=1, title="correlated metrics (orange) against Euclidean (gray)")
