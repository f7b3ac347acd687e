"""`EvaluationData`: the questions, answers, model and (simulated data) ground truth that an evaluation works on.

One (criterion, task) of a dataset folder, as `metriclearn-train` selects it, with the model
(metric family, normalisation, options; the robot's dof and continuous joints) and, for a
simulated dataset, per question the population metric (metadata.yaml's
``ground_truth.populations[criterion][task].metric``, which the simulated participants varied
around) and the truth: the simulation's own answer probabilities
(`metriclearn.simulation.expected_answers.expected_answer_probabilities` with the settings
metadata.yaml records: the Euclidean-minded share, beta, lapse, the participants' variation).

>>> data = EvaluationData.load("datasets/planar3_sim", "naturalness", "contraction", "full")
>>> data.counts.shape, data.population_metric.shape, data.truth.shape, data.model.family
(torch.Size([18, 4]), torch.Size([18, 3, 3]), torch.Size([18, 4]), 'full')
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from metriclearn import robots
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.heldout import Model
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.evaluation.reference_starts import reference_starts
from metriclearn.learning.durable_files import file_sha256
from metriclearn.simulation.expected_answers import expected_answer_probabilities
from metriclearn.simulation.simulate import ParticipantVariation

__all__ = ["EvaluationData", "ground_truth_metrics", "truth_probabilities"]


def _population(metadata: Mapping, criterion: str, task: str, key: str, file: str) -> torch.Tensor:
    """``ground_truth.populations[criterion][task][key]`` as a float64 tensor, or MetricLearnError naming the key."""
    populations = metadata.get("ground_truth", {}).get("populations", {})
    entry = populations.get(criterion, {}).get(task, {}) if isinstance(populations.get(criterion), Mapping) else {}
    if not isinstance(entry, Mapping) or key not in entry:
        raise MetricLearnError(
            f"{file}: ground_truth.populations.{criterion}.{task}.{key} is missing; a simulated "
            f"dataset records each population's {key} there"
        )
    try:
        return torch.tensor(entry[key], dtype=torch.float64)
    except (TypeError, ValueError):
        raise MetricLearnError(
            f"{file}: ground_truth.populations.{criterion}.{task}.{key} is not numbers: {entry[key]!r}"
        ) from None


def ground_truth_metrics(metadata: Mapping, criterion: str, tasks: list[str], file: str) -> torch.Tensor | None:
    """The population metric of each question by its task: (n, d, d); None when the data are not simulated."""
    if not metadata.get("simulated"):
        return None
    found = {task: _population(metadata, criterion, task, "metric", file) for task in sorted(set(tasks))}
    return torch.stack([found[task] for task in tasks])


def truth_probabilities(
    metadata: Mapping,
    criterion: str,
    tasks: list[str],
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool],
    file: str,
) -> torch.Tensor | None:
    """The simulation's own answer probabilities of each question (n, m) of start (n, d), choices (n, m, d) by its task
    (`expected_answer_probabilities` with the recorded settings); None when the data are not simulated."""
    if not metadata.get("simulated"):
        return None
    probs = torch.empty(choices.shape[:-1], dtype=torch.float64)
    for task in sorted(set(tasks)):
        rows = torch.tensor([i for i, t in enumerate(tasks) if t == task])
        cell = recorded_simulation(metadata, criterion, task)
        probs[rows] = expected_answer_probabilities(
            _population(metadata, criterion, task, "costs", file),
            _population(metadata, criterion, task, "correlations", file),
            start[rows],
            choices[rows],
            continuous,
            cell["beta"],
            cell["lapse"],
            ParticipantVariation(cell["cost_log_sd"], cell["correlation_df"], cell["euclidean_share"]),
        )
    return probs


@dataclass(frozen=True)
class EvaluationData:
    """start (n, d), choices (n, m, d), counts (n, m) of every participant, participant_counts (P, n, m), ...;
    for simulated data population_metric (n, d, d) and truth (n, m) per question (`truth_probabilities`), else None."""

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
    population_metric: torch.Tensor | None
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
        model.structure()  # the family's options checked (their joints read below) before anything else
        if model.conditional:
            model = replace(model, reference_starts=reference_starts(robot, model.options.get("joints")))
        tasks = data.questions.set_index("question_id").loc[selection.question_ids, "task"].tolist()
        file = str(data.path / "metadata.yaml")
        population_metric = ground_truth_metrics(data.metadata, criterion, tasks, file)
        # the answers and questions evaluated: a resumed bootstrap must find the same ones
        digest = hashlib.sha256(
            "".join(file_sha256(data.path / name) for name in ("questions.csv", "responses.csv")).encode()
        ).hexdigest()
        batch = selection.batch()
        truth = truth_probabilities(
            data.metadata, criterion, tasks, batch["start"], batch["choices"], model.continuous, file
        )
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
            population_metric,
            truth,
            digest,
            data.metadata,
        )

    @property
    def joint_names(self) -> list[str]:
        return list(self.robot.joint_names)
