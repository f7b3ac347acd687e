"""What the survey page sends back, checked: answers (display order undone) and attention checks.

The page shows each question's choices in a random order and sends, per prompt, the order it
showed (``choice_order``: the dataset's 0-based choice index at each display position) and the
position clicked; `parse_entries` checks both and stores the dataset's index,
``choice_order[position]``, so the page never decides which choice was meant. An attention check
shows a question's start picture among m - 1 of its choices (``-1`` in ``choice_order`` marks the
start picture); it is passed when the start picture is clicked, decided here as well.

The same entries arrive in two ways: one page at a time from `metriclearn.survey.server`, or all
at once in the answers file a static build offers for download (`read_answers_file`,
``format: metriclearn-survey-answers``). Every problem raises `SubmissionError` (a
`MetricLearnError` with the HTTP status the server answers with), naming the entry and key.

>>> key = SurveyKey(questions_sha256="abc", m=3, criteria=("closeness",), question_ids=frozenset({7}))
>>> entry = {"question_id": 7, "criterion": "closeness", "position": 0, "choice_order": [2, 0, 1],
...          "question_position": 0, "rt_ms": 1500.0}
>>> answers, checks = parse_entries({"answers": [entry], "attention": []}, key, "p01", "post", attention_checks=2)
>>> answers[0].choice
2
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from metriclearn.errors import MetricLearnError
from metriclearn.survey.json_file import read_json_file

__all__ = [
    "ANSWERS_FORMAT",
    "Answer",
    "AttentionResult",
    "ParticipantFile",
    "SubmissionError",
    "SurveyKey",
    "answers_record",
    "check_participant_id",
    "parse_entries",
    "read_answers_file",
]

ANSWERS_FORMAT = "metriclearn-survey-answers"
#: Marks the start picture in an attention check's choice_order.
START_PICTURE = -1
MAX_ID_LENGTH = 200
ANSWER_KEYS = ("question_id", "criterion", "position", "choice_order", "question_position", "rt_ms")
CHECK_KEYS = ("check_index", "question_id", "position", "choice_order", "rt_ms")
FILE_KEYS = (
    "format",
    "version",
    "questions_sha256",
    "participant_id",
    "started",
    "finished",
    "user_agent",
    "answers",
    "attention",
)


class SubmissionError(MetricLearnError):
    """A submission the survey refuses; `status` is the HTTP status the server answers with."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class SurveyKey:
    """What a submission is checked against: the questions.csv it was built from, m, the criteria, the question ids."""

    questions_sha256: str
    m: int
    criteria: tuple[str, ...]
    question_ids: frozenset[int]


@dataclass(frozen=True)
class Answer:
    """One answer: `choice` is the dataset's 0-based index; `position` where it was shown, `choice_order` the display order.
    `policy` chose the question ("plan": dealt up front; an adaptive policy: served one at a time, at `pool_index` of
    the pool under the estimate's `estimate_version`)."""

    participant_id: str
    question_id: int
    criterion: str
    choice: int
    position: int
    choice_order: tuple[int, ...]
    question_position: int
    rt_ms: float
    policy: str = "plan"
    pool_index: int | None = None
    estimate_version: int | None = None


@dataclass(frozen=True)
class AttentionResult:
    """One attention check: the start picture was at choice_order.index(-1); passed when it was clicked."""

    participant_id: str
    check_index: int
    question_id: int
    position: int
    choice_order: tuple[int, ...]
    passed: bool
    rt_ms: float


@dataclass(frozen=True)
class ParticipantFile:
    """A static build's answers file, checked."""

    path: Path
    participant_id: str
    started: str
    finished: str
    user_agent: str
    answers: list[Answer]
    attention: list[AttentionResult]


def _integer(where: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool), within low..high when they are given (422 outside: well-formed but not in the survey)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise SubmissionError(f"{where}: {str(value)[:60]!r} is not an integer", 400)
    if low is not None and high is not None and not low <= value <= high:
        raise SubmissionError(f"{where}: {value} is out of range; expected an integer in {low}..{high}", 422)
    return value


