"""The paper's jaco7 figures: the cover, the 7-DOF differences, the constant-correlation problems, the wrist roll.

Every one is drawn by `jaco7_figure`, the one place that decides how jaco7 looks (today the
link points' stick figure from the front and the side, `metriclearn.plots.arm_drawing`): a
renderer replaces that one function. The problems are fixed configurations (`COVER_START`,
the constant-correlation starts), except the bookshelf's, picked by
`metriclearn.analysis.bookshelf_goals.shelf_goals` with the diagonal naturalness-expansion metric
fitted to the shipped jaco7 answers (`metriclearn.analysis.cell_fits.shipped_fits`).

>>> COVER_START[3] < PI   # the elbow bent to one side of straight (pi)
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from matplotlib.figure import Figure

from metriclearn import robots
from metriclearn.analysis.bookshelf_goals import shelf_goals
from metriclearn.analysis.cell_fits import shipped_fits
from metriclearn.analysis.families import named_metric
from metriclearn.analysis.figure_problems import compare_solutions, visual_metric
from metriclearn.constraints import EndEffectorHeight, JointValue
from metriclearn.geometry.scene import SCENES, Scene
from metriclearn.plots.arm_drawing import ArmPanel, arm_figure
from metriclearn.plots.figure_settings import FigureSettings
from metriclearn.robots import Robot
from metriclearn.simulation.simulate import metric_from

__all__ = ["COVER_START", "constant_problems", "cover", "jaco7_figure", "seven_dof_differences", "wrist_roll"]

PI = math.pi
#: The cover's and the 7-DOF differences' start: shoulder pitched forward, elbow and wrist bent.
COVER_START = (0.0, 3.9, 0.0, 2.4, 0.0, 3.6, 0.0)
#: The 7-DOF differences' task: the hand at this height (m).
HEIGHT = 0.1
PITCH, YAW, ELBOW, WRIST_ROLL = 1, 2, 3, 4  # joint_2, joint_3 (the paper's shoulder yaw), joint_4, joint_5 (wrist roll)


def jaco7_figure(
    robot: Robot, panels: Sequence[ArmPanel], title: str, matrix: torch.Tensor | None = None, scene: Scene | None = None
) -> Figure:
    """The paper's jaco7 panels, drawn: the one call every jaco7 figure here goes through."""
    return arm_figure(robot, panels, title=title, matrix=matrix, panel_size=2.0, scene=scene)


def _moved(robot: Robot, start: torch.Tensor, q: torch.Tensor) -> float:
    """How far the link points moved from start to q: their summed distances (m)."""
    return float((robot.points(q) - robot.points(start)).norm(dim=-1).sum())


def cover(settings: FigureSettings) -> Figure:
    """Fig. "cover": the elbow (joint_4) to 90°, Euclidean against the metric of the arm's point motion at the start."""
    robot = robots.load("jaco7")
    start = torch.tensor(COVER_START, dtype=torch.float64)
    M = visual_metric(robot, start)
    pair = compare_solutions(robot, M, start[None], JointValue(ELBOW, torch.tensor([PI / 2], dtype=torch.float64)))
    moved = [_moved(robot, start, q[0]) for q in (pair.euclidean, pair.metric)]
    panel = ArmPanel(start, None, pair.euclidean[0], pair.metric[0], title="start to elbow at 90°")
    title = (
        f"elbow at 90°: Euclidean I (gray) moves the link points {moved[0]:.2f} m, "
        f"M = the points' metric at the start (orange) {moved[1]:.2f} m"
    )
    return jaco7_figure(robot, [panel], title, matrix=M)


def _yaw_elbow(robot: Robot, sign: float) -> torch.Tensor:
    correlations = torch.eye(robot.dof, dtype=torch.float64)
    correlations[YAW, ELBOW] = correlations[ELBOW, YAW] = 0.9 * sign
    return metric_from(torch.ones(robot.dof, dtype=torch.float64), correlations)


