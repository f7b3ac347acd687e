"""Example solutions of a dataset's questions: the learned metric's, Euclidean's and the participants' favourite.

For the first `count` questions of a `PreferenceDataset` (in its order, so the choice is
deterministic) it projects each question's start onto its end-effector target twice in one
batched `metriclearn.project` call, with the learned M and with the paper's Euclidean I/sqrt(d),
both collision-free in the dataset's scene (`metriclearn.geometry.scene.dataset_scene`: the rule its
questions' choices obey), and takes the choice most participants picked (the lowest choice index among ties). The arm
drawings of TensorBoard and of the HTML report are made from these
(`metriclearn.plots.arm_drawing.examples_figure`).

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> dataset = PreferenceDataset(load_dataset("datasets/planar3_sim"), "closeness", "contraction")
>>> examples = question_solutions(robots.load("planar3"), dataset, torch.eye(3, dtype=torch.float64), count=2)
>>> examples.question_ids, examples.learned.shape, bool(torch.allclose(examples.learned, examples.euclidean))
([0, 1], torch.Size([2, 3]), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from metriclearn.constraints import EndEffectorPosition
from metriclearn.data import PreferenceDataset
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene, dataset_scene
from metriclearn.model.metrics import Metric
from metriclearn.projection import project
from metriclearn.projection.inputs import matrices_at
from metriclearn.robots import Robot

__all__ = ["QuestionSolutions", "question_solutions"]


@dataclass(frozen=True)
class QuestionSolutions:
    """n questions: ids, targets (n, workspace_dim), starts, learned, euclidean and favourite (n, d) float64,
    and the share of the answers that went to the favourite (n,); the dataset's scene they were solved in."""

    question_ids: list[int]
    targets: torch.Tensor
    starts: torch.Tensor
    learned: torch.Tensor
    euclidean: torch.Tensor
    favourite: torch.Tensor
    favourite_share: torch.Tensor
    scene: Scene


def question_solutions(
    robot: Robot, dataset: PreferenceDataset, M: torch.Tensor | Metric, count: int = 4
) -> QuestionSolutions:
    """The solutions of the first `count` questions of `dataset` (fewer if it has fewer) under M (d, d) and I/sqrt(d).

    M may be a metric module (`metriclearn.load_metric`'s): a conditional one solves each question with the M of its
    own start."""
    if count < 1:
        raise MetricLearnError(f"question_solutions: count={count!r}; expected at least 1")
    M = M if isinstance(M, Metric) else torch.as_tensor(M, dtype=torch.float64).detach()
    if not isinstance(M, Metric) and M.shape != (robot.dof, robot.dof):
        raise MetricLearnError(
            f"question_solutions: M of shape {tuple(M.shape)} for {robot.name}; expected ({robot.dof}, {robot.dof})"
        )
    n = min(count, len(dataset))
    batch = dataset.batch()
    ids = batch["question_id"][:n].tolist()
    row_of = {qid: row for row, qid in enumerate(dataset.data.questions["question_id"].tolist())}
    targets = dataset.data.tensors()[0][[row_of[q] for q in ids]]
    starts, choices, counts = batch["start"][:n], batch["choices"][:n], batch["counts"][:n]
    euclidean = torch.eye(robot.dof, dtype=torch.float64) / math.sqrt(robot.dof)
    metrics = torch.stack([matrices_at(robot, M, starts), euclidean.expand(n, -1, -1)])  # (2, n, d, d): one call
    scene = dataset_scene(dataset.data.metadata, robot)
    solved = project(
        robot,
        metrics,
        starts.expand(2, -1, -1),
        EndEffectorPosition(targets.expand(2, -1, -1)),
        collision_free=True,
        scene=scene,
    )
    best = counts.argmax(-1)  # argmax returns the first of equal maxima
    return QuestionSolutions(
        ids,
        targets,
        starts,
        solved.q[0],
        solved.q[1],
        choices[torch.arange(n), best],
        counts[torch.arange(n), best] / counts.sum(-1),
        scene,
    )
