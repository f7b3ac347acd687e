"""Scenes drawn behind the arms: obstacles as the shapes they project to, the base plane, the books.

`draw_scene(ax, scene, view)` draws a `metriclearn.geometry.scene.Scene` in an orthographic
projection (two workspace axes, planar3's plane): a box as the convex outline of its projected corners, a sphere as a
disc, the base plane as the table's edge (a hatched band below z = 0) and the scene's targets
(the bookshelf's books) as small rectangles. `arm_figure(..., scene=...)` and `scene_figure`
put it behind a planar arm, translucent gray (overlapping boards show darker) so that the paper's colours stay readable, and
the survey's planar3 stimuli reuse it; a 3-D arm's scene is rendered with it (`metriclearn.plots.arm_render`).

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.geometry.scene import SCENES
>>> arm = robots.load("jaco7")
>>> start = torch.tensor([0.0, 3.6, 0.0, 2.0, 0.0, 3.0, 0.0], dtype=torch.float64)
>>> figure = scene_figure(arm, SCENES["bookshelf"](), start, torch.tensor([0.68, 0.0, 0.58], dtype=torch.float64))
>>> [axes.get_title() for axes in figure.axes]
['front view', 'right view']
"""

from __future__ import annotations

import itertools

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from metriclearn.geometry.scene import Box, Scene, Sphere
from metriclearn.robots import Robot

__all__ = ["OBSTACLE_STYLE", "draw_scene", "projection", "scene_figure"]

OBSTACLE_STYLE = {"facecolor": (0.55, 0.55, 0.55, 0.25), "edgecolor": "#6f6f6f", "linewidth": 0.8, "zorder": 0}
BOOK_STYLE = {"facecolor": "#8c564b", "edgecolor": "#5a3a30", "linewidth": 0.6, "zorder": 0.5}
#: A book's size (width, height) in the drawing, metres.
BOOK_SIZE = (0.04, 0.2)


def _turn(o, a, b) -> float:
    """The z component of (a - o) x (b - o): > 0 for a counter-clockwise turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points (n, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(sequence):
        out = []
        for p in sequence:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def projection(view: tuple[int, int] | np.ndarray, k: int) -> np.ndarray:
    """The (k, 2) matrix taking a workspace point to the drawing: two workspace axes (an `arm_drawing.VIEWS`
    view) or any orthonormal pair of columns (a camera's, as the survey's jaco7 pictures use)."""
    if isinstance(view, tuple):
        return np.eye(k)[:, list(view)]
    return np.asarray(view, dtype=np.float64)


def draw_scene(ax: Axes, scene: Scene, view: tuple[int, int] | np.ndarray = (0, 1), up: int = 2) -> np.ndarray:
    """Draw `scene` projected onto `view` on `ax`; returns the points (n, 2) drawn (for the limits).

    `view`: two workspace axes, or a (k, 2) orthonormal projection (`projection`). `up` is the
    workspace's vertical axis (2 for jaco7, 1 for planar3): the base plane shows as the line at 0
    where it is the view's vertical axis.
    """
    drawn = []
    for obstacle in scene.obstacles:
        to_picture = projection(view, len(obstacle.center))
        if isinstance(obstacle, Sphere):
            center = np.asarray(obstacle.center) @ to_picture
            ax.add_patch(Circle(center, obstacle.radius, **OBSTACLE_STYLE))
            drawn += [center - obstacle.radius, center + obstacle.radius]
        elif isinstance(obstacle, Box):
            k = len(obstacle.center)
            corners = np.array(list(itertools.product((-1.0, 1.0), repeat=k))) * np.asarray(obstacle.half_extents)
            world = np.asarray(obstacle.center) + corners @ np.asarray(obstacle.matrix()).T
            outline = _hull(world @ to_picture)
            ax.add_patch(Polygon(outline, closed=True, **OBSTACLE_STYLE))
            drawn += list(outline)
    for target in scene.targets:
        point = np.asarray(target) @ projection(view, len(target))
        width, height = BOOK_SIZE
        ax.add_patch(Rectangle((point[0] - width / 2, point[1] - 0.02), width, height, **BOOK_STYLE))
        drawn.append(point)
    if scene.floor and isinstance(view, tuple) and view[1] == up:
        ax.axhline(0.0, color="#8c8c8c", linewidth=1.0, zorder=0)
    return np.array(drawn).reshape(-1, 2)


def scene_figure(
    robot: Robot,
    scene: Scene,
    start: torch.Tensor,
    target: torch.Tensor,
    euclidean: torch.Tensor | None = None,
    metric: torch.Tensor | None = None,
    title: str | None = None,
) -> Figure:
    """One problem in its scene: the start, the target, the Euclidean and the metric's goals (jaco7: rendered, two views)."""
    from metriclearn.plots.arm_drawing import ArmPanel, arm_figure

    panel = ArmPanel(start=start, target=target, euclidean=euclidean, metric=metric)
    return arm_figure(robot, [panel], title=title, scene=scene, panel_size=3.2)