def _keys(where: str, entry: Any, keys: Sequence[str]) -> None:
    if not isinstance(entry, Mapping):
        raise SubmissionError(f"{where}: expected an object with keys {list(keys)}, got {type(entry).__name__}")
    missing, unknown = [k for k in keys if k not in entry], sorted(set(entry) - set(keys))
    if missing or unknown:
        raise SubmissionError(f"{where}: missing keys {missing}, unknown keys {unknown}; expected exactly {list(keys)}")


def check_participant_id(where: str, value: Any) -> str:
    """A participant id: non-empty printable text of at most 200 characters."""
    if not isinstance(value, str) or not value.strip() or len(value) > MAX_ID_LENGTH or not value.isprintable():
        raise SubmissionError(
            f"{where}: participant id {str(value)[:60]!r} is not valid; expected non-empty printable "
            f"text of at most {MAX_ID_LENGTH} characters"
        )
    return value


def _question(where: str, value: Any, key: SurveyKey) -> int:
    question_id = _integer(where, value)
    if question_id not in key.question_ids:
        raise SubmissionError(
            f"{where}: question {question_id} is not a question of this survey; expected one of "
            f"{sorted(key.question_ids)[:10]}{' ...' if len(key.question_ids) > 10 else ''}",
            422,
        )
    return question_id


def _order(where: str, value: Any, allowed: list[int]) -> tuple[int, ...]:
    """choice_order: a list that holds each of `allowed` once, or (for a check) -1 once and m - 1 distinct choices."""
    if not isinstance(value, list):
        raise SubmissionError(f"{where}: {value!r} is not a list; expected the choice index shown at each position")
    return tuple(_integer(f"{where}[{k}]", v, min(allowed), max(allowed)) for k, v in enumerate(value))


