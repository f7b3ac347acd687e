"""The answers of a served survey in one SQLite file, each committed before it is acknowledged.

`AnswerStore.create(path, dataset_dir)` makes the file for a dataset's survey (or reopens one made
for the same questions.csv) and keeps that dataset's questions.csv and metadata.yaml text inside
it, so that `export` needs nothing but the file. It refuses, without writing a byte, a file that
is not a metriclearn survey store (another program's SQLite database, any other file), unless it
is new or empty, and a store it cannot write (a read-only file or folder) before anything is
served. Each participant gets a random session token on their first visit and the plan dealt
for them (`metriclearn.survey.plan`); answers and attention checks are accepted only with the
token, only as the plan showed them, and only until the participant finishes; a
(participant, question, criterion) or (participant, check) is stored at most once (primary
keys): nobody can overwrite anybody's answers, their own included. A participant whose browser
lost its token gets a new one from `reissue`. Every write is one ``BEGIN IMMEDIATE``
transaction in WAL mode with ``synchronous=FULL``, committed before the server answers 200, so
that an acknowledged answer survives a killed server (and a power cut).

>>> import tempfile
>>> from pathlib import Path
>>> folder = Path(tempfile.mkdtemp())
>>> store = AnswerStore.create(folder / "answers.sqlite", "datasets/planar3_sim")
>>> session = store.start_session("p01", None, "doctest", plan=[])
>>> store.key.m, session.answered, int(store.counts()["answers"].sum())
(4, [], 0)
>>> store.close()
>>> import shutil; shutil.rmtree(folder)
"""

from __future__ import annotations

import hashlib
import json
import secrets
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from metriclearn.errors import MetricLearnError
from metriclearn.survey.answers import Answer, AttentionResult, SubmissionError, SurveyKey
from metriclearn.survey.plan import check_against_plan
from metriclearn.survey.served import Pending, pending_page, record_served, served_plan
from metriclearn.survey.store_file import connect, is_new, make_store, now, stored_record, survey_record

__all__ = ["AnswerStore", "Participant", "Session", "now"]


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Participant:
    participant_id: str
    started: str
    finished: str | None
    user_agent: str


@dataclass(frozen=True)
class Session:
    """A started or resumed session: its token, the plan dealt, what was answered ((question, criterion), checks)."""

    token: str
    plan: list[dict[str, Any]]
    answered: list[tuple[int, str]]
    attention: list[int]


