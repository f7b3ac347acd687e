"""Arm drawings in the paper's style: the start black, Euclidean's solution gray, the metric's orange, the target red.

A figure is a row of panels, as in the paper's Fig. "Intuitive"; each panel shows one problem
(`ArmPanel`: a start, a target and the solutions), optionally with its metric's tiles
(`metric_heatmap`) below it, and the participants' favourite choice dashed blue where known.
A planar arm is drawn in its plane as its link points' polyline (`Robot.points`); a 3-D arm
(jaco7) is rendered from its meshes through the cameras of `metriclearn.plots.arm_render.VIEWS`
(`render_configurations`), the panel's configurations overlaid in their colours, in the scene
(the robot's own, the table, unless one is given). `examples_figure` draws
`metriclearn.analysis.solution_examples.QuestionSolutions`.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("planar3")
>>> panel = ArmPanel(start=torch.tensor([0.3, 2.0, 3.5], dtype=torch.float64), target=torch.tensor([1.0, 0.8]),
...                  euclidean=torch.tensor([0.5, 2.2, 3.0], dtype=torch.float64))
>>> [axes.get_title() for axes in arm_figure(arm, [panel, panel]).axes]
['', '']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from metriclearn.analysis.solution_examples import QuestionSolutions
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene, robot_scene
from metriclearn.plots.arm_render import VIEWS as RENDERED_VIEWS
from metriclearn.plots.arm_render import render_configurations
from metriclearn.plots.metric_heatmap import metric_heatmap
from metriclearn.plots.scene_drawing import draw_scene
from metriclearn.robots import Robot

__all__ = ["ARM_STYLES", "ArmPanel", "VIEWS", "arm_figure", "draw_arm", "examples_figure"]

#: How each configuration of a panel is drawn, in drawing order (later on top).
ARM_STYLES = {
    "start": {"color": "black", "linewidth": 2.0, "label": "start"},
    "euclidean": {"color": "#999999", "linewidth": 4.0, "label": "Euclidean solution"},
    "favourite": {"color": "#1f77b4", "linewidth": 2.0, "linestyle": "--", "label": "participants' favourite"},
    "metric": {"color": "#ff7f0e", "linewidth": 2.5, "label": "metric's solution"},
}
TARGET_STYLE = {"color": "red", "marker": "o", "markersize": 7, "linestyle": "none", "label": "target"}
#: Per workspace dimension, the views: (name, the two workspace axes drawn as x and y, or the camera rendered through).
VIEWS = {2: (("", (0, 1)),), 3: tuple((f"{name} view", name) for name in RENDERED_VIEWS)}
#: A rendered panel's pixels on a side, and the opacity of its arms (overlaid arms show through each other).
RENDER_PIXELS, RENDER_ALPHA = 320, 0.8


@dataclass(frozen=True)
class ArmPanel:
    """One problem: start (d,), target (workspace_dim,; None for a task without a point, e.g. a joint value), the
    solutions (d,) that are known, the metric (d, d) to tile."""

    start: torch.Tensor
    target: torch.Tensor | None
    euclidean: torch.Tensor | None = None
    metric: torch.Tensor | None = None
    favourite: torch.Tensor | None = None
    matrix: torch.Tensor | None = None
    title: str = ""

    def configurations(self) -> dict[str, torch.Tensor]:
        """The configurations to draw, by ARM_STYLES key, in drawing order."""
        return {key: getattr(self, key) for key in ARM_STYLES if getattr(self, key) is not None}


def draw_arm(ax: Axes, robot: Robot, q: torch.Tensor, view: tuple[int, int] = (0, 1), **style) -> np.ndarray:
    """Draw configuration q (d,) as its link points' polyline on `ax`, joints as dots; returns the points (P, 2) drawn."""
    points = robot.points(torch.as_tensor(q, dtype=torch.float64)).detach().numpy()[:, list(view)]
    ax.plot(
        points[:, 0],
        points[:, 1],
        solid_capstyle="round",
        marker="o",
        markersize=style.get("linewidth", 2.0) + 1.5,
        **style,
    )
    return points