def _rt(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise SubmissionError(f"{where}: {value!r} is not a response time; expected milliseconds, a finite number >= 0")
    return float(value)


def _answer(where: str, entry: Any, key: SurveyKey, participant_id: str) -> Answer:
    _keys(where, entry, ANSWER_KEYS)
    question_id = _question(f"{where}.question_id", entry["question_id"], key)
    criterion = entry["criterion"]
    if criterion not in key.criteria:
        raise SubmissionError(
            f"{where}.criterion: {str(criterion)[:60]!r} is not a criterion of this survey; expected one "
            f"of {list(key.criteria)}",
            422,
        )
    order = _order(f"{where}.choice_order", entry["choice_order"], list(range(key.m)))
    if sorted(order) != list(range(key.m)):
        raise SubmissionError(
            f"{where}.choice_order: {list(order)} is not an order of the {key.m} choices; expected each "
            f"of 0..{key.m - 1} once",
            422,
        )
    position = _integer(f"{where}.position", entry["position"], 0, key.m - 1)
    return Answer(
        participant_id,
        question_id,
        criterion,
        order[position],
        position,
        order,
        _integer(f"{where}.question_position", entry["question_position"], 0, len(key.question_ids) - 1),
        _rt(f"{where}.rt_ms", entry["rt_ms"]),
    )


def _check(where: str, entry: Any, key: SurveyKey, participant_id: str, attention_checks: int) -> AttentionResult:
    _keys(where, entry, CHECK_KEYS)
    if attention_checks == 0:
        raise SubmissionError(f"{where}: this survey has no attention checks", 422)
    index = _integer(f"{where}.check_index", entry["check_index"], 0, attention_checks - 1)
    question_id = _question(f"{where}.question_id", entry["question_id"], key)
    order = _order(f"{where}.choice_order", entry["choice_order"], [START_PICTURE, *range(key.m)])
    shown = [j for j in order if j != START_PICTURE]
    if len(order) != key.m or order.count(START_PICTURE) != 1 or len(set(shown)) != len(shown):
        raise SubmissionError(
            f"{where}.choice_order: {list(order)} is not an attention check's order; expected {key.m} "
            f"entries: {START_PICTURE} (the start picture) once and distinct choices of 0..{key.m - 1}",
            422,
        )
    position = _integer(f"{where}.position", entry["position"], 0, key.m - 1)
    return AttentionResult(
        participant_id,
        index,
        question_id,
        position,
        order,
        order[position] == START_PICTURE,
        _rt(f"{where}.rt_ms", entry["rt_ms"]),
    )


def _distinct(where: str, items: list, identity, name: str) -> None:
    seen = set()
    for k, item in enumerate(items):
        if identity(item) in seen:
            raise SubmissionError(f"{where}[{k}]: a second {name} {identity(item)}; each is answered once", 409)
        seen.add(identity(item))


def parse_entries(
    payload: Mapping[str, Any], key: SurveyKey, participant_id: str, where: str, attention_checks: int
) -> tuple[list[Answer], list[AttentionResult]]:
    """The ``answers`` and ``attention`` lists of a submission, checked entry by entry (no repeats within it); a
    check's index is one of the survey config's `attention_checks`."""
    lists = {}
    for name in ("answers", "attention"):
        if not isinstance(payload.get(name), list):
            raise SubmissionError(f"{where}: {name!r} is {payload.get(name)!r}; expected a list (possibly empty)")
        lists[name] = payload[name]
    answers = [_answer(f"{where}: answers[{k}]", e, key, participant_id) for k, e in enumerate(lists["answers"])]
    checks = [
        _check(f"{where}: attention[{k}]", e, key, participant_id, attention_checks)
        for k, e in enumerate(lists["attention"])
    ]
    _distinct(f"{where}: answers", answers, lambda a: (a.question_id, a.criterion), "answer to (question, criterion)")
    _distinct(f"{where}: attention", checks, lambda c: c.check_index, "attention check")
    return answers, checks


def answers_record(payload: Any, where: str, source: Path, key: SurveyKey, attention_checks: int) -> ParticipantFile:
    """One participant's answers file (parsed JSON, from `source`; `where` names it in errors), checked against the
    survey it must come from (its config's number of `attention_checks`)."""
    _keys(where, payload, FILE_KEYS)
    # `type(...) is int`: JSON's true and 1.0 equal 1 in Python, and neither is this format's version
    if payload["format"] != ANSWERS_FORMAT or type(payload["version"]) is not int or payload["version"] != 1:
        raise MetricLearnError(
            f"{where}: format {str(payload['format'])[:60]!r} version {str(payload['version'])[:20]!r}; "
            f"expected {ANSWERS_FORMAT!r} version 1"
        )
    if payload["questions_sha256"] != key.questions_sha256:
        raise MetricLearnError(
            f"{where}: answers to another questions.csv (SHA-256 {str(payload['questions_sha256'])[:16]}..., "
            f"the dataset's is {key.questions_sha256[:16]}...); import it with the dataset it was built from"
        )
    participant_id = check_participant_id(f"{where}: participant_id", payload["participant_id"])
    for name in ("started", "finished", "user_agent"):
        if not isinstance(payload[name], str):
            raise MetricLearnError(f"{where}: {name!r} is {str(payload[name])[:60]!r}; expected text")
    answers, checks = parse_entries(payload, key, participant_id, where, attention_checks)
    return ParticipantFile(
        source, participant_id, payload["started"], payload["finished"], payload["user_agent"], answers, checks
    )


def read_answers_file(path: str | Path, key: SurveyKey, attention_checks: int) -> ParticipantFile:
    """A static build's downloaded answers file, checked as `answers_record` checks it."""
    path = Path(path)
    payload = read_json_file(path, "answers file", "expected the JSON file the survey page saved")
    return answers_record(payload, str(path), path, key, attention_checks)
