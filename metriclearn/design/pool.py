"""The candidate pool a design selects from: questions of the paper's generator, and the generator's filters.

`draw_pool` draws the candidates with `metriclearn.questions.generator.generate` itself (the same
sampler, start band, contraction/expansion target bands, the elbow's no-flip rule, joint limits
and collision rule, in the robot's scene or a given one). `check_pool` runs those filters again on
every candidate of a pool, so a pool that did not come from the generator (a hand-made or edited
questions table) is refused before anything is selected from it: a selection can only return
questions the generator would have admitted.

>>> from metriclearn import robots
>>> pool = draw_pool(robots.load("planar3"), n_contraction=2, n_expansion=1, seed=0)
>>> len(pool), pool.tasks
(3, ['contraction', 'contraction', 'expansion'])
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd
import torch

from metriclearn.data.format import TARGET_TOLERANCE, TASKS, choice_count, question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene
from metriclearn.questions.generator import admissible, fits_task, generate, valid_pose
from metriclearn.robots import Robot

__all__ = ["Pool", "draw_pool", "check_pool"]


@dataclass(frozen=True)
class Pool:
    """Candidate questions for one robot: `questions` in the questions.csv schema (row r is candidate r),
    the `scene` they stay clear of (None: the robot's own) and the generator's `seed` (None: not drawn here)."""

    robot: Robot
    questions: pd.DataFrame
    scene: Scene | None = None
    seed: int | None = None

    def __len__(self) -> int:
        return len(self.questions)

    @property
    def m(self) -> int:
        """Choices per question."""
        return choice_count(list(self.questions.columns), self.robot.joint_names)

    @property
    def tasks(self) -> list[str]:
        """Each candidate's task, in row order."""
        return self.questions["task"].tolist()

    def tensors(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """targets (N, workspace_dim), starts (N, d), choices (N, m, d), float64, in row order."""
        return question_tensors(self.questions, self.robot.joint_names, self.m, self.robot.workspace_dim)

    def record(self) -> dict[str, Any]:
        """What metadata.yaml records of the pool: the generator, its size per task and seed, the scene."""
        return {
            "generator": "metriclearn.questions.generator.generate",
            "size": len(self),
            "n_contraction": self.tasks.count("contraction"),
            "n_expansion": self.tasks.count("expansion"),
            "seed": self.seed,
            "scene": None if self.scene is None else self.scene.name,
        }


def draw_pool(
    robot: Robot,
    n_contraction: int,
    n_expansion: int,
    m: int = 4,
    seed: int = 0,
    scene: Scene | None = None,
    progress: bool = False,
) -> Pool:
    """`n_contraction + n_expansion` candidates drawn by the paper's generator (`generate`, same seed, same filters)."""
    questions = generate(robot, n_contraction, n_expansion, m=m, seed=seed, progress=progress, scene=scene)
    return Pool(robot, questions, scene, seed)


def check_pool(pool: Pool) -> None:
    """MetricLearnError naming the first candidate that the generator's filters reject.

    A candidate passes when its start is a valid pose and fits its task's start band, its target lies
    in the task's distance band, and every choice reaches the target (within `TARGET_TOLERANCE`), keeps
    the elbow on the start's side, is within the joint limits and collision-free (`admissible`).
    """
    robot = pool.robot
    if len(pool) == 0:
        raise MetricLearnError("the candidate pool is empty; expected questions drawn by draw_pool")
    targets, starts, choices = pool.tensors()
    reach = (robot.kinematics.position(choices) - targets[:, None, :]).norm(dim=-1) <= TARGET_TOLERANCE
    choice_ok = admissible(robot, starts[:, None, :], choices, pool.scene) & reach
    tasks = pool.questions["task"].to_numpy()
    task_ok = valid_pose(robot, starts, pool.scene)
    for task in TASKS:
        rows = torch.tensor(tasks == task)
        task_ok[rows] &= fits_task(robot, task, starts[rows], targets[rows])
    task_ok &= torch.tensor(pd.Series(tasks).isin(TASKS).to_numpy())
    passed = task_ok & choice_ok.all(-1)
    if not bool(passed.all()):
        row = int((~passed).nonzero()[0])
        reason = (
            "its start or target is outside the task's bands or collides"
            if not task_ok[row]
            else (
                f"choices {(~choice_ok[row]).nonzero().flatten().tolist()} miss the target, flip the elbow, leave the "
                "joint limits or collide"
            )
        )
        raise MetricLearnError(
            f"candidate pool row {row} (question_id {int(pool.questions['question_id'].iloc[row])}, task "
            f"{pool.tasks[row]!r}) fails the generator's filters: {reason}; a pool holds questions of draw_pool"
        )
