"""`PreferenceDataset`: one item per question, the answer frequencies for one criterion.

Counts are built from the raw responses, so a participant listed twice (a bootstrap resample)
counts twice.

>>> from metriclearn.data import load_dataset
>>> data = load_dataset("datasets/planar3_sim")
>>> ds = PreferenceDataset(data, "naturalness", task="contraction")
>>> len(ds), ds[0]["choices"].shape, ds.batch()["probs"].shape
(18, torch.Size([4, 3]), torch.Size([18, 4]))
"""

from __future__ import annotations

import operator
from collections import Counter
from collections.abc import Sequence

import torch
from torch.utils.data import Dataset

from metriclearn.data.format import TASKS
from metriclearn.data.io import PreferenceData
from metriclearn.data.quoting import listing, shown
from metriclearn.errors import MetricLearnError

__all__ = ["PreferenceDataset", "collate_questions"]


def _selected_rows(
    data: PreferenceData, row_of: dict[int, int], task: str | None, questions: Sequence[int] | None
) -> list[int]:
    """The rows of data.questions that `questions` (ids, in their order) select, or with None
    every row of `task` (every row where None); MetricLearnError for an empty selection, an
    unknown id, an id listed twice or a question of another task."""
    tasks = data.questions["task"].tolist()
    if questions is None:
        return [row for row in range(len(tasks)) if task is None or tasks[row] == task]
    if len(questions) == 0:
        raise MetricLearnError(
            "questions=[] selects no question; expected question ids, or None for every question of the task"
        )
    rows = []
    for qid in questions:
        key = _question_id(qid)
        if key not in row_of:
            raise MetricLearnError(f"unknown question id {shown(qid)}; {data.path} has ids {listing(sorted(row_of))}")
        row = row_of[key]
        if row in rows:
            raise MetricLearnError(f"questions: id {key} is listed twice; each question is selected once")
        if task is not None and tasks[row] != task:
            raise MetricLearnError(f"question {qid} has task {tasks[row]!r}, but task={task!r} was asked for")
        rows.append(row)
    return rows


def _question_id(qid: object) -> int:
    """A question id as an int: ints and integer scalars (numpy, 0-d tensors) only, so 2.7 is refused, not truncated."""
    try:
        return operator.index(qid)
    except TypeError:
        raise MetricLearnError(f"question id {shown(qid)} is not an integer") from None


def collate_questions(items: Sequence[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Stack a list of dataset items into one batch: each (...) entry becomes (n, ...)."""
    return {key: torch.stack([item[key] for item in items]) for key in items[0]}


class PreferenceDataset(Dataset):
    """Questions of one criterion (and optionally one task) with their answer counts.

    Args:
        data: a validated dataset (`load_dataset`).
        criterion: one of `data.criteria`.
        task: "contraction", "expansion" or None (both).
        questions: question ids to use, in this order (None: every question of the task).
        participants: participant ids whose answers count, repeats counting again (None: all).

    Items: start (d,), choices (m, d), probs (m,), counts (m,) float64; question_id int64 ().
    Attributes: `participant_ids` (every participant of the file, sorted) and `participant_counts`
    (P, n, m), each one's own answer counts on the selected questions (a resample of participants
    weights these: `counts` is their weighted sum).
    """

    def __init__(
        self,
        data: PreferenceData,
        criterion: str,
        task: str | None = None,
        questions: Sequence[int] | None = None,
        participants: Sequence | None = None,
    ):
        if not isinstance(data, PreferenceData):
            raise MetricLearnError(
                f"PreferenceDataset expects the PreferenceData that load_dataset returns, got "
                f"{shown(data)}; e.g. PreferenceDataset(load_dataset(path), criterion)"
            )
        if criterion not in data.criteria:
            raise MetricLearnError(
                f"criterion={shown(criterion)}; expected one of {listing(data.criteria)} (the criteria of {data.path})"
            )
        if task is not None and task not in TASKS:
            raise MetricLearnError(
                f"task={shown(task)}; expected one of {list(TASKS)} or None (null in YAML: both tasks)"
            )
        self.data, self.criterion, self.task = data, criterion, task
        table = data.questions
        row_of = {qid: row for row, qid in enumerate(table["question_id"].tolist())}
        rows = _selected_rows(data, row_of, task, questions)
        self.question_ids = [int(table["question_id"][row]) for row in rows]
        self.participants = None if participants is None else tuple(str(p) for p in participants)
        index = torch.tensor(rows, dtype=torch.long)
        self.participant_ids, per_participant = self._participant_counts(row_of)
        self.participant_counts = per_participant[:, index]
        counts = torch.einsum("p,pnm->nm", self._weights(), self.participant_counts)
        empty = (counts.sum(-1) == 0).nonzero().flatten().tolist()
        if empty:
            missing = [self.question_ids[i] for i in empty]
            raise MetricLearnError(
                f"questions {listing(missing)} have no answers for criterion {criterion!r} from the selected participants; "
                "leave them out with questions=[...]"
            )
        _, starts, choices = data.tensors()
        self.tensors = {
            "start": starts[index],
            "choices": choices[index],
            "probs": counts / counts.sum(-1, keepdim=True),
            "counts": counts,
            "question_id": torch.tensor(self.question_ids, dtype=torch.int64),
        }

    def _participant_counts(self, row_of: dict[int, int]) -> tuple[tuple[str, ...], torch.Tensor]:
        """Every participant of the file (sorted) and their answer counts of this criterion for every
        question in the file: (P,), (P, n_questions, m)."""
        answers = self.data.responses[self.data.responses["criterion"] == self.criterion]
        everyone = tuple(sorted(set(self.data.responses["participant_id"].tolist())))
        person = {p: k for k, p in enumerate(everyone)}
        people = torch.tensor([person[p] for p in answers["participant_id"].tolist()], dtype=torch.long)
        rows = torch.tensor([row_of[q] for q in answers["question_id"].tolist()], dtype=torch.long)
        choice = torch.tensor(answers["choice"].tolist(), dtype=torch.long)
        counts = torch.zeros(len(everyone), len(row_of), self.data.m, dtype=torch.float64)
        return everyone, counts.index_put_(
            (people, rows, choice), torch.ones(len(answers), dtype=torch.float64), accumulate=True
        )

    def _weights(self) -> torch.Tensor:
        """How many times each of `participant_ids` counts: (P,)."""
        if self.participants is None:
            return torch.ones(len(self.participant_ids), dtype=torch.float64)
        unknown = sorted(set(self.participants) - set(self.participant_ids))
        if unknown:
            raise MetricLearnError(
                f"unknown participants {listing(unknown)}; {self.data.path} has {listing(list(self.participant_ids))}"
            )
        times = Counter(self.participants)
        return torch.tensor([float(times[p]) for p in self.participant_ids], dtype=torch.float64)

    @property
    def robot_name(self) -> str:
        return self.data.robot

    def __len__(self) -> int:
        return len(self.question_ids)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {key: value[i] for key, value in self.tensors.items()}

    def batch(self) -> dict[str, torch.Tensor]:
        """The whole selection stacked.

        Returns start (n, d), choices (n, m, d), probs (n, m), counts (n, m), question_id (n,).
        """
        return dict(self.tensors)
