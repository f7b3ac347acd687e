"""`EvaluationData`: the questions, answers, model and (simulated data) ground truth that an evaluation works on.

One (criterion, task) of a dataset folder, as `metriclearn-train` selects it, with the model
(metric family, normalisation, options; the robot's dof and continuous joints) and, for a
simulated dataset, the ground-truth metric of each question (metadata.yaml's
``ground_truth.populations[criterion][task].metric``, the population metric the simulated
participants varied around).

>>> data = EvaluationData.load("datasets/planar3_sim", "naturalness", "contraction", "full")
>>> data.counts.shape, data.truth.shape, data.model.family
(torch.Size([18, 4]), torch.Size([18, 3, 3]), 'full')
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import torch

from metriclearn import robots
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.heldout import Model
from metriclearn.learning.run_directory import file_sha256

__all__ = ["EvaluationData", "ground_truth_metrics"]


def ground_truth_metrics(metadata: Mapping, criterion: str, tasks: list[str], file: str) -> torch.Tensor | None:
    """The ground-truth metric of each question by its task: (n, d, d); None when the data are not simulated."""
    if not metadata.get("simulated"):
        return None
    populations = metadata.get("ground_truth", {}).get("populations", {})
    found = {}
    for task in sorted(set(tasks)):
        entry = populations.get(criterion, {}).get(task, {}) if isinstance(populations.get(criterion), Mapping) else {}
        if not isinstance(entry, Mapping) or "metric" not in entry:
            raise MetricLearnError(
                f"{file}: ground_truth.populations.{criterion}.{task}.metric is missing; a simulated "
                "dataset records each population's metric (d x d) there"
            )
        try:
            found[task] = torch.tensor(entry["metric"], dtype=torch.float64)
        except (TypeError, ValueError):
            raise MetricLearnError(
                f"{file}: ground_truth.populations.{criterion}.{task}.metric is not a d x d matrix of "
                f"numbers: {entry['metric']!r}"
            ) from None
    return torch.stack([found[task] for task in tasks])


@dataclass(frozen=True)
class EvaluationData:
    """start (n, d), choices (n, m, d), counts (n, m) of every participant, participant_counts (P, n, m), ..."""

    path: Path
    criterion: str
    task: str | None
    robot: robots.Robot
    model: Model
    question_ids: list[int]
    participant_ids: tuple[str, ...]
    start: torch.Tensor
    choices: torch.Tensor
    counts: torch.Tensor
    participant_counts: torch.Tensor
    truth: torch.Tensor | None
    dataset_sha256: str
    metadata: dict

    @classmethod
    def load(
        cls,
        path: str | Path,
        criterion: str,
        task: str | None,
        family: str,
        normalization: str = "frobenius",
        options: Mapping[str, object] | None = None,
    ) -> EvaluationData:
        data = load_dataset(path)
        selection = PreferenceDataset(data, criterion, task)
        if not len(selection):
            raise MetricLearnError(
                f"{data.path} has no {task} questions; expected task in {sorted(set(data.questions['task']))}"
            )
        robot = robots.load(data.robot)
        model = Model(family, robot.dof, robot.continuous.tolist(), normalization, dict(options or {}))
        tasks = data.questions.set_index("question_id").loc[selection.question_ids, "task"].tolist()
        truth = ground_truth_metrics(data.metadata, criterion, tasks, str(data.path / "metadata.yaml"))
        # the answers and questions evaluated: a resumed bootstrap must find the same ones
        digest = hashlib.sha256(
            "".join(file_sha256(data.path / name) for name in ("questions.csv", "responses.csv")).encode()
        ).hexdigest()
        batch = selection.batch()
        return cls(
            data.path,
            criterion,
            task,
            robot,
            model,
            selection.question_ids,
            selection.participant_ids,
            batch["start"],
            batch["choices"],
            batch["counts"],
            selection.participant_counts,
            truth,
            digest,
            data.metadata,
        )

    @property
    def joint_names(self) -> list[str]:
        return list(self.robot.joint_names)