def seven_dof_differences(settings: FigureSettings) -> Figure:
    """Fig. "7dof_difference": the hand to `HEIGHT` from `COVER_START` under Euclidean, a cheap and an expensive elbow,
    and a positive and a negative shoulder-yaw/elbow correlation; each title gives the solution's joint changes (rad)."""
    robot = robots.load("jaco7")
    start = torch.tensor(COVER_START, dtype=torch.float64)
    metrics = [("Euclidean", torch.eye(robot.dof, dtype=torch.float64) / math.sqrt(robot.dof))]
    metrics += [(spec, named_metric(robot, spec).matrix) for spec in ("cheap_elbow:10", "expensive_elbow:10")]
    metrics += [("positive yaw-elbow 0.9", _yaw_elbow(robot, 1.0)), ("negative yaw-elbow 0.9", _yaw_elbow(robot, -1.0))]
    stacked = torch.stack([M for _, M in metrics])
    pair = compare_solutions(robot, stacked, start.expand(len(metrics), -1), EndEffectorHeight(HEIGHT))
    moved = robot.wrap(pair.metric - start)
    titles = [
        f"{name}\nΔ pitch {moved[k, PITCH]:+.2f} yaw {moved[k, YAW]:+.2f}\nelbow {moved[k, ELBOW]:+.2f}"  # a view wide
        for k, (name, _) in enumerate(metrics)
    ]
    panels = [ArmPanel(start, None, pair.metric[0], title=titles[0])]  # the Euclidean metric's own solution
    panels += [
        ArmPanel(start, None, pair.euclidean[k], pair.metric[k], title=titles[k]) for k in range(1, len(metrics))
    ]
    return jaco7_figure(
        robot, panels, f"the hand to {HEIGHT} m high under five metrics (orange; Euclidean's solution gray)"
    )


def constant_problems(settings: FigureSettings) -> Figure:
    """Fig. "constantproblems": the elbow to 90° from three starts, shoulder yaw 0, pi (the same pose with the joints
    mirrored) and pi/2, with one positive shoulder-pitch/elbow correlation."""
    robot = robots.load("jaco7")
    metric = named_metric(robot, "positive_shoulder_elbow:0.9")
    base = torch.tensor(COVER_START, dtype=torch.float64)
    mirrored = torch.tensor([0.0, base[1], PI, 2 * PI - base[3], 0.0, 2 * PI - base[5], 0.0], dtype=torch.float64)
    orthogonal = base.clone()
    orthogonal[YAW] = PI / 2
    starts = torch.stack([base, mirrored, orthogonal])
    bent = PI / 2 + PI * (starts[:, ELBOW] > PI).double()  # 90° on the side the start bends to
    pair = compare_solutions(robot, metric.matrix, starts, JointValue(ELBOW, bent))
    names = ("1) shoulder yaw 0", "2) yaw pi, mirrored joints", "3) shoulder yaw pi/2")
    panels = [
        ArmPanel(
            starts[i],
            None,
            pair.euclidean[i],
            pair.metric[i],
            title=f"{name}\nshoulder pitch moves {float(pair.metric[i, 1] - starts[i, 1]):+.2f} rad",
        )
        for i, name in enumerate(names)
    ]
    title = f"elbow at 90° with {metric.name} (orange) and Euclidean (gray)"
    return jaco7_figure(robot, panels, title, matrix=metric.matrix)


def wrist_roll(settings: FigureSettings) -> Figure:
    """Fig. "Learned7DOF": reaching for a book of the bookshelf with the diagonal naturalness-expansion metric fitted to
    the shipped jaco7 answers (orange) and Euclidean (gray), from the start where their goals differ most."""
    robot, shelf = robots.load("jaco7"), SCENES["bookshelf"]()
    M = shipped_fits("jaco7", settings.replicates, settings.seed).matrices["naturalness", "expansion"]
    goals = shelf_goals(robot, shelf, 4, M, "learned", settings.shelf_candidates, settings.seed)
    roll = [float(robot.wrap(q - goals.start)[WRIST_ROLL]) for q in (goals.euclidean, goals.metric)]
    panel = ArmPanel(goals.start, goals.target, goals.euclidean, goals.metric, title="reach for the book")
    title = (
        f"learned naturalness-expansion metric: wrist roll (joint_5) turns {roll[1]:+.2f} rad, "
        f"Euclidean {roll[0]:+.2f} rad"
    )
    return jaco7_figure(robot, [panel], title, matrix=M, scene=shelf)
