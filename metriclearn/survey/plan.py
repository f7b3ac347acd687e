"""What one participant is shown, dealt by the server: the question order, each question's choice order, the checks.

A served survey deals each participant's plan when their session starts (`deal_plan`, from the
operating system's randomness, so no client can predict or choose it), stores it, and sends it
to the page, which shows exactly that. `check_against_plan` refuses any answer whose display
order or question position is not the dealt one, and any attention check the plan does not
hold: a script cannot pass the checks by claiming where the start picture was.

A plan is a list of pages, in the order shown:
``{"kind": "question", "question_id", "question_position", "choice_order"}`` or
``{"kind": "check", "check_index", "question_id", "choice_order"}`` (``-1`` in a check's
``choice_order`` is the start picture). The checks are spread evenly among the questions. An
adaptive survey's question page is ``{"kind": "question", "question_position", "task"}`` until the
server serves it (`metriclearn.survey.served`).

>>> import random
>>> key = SurveyKey(questions_sha256="abc", m=3, criteria=("closeness",), question_ids=frozenset({4, 7}))
>>> plan = deal_plan(key, attention_checks=1, rng=random.Random(0))
>>> [page["kind"] for page in plan]
['question', 'check', 'question']
>>> sorted(plan[0]["choice_order"])
[0, 1, 2]
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Any

from metriclearn.survey.answers import START_PICTURE, Answer, AttentionResult, SubmissionError, SurveyKey

__all__ = ["check_against_plan", "deal_adaptive_plan", "deal_plan"]


def deal_plan(key: SurveyKey, attention_checks: int, rng: random.Random | None = None) -> list[dict[str, Any]]:
    """A participant's pages: every question once in a random order with its choices shuffled, and `attention_checks`
    checks (a random question's start among m - 1 of its choices) spread evenly among them."""
    rng = rng or random.SystemRandom()
    question_ids = sorted(key.question_ids)
    rng.shuffle(question_ids)
    questions = [
        {"kind": "question", "question_id": q, "question_position": k, "choice_order": rng.sample(range(key.m), key.m)}
        for k, q in enumerate(question_ids)
    ]
    return _with_checks(questions, key, attention_checks, rng)


def deal_adaptive_plan(
    key: SurveyKey, tasks: Sequence[str], questions: int, attention_checks: int, rng: random.Random | None = None
) -> list[dict[str, Any]]:
    """An adaptive survey's pages: `questions` question pages that name only their position and task (the tasks taken
    in turn, in a random order; the server chooses each question when it is asked for, `metriclearn.survey.served`),
    and the attention checks spread evenly among them."""
    rng = rng or random.SystemRandom()
    order = [tasks[k % len(tasks)] for k in range(questions)]
    rng.shuffle(order)
    pages = [{"kind": "question", "question_position": k, "task": task} for k, task in enumerate(order)]
    return _with_checks(pages, key, attention_checks, rng)


def _with_checks(
    questions: list[dict[str, Any]], key: SurveyKey, attention_checks: int, rng: random.Random
) -> list[dict[str, Any]]:
    """The question pages with `attention_checks` checks (a random question's start among m - 1 of its choices)
    inserted at even spacing."""
    question_ids = sorted(key.question_ids)
    pages = list(questions)
    for index in range(attention_checks):
        shown = [START_PICTURE, *rng.sample(range(key.m), key.m - 1)]
        rng.shuffle(shown)
        check = {"kind": "check", "check_index": index, "question_id": rng.choice(question_ids), "choice_order": shown}
        # as many questions before the (index + 1)-th check as an even spread puts there
        pages.insert(round((index + 1) * len(questions) / (attention_checks + 1)) + index, check)
    return pages


def check_against_plan(
    plan: Sequence[dict[str, Any]], answers: Sequence[Answer], checks: Sequence[AttentionResult], where: str
) -> None:
    """Refuse (422) an answer or check that is not what the plan showed: its order, question position or check."""
    questions = {page["question_id"]: page for page in plan if page["kind"] == "question" and "question_id" in page}
    dealt_checks = {page["check_index"]: page for page in plan if page["kind"] == "check"}
    for k, answer in enumerate(answers):
        page = questions.get(answer.question_id)
        if page is None:  # an adaptive survey's question the server has not served to this participant
            raise SubmissionError(
                f"{where}: answers[{k}]: question {answer.question_id} was not served to this participant; an "
                "adaptive survey accepts answers only to the questions POST /api/next served",
                422,
            )
        if list(answer.choice_order) != page["choice_order"] or answer.question_position != page["question_position"]:
            raise SubmissionError(
                f"{where}: answers[{k}]: question {answer.question_id} shown at position "
                f"{answer.question_position} in order {list(answer.choice_order)}; this participant was "
                f"shown it at position {page['question_position']} in the order the server dealt",
                422,
            )
    for k, check in enumerate(checks):
        page = dealt_checks.get(check.check_index)
        if page is None:
            raise SubmissionError(
                f"{where}: attention[{k}].check_index: {check.check_index} is not a check of this "
                f"participant; expected one of {sorted(dealt_checks)}",
                422,
            )
        if check.question_id != page["question_id"] or list(check.choice_order) != page["choice_order"]:
            raise SubmissionError(
                f"{where}: attention[{k}]: check {check.check_index} of question {check.question_id} in "
                f"order {list(check.choice_order)} is not the check the server dealt",
                422,
            )
