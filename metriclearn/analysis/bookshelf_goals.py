"""The metric's effect in a scene: from one start, the Euclidean and the metric's collision-free goals for a book.

`goal_metric` is a trained checkpoint's metric or the paper's population metric of a criterion
and task (`metriclearn.simulation.ground_truth`, as the shipped jaco7 data simulate it).
`bookshelf_goals` projects seeded starts clear of the bookshelf onto a book's position with both
metrics (`project(..., collision_free=True, scene=bookshelf)`) and keeps the start whose two
goals lie farthest apart (largest wrapped joint difference), so that the metric's effect shows;
``scripts/goal_figure.py`` draws it (`metriclearn.plots.scene_figure`).

>>> from metriclearn import robots
>>> metric, label = goal_metric(robots.load("jaco7"))
>>> tuple(metric.shape), label
((7, 7), "the paper's naturalness expansion metric")
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from metriclearn.constraints import EndEffectorPosition
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.reference_starts import reference_start
from metriclearn.geometry.scene import Scene
from metriclearn.learning.checkpoint import load_metric
from metriclearn.model.metrics import Metric
from metriclearn.projection import project
from metriclearn.projection.inputs import matrices_at
from metriclearn.questions.generator import valid_pose
from metriclearn.robots import Robot
from metriclearn.simulation import ground_truth
from metriclearn.simulation.simulate import metric_from

__all__ = ["ShelfGoals", "bookshelf_goals", "goal_metric", "shelf_goals"]


def goal_metric(
    robot: Robot, checkpoint: str | Path | None = None, criterion: str = "naturalness", task: str = "expansion"
) -> tuple[torch.Tensor | Metric, str]:
    """The (d, d) metric and its label: the checkpoint's (a conditional checkpoint's module, M per start), or else
    the paper's population metric of (criterion, task).

    MetricLearnError for an unknown criterion or a metric of another size than the robot's.
    """
    if checkpoint:
        loaded, label = load_metric(checkpoint), str(checkpoint)
        if loaded.conditional:
            matrices_at(robot, loaded, reference_start(robot))  # refuses a module of another robot
            return loaded, label
        metric = loaded.matrix().detach().double()
    else:
        per_task = ground_truth.populations(robot.name).get(criterion)
        if per_task is None:
            raise MetricLearnError(
                f"--criterion {criterion!r}: expected one of {sorted(ground_truth.populations(robot.name))}"
            )
        metric, label = metric_from(*per_task[task]), f"the paper's {criterion} {task} metric"
    if metric.shape != (robot.dof, robot.dof):
        raise MetricLearnError(
            f"{label}: a {tuple(metric.shape)} metric; expected {robot.name}'s ({robot.dof}, {robot.dof})"
        )
    return metric, label


@dataclass(frozen=True)
class ShelfGoals:
    """The metric's label, the start (d,) and target (3,) shown, the Euclidean and the metric's goals (d,) from it,
    and per goal (Euclidean, metric) its cost and clearance (m)."""

    label: str
    start: torch.Tensor
    target: torch.Tensor
    euclidean: torch.Tensor
    metric: torch.Tensor
    costs: tuple[float, float]
    clearances: tuple[float, float]


def bookshelf_goals(
    robot: Robot,
    shelf: Scene,
    book: int,
    checkpoint: str | Path | None = None,
    criterion: str = "naturalness",
    task: str = "expansion",
    candidates: int = 64,
    seed: int = 0,
) -> ShelfGoals:
    """Of `candidates` seeded starts clear of `shelf`, the one whose Euclidean and `goal_metric` goals for book
    `book` (0-based, `shelf.targets`) lie farthest apart.

    MetricLearnError for a book out of range, a bad metric (`goal_metric`) or no start with both goals.
    """
    metric, label = goal_metric(robot, checkpoint, criterion, task)
    return shelf_goals(robot, shelf, book, metric, label, candidates, seed)


def shelf_goals(
    robot: Robot,
    shelf: Scene,
    book: int,
    metric: torch.Tensor | Metric,
    label: str,
    candidates: int = 64,
    seed: int = 0,
) -> ShelfGoals:
    """`bookshelf_goals` for a given (d, d) metric or metric module (a conditional one: M at each start), named
    `label` (e.g. one fitted to a dataset)."""
    if not 0 <= book < len(shelf.targets):
        raise MetricLearnError(f"--book {book}: expected 0..{len(shelf.targets) - 1}")
    q = robot.sample(8 * candidates, torch.Generator().manual_seed(seed))
    starts = q[valid_pose(robot, q, shelf)][:candidates]
    target = torch.tensor(shelf.targets[book], dtype=torch.float64)
    constraint = EndEffectorPosition(target)
    euclidean_metric = torch.eye(robot.dof, dtype=torch.float64) / robot.dof**0.5
    n = len(starts)
    metrics = torch.stack([euclidean_metric.expand(n, -1, -1), matrices_at(robot, metric, starts)])  # one batch
    goals = project(robot, metrics, starts.expand(2, -1, -1), constraint, collision_free=True, scene=shelf)
    both = goals.feasible[0] & goals.feasible[1]
    if not both.any():
        raise MetricLearnError(f"no start of {n} has collision-free goals for book {book}; try more --candidates")
    apart = torch.where(both, robot.wrap(goals.q[0] - goals.q[1]).abs().amax(-1), -1.0)
    i = int(apart.argmax())
    return ShelfGoals(
        label,
        starts[i],
        target,
        goals.q[0, i],
        goals.q[1, i],
        (float(goals.cost[0, i]), float(goals.cost[1, i])),
        (float(goals.clearance[0, i]), float(goals.clearance[1, i])),
    )
