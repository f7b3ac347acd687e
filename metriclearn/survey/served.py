"""The questions an adaptive survey served, one at a time: the ``served`` table of the answer store.

In an adaptive survey (``metriclearn-survey serve --adaptive POLICY``) a participant's dealt plan
(`metriclearn.survey.plan.deal_adaptive_plan`) holds, for each question page, only its position
and task; the server chooses the question when the page asks for it (``POST /api/next``) and
records it here, with the choice order it dealt, the policy, the pool index and the estimate's
version it was chosen under. `served_plan` is the dealt plan with every served question filled
in, so that `metriclearn.survey.plan.check_against_plan` refuses an answer to any question the
server did not serve to that participant, at that position, in that order. `pending_page` gives
the page to show next: a served question not yet fully answered (a reload resumes it), else the
first position still to choose, else None.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from typing import Any

__all__ = ["SERVED_SCHEMA", "Pending", "pending_page", "record_served", "served_plan"]

SERVED_SCHEMA = """
CREATE TABLE served (
    participant_id TEXT NOT NULL REFERENCES participants, question_position INTEGER NOT NULL,
    question_id INTEGER NOT NULL, task TEXT NOT NULL, choice_order TEXT NOT NULL, policy TEXT NOT NULL,
    pool_index INTEGER NOT NULL, estimate_version INTEGER NOT NULL, served TEXT NOT NULL,
    PRIMARY KEY (participant_id, question_position), UNIQUE (participant_id, question_id));
"""


@dataclass(frozen=True)
class Pending:
    """The next question page of a participant: `page` once served, else the `position` and `task` to choose for,
    with the question ids already `served` to them (the choice must be another)."""

    page: dict[str, Any] | None
    position: int | None = None
    task: str | None = None
    served: frozenset[int] = frozenset()


def served_plan(db: sqlite3.Connection, participant_id: str, plan: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """`plan` with each served position's question page completed: question_id, choice_order, policy, pool_index and
    estimate_version (pages not yet served stay without a question_id)."""
    rows = db.execute(
        "SELECT question_position, question_id, choice_order, policy, pool_index, estimate_version FROM served "
        "WHERE participant_id = ?",
        (participant_id,),
    ).fetchall()
    served = {
        position: {
            "question_id": question_id,
            "choice_order": json.loads(order),
            "policy": policy,
            "pool_index": pool_index,
            "estimate_version": version,
        }
        for position, question_id, order, policy, pool_index, version in rows
    }
    return [
        {**page, **served[page["question_position"]]}
        if page["kind"] == "question" and page["question_position"] in served
        else page
        for page in plan
    ]


def pending_page(db: sqlite3.Connection, participant_id: str, plan: list[dict[str, Any]], criteria: int) -> Pending:
    """What `POST /api/next` answers for a participant with the completed `plan` (`served_plan`), whose survey asks
    `criteria` prompts per question."""
    answered = dict(
        db.execute(
            "SELECT question_id, COUNT(*) FROM answers WHERE participant_id = ? GROUP BY question_id", (participant_id,)
        ).fetchall()
    )
    questions = [page for page in plan if page["kind"] == "question"]
    for page in questions:
        if "question_id" in page and answered.get(page["question_id"], 0) < criteria:
            return Pending(page)
    served = frozenset(page["question_id"] for page in questions if "question_id" in page)
    for page in questions:
        if "question_id" not in page:
            return Pending(None, page["question_position"], page["task"], served)
    return Pending(None)


def record_served(db: sqlite3.Connection, participant_id: str, page: dict[str, Any], received: str) -> None:
    """Store one served question page (the caller's transaction checked that its position is still open)."""
    db.execute(
        "INSERT INTO served VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            participant_id,
            page["question_position"],
            page["question_id"],
            page["task"],
            json.dumps(page["choice_order"]),
            page["policy"],
            page["pool_index"],
            page["estimate_version"],
            received,
        ),
    )