class AnswerStore:
    """One SQLite answers file; safe to share between the server's threads (one connection behind a lock)."""

    def __init__(self, path: Path, connection: sqlite3.Connection):
        self.path = path
        self._connection = connection
        self._lock = threading.Lock()
        values = dict(connection.execute("SELECT key, value FROM survey"))
        self.questions_text, self.metadata_text = values["questions.csv"], values["metadata.yaml"]
        self.dataset, self.policy = values["dataset"], values["policy"]
        metadata = yaml.safe_load(self.metadata_text)
        self.key = SurveyKey(
            values["questions_sha256"],
            metadata["m"],
            tuple(metadata["criteria"]),
            frozenset(json.loads(values["question_ids"])),
        )

    @classmethod
    def _ready(cls, path: Path, connection: sqlite3.Connection, serving: bool) -> AnswerStore:
        """The store once its file is known to be one: for serving, WAL, full sync and a write that must succeed (so a
        read-only file or folder fails here, not at the first answer)."""
        try:
            connection.execute("PRAGMA foreign_keys=ON")
            if not serving:
                return cls(path, connection)
            connection.execute("PRAGMA journal_mode=WAL")
            connection.execute("PRAGMA synchronous=FULL")
            connection.execute("BEGIN IMMEDIATE")
            connection.execute("INSERT OR REPLACE INTO survey VALUES ('opened', ?)", (now(),))
            connection.execute("COMMIT")
        except sqlite3.Error as exc:
            connection.close()
            raise MetricLearnError(
                f"{path}: cannot write to it ({exc}); the file and its folder must be writable, with free space"
            ) from None
        return cls(path, connection)

    @classmethod
    def create(cls, path: str | Path, dataset_dir: str | Path, policy: str = "plan") -> AnswerStore:
        """The answers file of `dataset_dir`'s survey: made if missing, reopened if it was made for the same questions
        and `policy` ("plan": each participant's questions dealt up front; else the adaptive policy choosing them)."""
        path, folder = Path(path), Path(dataset_dir)
        record = survey_record(folder, policy)
        new = is_new(path)
        connection = connect(path)
        if new:
            make_store(path, connection, record)
            return cls._ready(path, connection, serving=True)
        stored = stored_record(path, connection)
        if stored["questions_sha256"] != record["questions_sha256"]:
            connection.close()
            raise MetricLearnError(
                f"{path}: holds the answers of another survey (questions.csv from {stored['dataset']}, "
                f"SHA-256 {stored['questions_sha256'][:16]}...); use a new --db for {folder}"
            )
        if stored["policy"] != policy:
            connection.close()
            raise MetricLearnError(
                f"{path}: holds the answers of a survey whose questions were chosen by {stored['policy']!r}; serving "
                f"it with {policy!r} would mix two designs: use a new --db, or serve with its policy"
            )
        return cls._ready(path, connection, serving=True)

    @classmethod
    def open(cls, path: str | Path) -> AnswerStore:
        """An existing answers file (for export, status and reissue)."""
        path = Path(path)
        if not path.is_file():
            raise MetricLearnError(
                f"answers database {str(path)!r} does not exist; expected the --db file of `metriclearn-survey serve`"
            )
        connection = connect(path)
        stored_record(path, connection)
        return cls._ready(path, connection, serving=False)

    def close(self) -> None:
        self._connection.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._connection.execute("BEGIN IMMEDIATE")
            try:
                yield self._connection
            except BaseException:
                self._connection.execute("ROLLBACK")
                raise
            self._connection.execute("COMMIT")

    def _read(self, sql: str, parameters: tuple = ()) -> list[tuple]:
        with self._lock:
            return self._connection.execute(sql, parameters).fetchall()

    def start_session(
        self, participant_id: str, token: str | None, user_agent: str, plan: list[dict[str, Any]]
    ) -> Session:
        """A new participant's token and `plan` (stored), or a returning one's session (with the token they were given:
        the plan dealt at their first visit and what they already answered)."""
        with self._transaction() as db:
            row = db.execute(
                "SELECT token_sha256, plan FROM participants WHERE participant_id = ?", (participant_id,)
            ).fetchone()
            if row is None:
                token = secrets.token_urlsafe(24)
                db.execute(
                    "INSERT INTO participants VALUES (?, ?, ?, NULL, ?, ?)",
                    (participant_id, _digest(token), now(), user_agent[:500], json.dumps(plan)),
                )
            elif token is None or not secrets.compare_digest(row[0], _digest(token)):
                raise SubmissionError(
                    f"participant {participant_id!r} already has a session; it continues only in the "
                    "browser that started it (with its token), or with the new token the researcher "
                    "gives (`metriclearn-survey reissue`). A new participant needs a new id",
                    409,
                )
            else:
                plan = served_plan(db, participant_id, json.loads(row[1]))
            answered = db.execute(
                "SELECT question_id, criterion FROM answers WHERE participant_id = ?", (participant_id,)
            ).fetchall()
            checks = db.execute(
                "SELECT check_index FROM attention WHERE participant_id = ?", (participant_id,)
            ).fetchall()
        return Session(token, plan, [tuple(r) for r in answered], [r[0] for r in checks])

    def reissue(self, participant_id: str) -> str:
        """A new token for a participant whose browser lost theirs (the old one stops working); returns it."""
        token = secrets.token_urlsafe(24)
        with self._transaction() as db:
            updated = db.execute(
                "UPDATE participants SET token_sha256 = ? WHERE participant_id = ?", (_digest(token), participant_id)
            ).rowcount
            if not updated:
                raise MetricLearnError(
                    f"{self.path}: participant {participant_id!r} has no session; a new participant "
                    "needs no token (the page gets one)"
                )
        return token

    def _authorise(self, db: sqlite3.Connection, participant_id: str, token: str | None) -> list[dict[str, Any]]:
        """The participant's plan, once their token is checked and they have not finished."""
        row = db.execute(
            "SELECT token_sha256, finished, plan FROM participants WHERE participant_id = ?", (participant_id,)
        ).fetchone()
        if row is None:
            raise SubmissionError(
                f"participant {participant_id!r} has no session; start one at /api/session first", 403
            )
        if not isinstance(token, str) or not secrets.compare_digest(row[0], _digest(token)):
            raise SubmissionError(
                f"the token is not participant {participant_id!r}'s; answers are accepted only with "
                "the token their session was given",
                403,
            )
        if row[1] is not None:
            raise SubmissionError(
                f"participant {participant_id!r} finished the survey at {row[1]}; nothing is accepted after that", 409
            )
        return served_plan(db, participant_id, json.loads(row[2]))

    def add(self, participant_id: str, token: str | None, answers: list[Answer], checks: list[AttentionResult]) -> None:
        """Store one page's answers and checks in one transaction: all of them, or none (422 for what the plan did not
        show, 409 for a repeat)."""
        received = now()
        with self._transaction() as db:
            plan = self._authorise(db, participant_id, token)
            check_against_plan(plan, answers, checks, "body")
            pages = {page["question_id"]: page for page in plan if page["kind"] == "question" and "question_id" in page}
            try:
                db.executemany(
                    "INSERT INTO answers VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    [
                        (
                            a.participant_id,
                            a.question_id,
                            a.criterion,
                            a.choice,
                            a.position,
                            json.dumps(a.choice_order),
                            a.question_position,
                            a.rt_ms,
                            received,
                            pages[a.question_id].get("policy", self.policy),
                            pages[a.question_id].get("pool_index"),
                            pages[a.question_id].get("estimate_version"),
                        )
                        for a in answers
                    ],
                )
                db.executemany(
                    "INSERT INTO attention VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    [
                        (
                            c.participant_id,
                            c.check_index,
                            c.question_id,
                            c.position,
                            json.dumps(c.choice_order),
                            int(c.passed),
                            c.rt_ms,
                            received,
                        )
                        for c in checks
                    ],
                )
            except sqlite3.IntegrityError:
                raise SubmissionError(
                    f"participant {participant_id!r} has already answered a question, criterion or "
                    "attention check of this submission; answers cannot be changed",
                    409,
                ) from None

    def finish(self, participant_id: str, token: str | None) -> None:
        """Record that the participant reached the end of the survey (a second finish is refused, 409)."""
        with self._transaction() as db:
            self._authorise(db, participant_id, token)
            db.execute("UPDATE participants SET finished = ? WHERE participant_id = ?", (now(), participant_id))

    def pending(self, participant_id: str, token: str | None) -> Pending:
        """An adaptive survey's next question page for the participant (`metriclearn.survey.served.pending_page`)."""
        with self._transaction() as db:
            plan = self._authorise(db, participant_id, token)
            return pending_page(db, participant_id, plan, len(self.key.criteria))

    def serve(self, participant_id: str, token: str | None, page: dict[str, Any]) -> dict[str, Any]:
        """Record the question chosen for the participant's open position `page["question_position"]`; returns the
        page they are to be shown: this one, or the one a simultaneous request of theirs recorded first."""
        with self._transaction() as db:
            pending = pending_page(
                db, participant_id, self._authorise(db, participant_id, token), len(self.key.criteria)
            )
            if pending.page is not None:
                return pending.page
            if pending.position != page["question_position"]:
                raise SubmissionError(
                    f"participant {participant_id!r}: position {page['question_position']} is no longer the open "
                    "one; ask for the next question again",
                    409,
                )
            record_served(db, participant_id, page, now())
        return page

    def design_counts(self, criterion: str) -> list[tuple[int, int, int]]:
        """(pool_index, choice, answers) of every adaptively chosen question answered for `criterion`."""
        return self._read(
            "SELECT pool_index, choice, COUNT(*) FROM answers WHERE criterion = ? AND pool_index IS NOT NULL "
            "GROUP BY pool_index, choice",
            (criterion,),
        )

    def participants(self) -> list[Participant]:
        return [
            Participant(*row)
            for row in self._read(
                "SELECT participant_id, started, finished, user_agent FROM participants ORDER BY started, participant_id"
            )
        ]

    def answers(self) -> list[Answer]:
        rows = self._read(
            "SELECT participant_id, question_id, criterion, choice, position, choice_order, question_position, "
            "rt_ms, policy, pool_index, estimate_version FROM answers ORDER BY participant_id, question_id, criterion"
        )
        return [Answer(*row[:5], tuple(json.loads(row[5])), *row[6:]) for row in rows]

    def attention(self) -> list[AttentionResult]:
        rows = self._read(
            "SELECT participant_id, check_index, question_id, position, choice_order, passed, rt_ms "
            "FROM attention ORDER BY participant_id, check_index"
        )
        return [
            AttentionResult(p, k, q, pos, tuple(json.loads(order)), bool(ok), rt)
            for p, k, q, pos, order, ok, rt in rows
        ]

    def counts(self) -> pd.DataFrame:
        """Answers per question (rows, every question of the survey) and criterion (columns), with an `answers` total."""
        rows = self._read("SELECT question_id, criterion, COUNT(*) FROM answers GROUP BY question_id, criterion")
        table = pd.DataFrame(0, index=sorted(self.key.question_ids), columns=list(self.key.criteria), dtype="int64")
        for question_id, criterion, count in rows:
            table.loc[question_id, criterion] = count
        table.index.name = "question_id"
        table["answers"] = table.sum(axis=1)
        return table
