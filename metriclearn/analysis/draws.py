"""One seeded draw of contraction or expansion problems, as the question generator defines the tasks.

Starts and targets follow `metriclearn.questions.generator`: a start is a uniform configuration within the
limits that is a `valid_pose` with its end effector in the start band; a target is the end
effector of another valid uniform configuration at a distance the task allows (`fits_task`).
They are drawn in batches and rejected together (the generator's distribution, not its random
stream: no choices are built, so no question is rejected for having too few of them).

A draw holds, for one task:

- `starts` (N, d) with their own `targets` (N, w) and `perturbed` (N, d): each start moved by
  `perturbation` radians (Euclidean norm in joint space) in a uniformly random direction;
- `collapse_targets` (T, w), the first T targets, and `collapse_starts` (T, N, d): N starts
  drawn for each of them (valid, in the band, the target at a distance the task allows).

>>> from metriclearn import robots
>>> draw = draw_task(robots.load("planar3"), "contraction", 5, 2, 0.01, torch.Generator().manual_seed(0))
>>> draw.starts.shape, draw.collapse_starts.shape
(torch.Size([5, 3]), torch.Size([2, 5, 3]))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.questions.generator import fits_task, valid_pose
from metriclearn.robots import Robot

__all__ = ["TASKS", "TaskDraw", "draw_task", "draw_pairs", "draw_starts_for"]

TASKS = ("contraction", "expansion")
#: Candidates drawn per batch, and the batches tried before giving up.
BATCH, MAX_BATCHES = 2048, 200


@dataclass(frozen=True)
class TaskDraw:
    """Problems of one task: see the module docstring for the shapes."""

    task: str
    starts: torch.Tensor
    targets: torch.Tensor
    perturbed: torch.Tensor
    collapse_targets: torch.Tensor
    collapse_starts: torch.Tensor


def _accepted(
    robot: Robot, n: int, what: str, candidates: Callable[[], tuple[torch.Tensor, ...]]
) -> tuple[torch.Tensor, ...]:
    """The first n accepted rows of the batches `candidates()` returns as (tensors..., accepted mask)."""
    kept: list[tuple[torch.Tensor, ...]] = []
    count = 0
    for _ in range(MAX_BATCHES):
        *tensors, ok = candidates()
        kept.append(tuple(t[ok] for t in tensors))
        count += int(ok.sum())
        if count >= n:
            return tuple(torch.cat(parts)[:n] for parts in zip(*kept))
    raise MetricLearnError(f"{robot.name}: found {count} of the {n} {what} in {MAX_BATCHES * BATCH} candidates")


def draw_pairs(robot: Robot, task: str, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """n starts (n, d) and targets (n, w) that make `task` problems."""

    def candidates() -> tuple[torch.Tensor, ...]:
        start, goal = robot.sample(BATCH, generator), robot.sample(BATCH, generator)
        target = robot.end_effector(goal)
        return start, target, valid_pose(robot, start) & valid_pose(robot, goal) & fits_task(robot, task, start, target)

    return _accepted(robot, n, f"{task} start-target pairs", candidates)


def draw_starts_for(robot: Robot, task: str, target: torch.Tensor, n: int, generator: torch.Generator) -> torch.Tensor:
    """n starts (n, d) that make `task` problems with the one target (w,)."""

    def candidates() -> tuple[torch.Tensor, ...]:
        start = robot.sample(BATCH, generator)
        return start, valid_pose(robot, start) & fits_task(robot, task, start, target.expand(BATCH, -1))

    (starts,) = _accepted(robot, n, f"{task} starts for target {target.tolist()}", candidates)
    return starts


def _within_limits(robot: Robot, q: torch.Tensor) -> torch.Tensor:
    """q (..., d) with each limited joint that left its limits reflected back at the limit it crossed (a start the robot
    can hold, no farther from where it was than the perturbation took it); continuous joints as they are."""
    above, below = 2 * robot.upper - q, 2 * robot.lower - q
    reflected = torch.where(q > robot.upper, above, torch.where(q < robot.lower, below, q))
    return torch.where(robot.continuous, q, reflected)


def draw_task(
    robot: Robot, task: str, n_starts: int, n_targets: int, perturbation: float, generator: torch.Generator
) -> TaskDraw:
    """One draw for `task`: n_starts problems (and their perturbed starts), n_targets collapse targets of n_starts starts each."""
    if task not in TASKS:
        raise MetricLearnError(f"task {task!r}; expected one of {TASKS}")
    if n_starts < 1 or not 1 <= n_targets <= n_starts:
        raise MetricLearnError(
            f"n_starts={n_starts}, n_targets={n_targets}; expected n_starts >= 1 and 1 <= n_targets <= n_starts"
        )
    starts, targets = draw_pairs(robot, task, n_starts, generator)
    direction = torch.randn(starts.shape, generator=generator, dtype=torch.float64)
    perturbed = _within_limits(robot, starts + perturbation * direction / direction.norm(dim=-1, keepdim=True))
    collapse_targets = targets[:n_targets]
    collapse_starts = torch.stack([draw_starts_for(robot, task, t, n_starts, generator) for t in collapse_targets])
    return TaskDraw(task, starts, targets, perturbed, collapse_targets, collapse_starts)
