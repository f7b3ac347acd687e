"""Who judged by the Euclidean metric in a simulated dataset: metadata.yaml's ``ground_truth.euclidean_minded``.

A simulated study mixes, per (criterion, task), participants who judge by their own metric and
participants who judge by the Euclidean metric I/sqrt(d)
(`metriclearn.simulation.simulate.ParticipantVariation`'s ``euclidean_share``). The record holds,
per criterion and task, the ids of the Euclidean-minded participants of that cell; every other
participant of the cell judged it by their own metric. It is optional (human data and datasets
simulated before it have none); when present, `validate_groups` checks its form, and
`euclidean_minded` reads one cell of it. A dataset derived from a simulated one (fewer
participants or questions, as a survey's or a test's small copy) keeps the record of the whole
simulation: the reader gives the recorded participants among those who answered the cell.

>>> from metriclearn.data import load_dataset
>>> data = load_dataset("datasets/planar3_sim")
>>> len(euclidean_minded(data, "naturalness", "contraction")), len(cell_participants(data.questions, data.responses)[
...     "naturalness", "contraction"])
(14, 23)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, NoReturn

import pandas as pd

from metriclearn.data.format import TASKS
from metriclearn.data.quoting import listing, shown
from metriclearn.errors import MetricLearnError

if TYPE_CHECKING:
    from metriclearn.data.io import PreferenceData

__all__ = ["GROUPS_KEY", "cell_participants", "euclidean_minded", "validate_groups"]

#: The key under metadata.yaml's ``ground_truth``.
GROUPS_KEY = "euclidean_minded"
_FORM = (
    "a mapping criterion -> task -> list of the participant ids (of responses.csv) who judged that cell by the "
    "Euclidean metric, e.g. {naturalness: {contraction: [p02, p07]}}"
)


def _fail(file: str, key: str, message: str) -> NoReturn:
    raise MetricLearnError(f"{file}, key {key!r}: {message}")


def cell_participants(questions: pd.DataFrame, responses: pd.DataFrame) -> dict[tuple[str, str], set[str]]:
    """(criterion, task) -> the ids of the participants who answered at least one of that cell's questions."""
    tasks = responses["question_id"].map(questions.set_index("question_id")["task"])
    cells: dict[tuple[str, str], set[str]] = {}
    for (criterion, task), ids in responses.groupby([responses["criterion"], tasks])["participant_id"]:
        cells[criterion, task] = set(ids)
    return cells


def _check_cell(file: str, key: str, ids: object) -> None:
    if not isinstance(ids, list) or not all(isinstance(p, str) for p in ids):
        _fail(file, key, f"{shown(ids)}; expected a list of participant ids as text, e.g. [p02, p07]")
    seen: set[str] = set()
    for person in ids:
        if person in seen:
            _fail(file, key, f"participant {shown(person)} is listed twice; each participant is in one group")
        seen.add(person)


def validate_groups(file: str, metadata: Mapping, questions: pd.DataFrame) -> None:
    """Check ``ground_truth.euclidean_minded``, when present: every criterion of the metadata, per criterion tasks
    among contraction and expansion covering those of the questions, each a list of distinct ids as text."""
    truth = metadata.get("ground_truth")
    if not isinstance(truth, Mapping) or GROUPS_KEY not in truth:
        return
    base = f"ground_truth.{GROUPS_KEY}"
    record = truth[GROUPS_KEY]
    criteria: Sequence[str] = metadata["criteria"]
    needed = set(questions["task"])
    if not isinstance(record, Mapping) or set(record) != set(criteria):
        _fail(file, base, f"{shown(record)}; expected {_FORM}, with the criteria {list(criteria)}")
    for criterion in criteria:
        per_task = record[criterion]
        if not isinstance(per_task, Mapping) or not needed <= set(per_task) <= set(TASKS):
            _fail(
                file,
                f"{base}.{criterion}",
                f"{shown(per_task)}; expected {_FORM}, with tasks among {list(TASKS)} and at least those of "
                f"questions.csv {sorted(needed)}",
            )
        for task, ids in per_task.items():
            _check_cell(file, f"{base}.{criterion}.{task}", ids)


def euclidean_minded(data: PreferenceData, criterion: str, task: str) -> tuple[str, ...]:
    """The ids of the participants of (criterion, task) who judged it by the Euclidean metric, as the dataset records
    them: the recorded ids among those who answered the cell in responses.csv, in the record's order.

    MetricLearnError for a dataset without the record (human data, or simulated before it was kept: regenerate it
    with its recorded command) or a cell it does not have.
    """
    file = str(data.path / "metadata.yaml")
    record = (data.metadata.get("ground_truth") or {}).get(GROUPS_KEY)
    if record is None:
        raise MetricLearnError(
            f"{file}: no ground_truth.{GROUPS_KEY}; only a simulated dataset records who judged by the Euclidean "
            f"metric (regenerate it with its created.command: {shown(data.metadata['created']['command'], 200)})"
        )
    if task not in record.get(criterion, {}):
        cells = [f"{c} {t}" for c, per_task in record.items() for t in per_task]
        raise MetricLearnError(
            f"{file}: ground_truth.{GROUPS_KEY} has no cell criterion {criterion!r}, task {task!r}; "
            f"it has {listing(cells)}"
        )
    answered = cell_participants(data.questions, data.responses).get((criterion, task), set())
    return tuple(p for p in record[criterion][task] if p in answered)