def _render_panel(ax: Axes, robot: Robot, panel: ArmPanel, camera: str, scene: Scene | None) -> None:
    """The panel's configurations rendered together through `camera`, each in its style's colour."""
    drawn = panel.configurations()
    colors = [to_rgba(ARM_STYLES[key]["color"], RENDER_ALPHA) for key in drawn]
    qs = torch.stack([torch.as_tensor(q, dtype=torch.float64) for q in drawn.values()])
    scene = robot_scene(robot) if scene is None else scene
    ax.imshow(render_configurations(robot, qs, scene, panel.target, camera, RENDER_PIXELS, colors))
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_panel(
    ax: Axes, robot: Robot, panel: ArmPanel, view: tuple[int, int] | str, scene: Scene | None = None
) -> None:
    if isinstance(view, str):
        return _render_panel(ax, robot, panel, view, scene)
    drawn = [draw_scene(ax, scene, view, robot.workspace_dim - 1)] if scene is not None else []
    drawn += [draw_arm(ax, robot, q, view, **ARM_STYLES[key]) for key, q in panel.configurations().items()]
    if panel.target is not None:
        target = np.asarray(torch.as_tensor(panel.target, dtype=torch.float64))[list(view)]
        ax.plot(target[0], target[1], **TARGET_STYLE)
        drawn.append(target[None])
    ax.plot(0.0, 0.0, marker="s", color="black", markersize=6, linestyle="none")  # the base
    extent = np.vstack([*drawn, np.zeros((1, 2))])
    low, high = extent.min(0), extent.max(0)
    middle, half = (low + high) / 2, (high - low).max() / 2 * 1.15 + 0.05
    ax.set_xlim(middle[0] - half, middle[0] + half)
    ax.set_ylim(middle[1] - half, middle[1] + half)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def arm_figure(
    robot: Robot,
    panels: Sequence[ArmPanel],
    title: str | None = None,
    matrix: torch.Tensor | None = None,
    panel_size: float = 2.4,
    scene: Scene | None = None,
) -> Figure:
    """Panels side by side (two views each for a 3-D arm), the tiles of the panels that have a matrix below them and,
    with `matrix` (d, d), the tiles of the metric all panels share at the row's right end; `scene` drawn behind
    every panel (`scene_drawing.draw_scene`)."""
    if not panels:
        raise MetricLearnError("arm_figure: no panels; expected at least one ArmPanel")
    views = VIEWS[robot.workspace_dim]
    below = any(p.matrix is not None for p in panels)
    columns = len(panels) * len(views)
    side = 0.0 if matrix is None else max(panel_size, 0.5 * robot.dof + 0.8)  # room for d x d numbered tiles
    height = panel_size * (1.9 if below else 1.0) + 0.5
    figure = Figure(figsize=(panel_size * columns + side, max(height, side if side else 0.0)), layout="constrained")
    grid = figure.add_gridspec(
        2 if below else 1,
        columns + (matrix is not None),
        height_ratios=[1.0, 0.9] if below else None,
        width_ratios=[panel_size] * columns + ([side] if side else []),
    )
    for p, panel in enumerate(panels):
        for v, (name, view) in enumerate(views):
            ax = figure.add_subplot(grid[0, p * len(views) + v])
            _draw_panel(ax, robot, panel, view, scene)
            ax.set_title("\n".join(x for x in (panel.title if v == 0 else "", name) if x), fontsize=8)
        if panel.matrix is not None:
            tiles = figure.add_subplot(grid[1, p * len(views) : (p + 1) * len(views)])
            metric_heatmap(panel.matrix, robot.joint_names, title="", ax=tiles)
            tiles.tick_params(labelsize=7)  # a panel's width holds the joint names side by side
    if matrix is not None:
        metric_heatmap(matrix, robot.joint_names, title="the metric", ax=figure.add_subplot(grid[:, -1]))
    used = [key for key in ARM_STYLES if any(key in p.configurations() for p in panels)]
    handles = [Line2D([], [], **ARM_STYLES[key]) for key in used]
    handles += [Line2D([], [], **TARGET_STYLE)] if any(p.target is not None for p in panels) else []
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7, frameon=False)
    if title:
        figure.suptitle(title, fontsize=9)
    return figure


def examples_figure(
    robot: Robot, solutions: QuestionSolutions, matrix: torch.Tensor | None = None, title: str | None = None
) -> Figure:
    """One panel per question of `solutions`: start, Euclidean, favourite and learned solution, in the scene they were
    solved in; M's tiles at the end."""
    panels = [
        ArmPanel(
            solutions.starts[i],
            solutions.targets[i],
            solutions.euclidean[i],
            solutions.learned[i],
            solutions.favourite[i],
            title=f"question {qid} (favourite {solutions.favourite_share[i].item():.0%})",
        )
        for i, qid in enumerate(solutions.question_ids)
    ]
    return arm_figure(
        robot, panels, title, matrix, panel_size=2.4 if robot.workspace_dim == 2 else 2.0, scene=solutions.scene
    )
