"""The answers of a served survey in one SQLite file, each committed before it is acknowledged.

`AnswerStore.create(path, dataset_dir)` makes the file for a dataset's survey (or reopens one made
for the same questions.csv) and keeps that dataset's questions.csv and metadata.yaml text inside
it, so that `export` needs nothing but the file. Each participant gets a random session token on
their first visit; answers and attention checks are accepted only with it, and a
(participant, question, criterion) or (participant, check) is stored at most once (primary
keys): nobody can overwrite anybody's answers, their own included. Every write is one
``BEGIN IMMEDIATE`` transaction in WAL mode with ``synchronous=FULL``, committed before the
server answers 200, so that an acknowledged answer survives a killed server (and a power cut).

>>> import tempfile
>>> from pathlib import Path
>>> folder = Path(tempfile.mkdtemp())
>>> store = AnswerStore.create(folder / "answers.sqlite", "datasets/planar3_sim")
>>> token, answered, checks = store.start_session("p01", None, "doctest")
>>> store.key.m, answered, int(store.counts()["answers"].sum())
(4, [], 0)
>>> store.close()
>>> import shutil; shutil.rmtree(folder)
"""

from __future__ import annotations

import datetime
import hashlib
import json
import secrets
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

from metriclearn.data import load_dataset
from metriclearn.data.format import METADATA_FILE, QUESTIONS_FILE
from metriclearn.errors import MetricLearnError
from metriclearn.survey.answers import Answer, AttentionResult, SubmissionError, SurveyKey

__all__ = ["AnswerStore", "Participant", "now"]

SCHEMA = """
CREATE TABLE IF NOT EXISTS survey (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS participants (
    participant_id TEXT PRIMARY KEY, token_sha256 TEXT NOT NULL, started TEXT NOT NULL, finished TEXT,
    user_agent TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS answers (
    participant_id TEXT NOT NULL REFERENCES participants, question_id INTEGER NOT NULL, criterion TEXT NOT NULL,
    choice INTEGER NOT NULL, position INTEGER NOT NULL, choice_order TEXT NOT NULL, question_position INTEGER NOT NULL,
    rt_ms REAL NOT NULL, received TEXT NOT NULL, PRIMARY KEY (participant_id, question_id, criterion));
CREATE TABLE IF NOT EXISTS attention (
    participant_id TEXT NOT NULL REFERENCES participants, check_index INTEGER NOT NULL, question_id INTEGER NOT NULL,
    position INTEGER NOT NULL, choice_order TEXT NOT NULL, passed INTEGER NOT NULL, rt_ms REAL NOT NULL,
    received TEXT NOT NULL, PRIMARY KEY (participant_id, check_index));
"""


def now() -> str:
    """The current UTC time, ISO 8601 to the millisecond."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Participant:
    participant_id: str
    started: str
    finished: str | None
    user_agent: str


class AnswerStore:
    """One SQLite answers file; safe to share between the server's threads (one connection behind a lock)."""

    def __init__(self, path: Path, connection: sqlite3.Connection):
        self.path = path
        self._connection = connection
        self._lock = threading.Lock()
        values = dict(connection.execute("SELECT key, value FROM survey"))
        self.questions_text, self.metadata_text = values["questions.csv"], values["metadata.yaml"]
        self.dataset = values["dataset"]
        metadata = yaml.safe_load(self.metadata_text)
        self.key = SurveyKey(values["questions_sha256"], metadata["m"], tuple(metadata["criteria"]),
                             frozenset(json.loads(values["question_ids"])))

    @staticmethod
    def _connect(path: Path) -> sqlite3.Connection:
        # autocommit mode: every write below opens and commits its own transaction explicitly
        connection = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=30.0)
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute("PRAGMA synchronous=FULL")
        connection.execute("PRAGMA foreign_keys=ON")
        return connection

    @classmethod
    def create(cls, path: str | Path, dataset_dir: str | Path) -> AnswerStore:
        """The answers file of `dataset_dir`'s survey: made if missing, reopened if it was made for the same questions."""
        path, folder = Path(path), Path(dataset_dir)
        data = load_dataset(folder)
        questions_text = (folder / QUESTIONS_FILE).read_bytes().decode("utf-8-sig")
        metadata_text = (folder / METADATA_FILE).read_bytes().decode("utf-8-sig")
        connection = cls._connect(path)
        connection.executescript(SCHEMA)
        record = {"questions.csv": questions_text, "metadata.yaml": metadata_text, "dataset": str(folder.resolve()),
                  "questions_sha256": hashlib.sha256((folder / QUESTIONS_FILE).read_bytes()).hexdigest(),
                  "question_ids": json.dumps(data.questions["question_id"].tolist())}
        stored = dict(connection.execute("SELECT key, value FROM survey"))
        if stored and stored["questions_sha256"] != record["questions_sha256"]:
            connection.close()
            raise MetricLearnError(f"{path}: holds the answers of another survey (questions.csv from {stored['dataset']}, "
                                   f"SHA-256 {stored['questions_sha256'][:16]}...); use a new --db for {folder}")
        if not stored:
            connection.execute("BEGIN IMMEDIATE")
            connection.executemany("INSERT INTO survey VALUES (?, ?)", record.items())
            connection.execute("COMMIT")
        return cls(path, connection)

    @classmethod
    def open(cls, path: str | Path) -> AnswerStore:
        """An existing answers file (for export and status)."""
        path = Path(path)
        if not path.is_file():
            raise MetricLearnError(f"answers database {str(path)!r} does not exist; expected the --db file of "
                                   "`metriclearn-survey serve`")
        try:
            connection = cls._connect(path)
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as exc:
            raise MetricLearnError(f"{path}: not an SQLite database ({exc})") from None
        if not {"survey", "participants", "answers", "attention"} <= tables:
            connection.close()
            raise MetricLearnError(f"{path}: not a metriclearn-survey answers database (tables {sorted(tables)}; expected "
                                   "survey, participants, answers, attention)")
        return cls(path, connection)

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

    def start_session(self, participant_id: str, token: str | None,
                      user_agent: str) -> tuple[str, list[tuple[int, str]], list[int]]:
        """A new participant's token, or a returning one's (with the token they were given); returns the token and
        what they already answered: (question_id, criterion) pairs and check indices."""
        with self._transaction() as db:
            row = db.execute("SELECT token_sha256 FROM participants WHERE participant_id = ?", (participant_id,)).fetchone()
            if row is None:
                token = secrets.token_urlsafe(24)
                db.execute("INSERT INTO participants VALUES (?, ?, ?, NULL, ?)",
                           (participant_id, _digest(token), now(), user_agent[:500]))
            elif token is None or not secrets.compare_digest(row[0], _digest(token)):
                raise SubmissionError(f"participant {participant_id!r} already has a session; it continues only in the "
                                      "browser that started it (with its token). A new participant needs a new id", 409)
            answered = db.execute("SELECT question_id, criterion FROM answers WHERE participant_id = ?",
                                  (participant_id,)).fetchall()
            checks = db.execute("SELECT check_index FROM attention WHERE participant_id = ?", (participant_id,)).fetchall()
        return token, [tuple(r) for r in answered], [r[0] for r in checks]

    def _authorise(self, db: sqlite3.Connection, participant_id: str, token: str) -> None:
        row = db.execute("SELECT token_sha256 FROM participants WHERE participant_id = ?", (participant_id,)).fetchone()
        if row is None:
            raise SubmissionError(f"participant {participant_id!r} has no session; start one at /api/session first", 403)
        if not isinstance(token, str) or not secrets.compare_digest(row[0], _digest(token)):
            raise SubmissionError(f"the token is not participant {participant_id!r}'s; answers are accepted only with "
                                  "the token their session was given", 403)

    def add(self, participant_id: str, token: str, answers: list[Answer], checks: list[AttentionResult]) -> None:
        """Store one page's answers and checks in one transaction: all of them, or none (409 for a repeat)."""
        received = now()
        with self._transaction() as db:
            self._authorise(db, participant_id, token)
            try:
                db.executemany("INSERT INTO answers VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", [
                    (a.participant_id, a.question_id, a.criterion, a.choice, a.position, json.dumps(a.choice_order),
                     a.question_position, a.rt_ms, received) for a in answers])
                db.executemany("INSERT INTO attention VALUES (?, ?, ?, ?, ?, ?, ?, ?)", [
                    (c.participant_id, c.check_index, c.question_id, c.position, json.dumps(c.choice_order), int(c.passed),
                     c.rt_ms, received) for c in checks])
            except sqlite3.IntegrityError:
                raise SubmissionError(f"participant {participant_id!r} has already answered a question, criterion or "
                                      "attention check of this submission; answers cannot be changed", 409) from None

    def finish(self, participant_id: str, token: str) -> None:
        """Record that the participant reached the end of the survey."""
        with self._transaction() as db:
            self._authorise(db, participant_id, token)
            db.execute("UPDATE participants SET finished = ? WHERE participant_id = ? AND finished IS NULL",
                       (now(), participant_id))

    def participants(self) -> list[Participant]:
        return [Participant(*row) for row in self._read(
            "SELECT participant_id, started, finished, user_agent FROM participants ORDER BY started, participant_id")]

    def answers(self) -> list[Answer]:
        rows = self._read("SELECT participant_id, question_id, criterion, choice, position, choice_order, question_position, "
                          "rt_ms FROM answers ORDER BY participant_id, question_id, criterion")
        return [Answer(p, q, c, j, pos, tuple(json.loads(order)), qp, rt) for p, q, c, j, pos, order, qp, rt in rows]

    def attention(self) -> list[AttentionResult]:
        rows = self._read("SELECT participant_id, check_index, question_id, position, choice_order, passed, rt_ms "
                          "FROM attention ORDER BY participant_id, check_index")
        return [AttentionResult(p, k, q, pos, tuple(json.loads(order)), bool(ok), rt) for p, k, q, pos, order, ok, rt in rows]

    def counts(self) -> pd.DataFrame:
        """Answers per question (rows, every question of the survey) and criterion (columns), with an `answers` total."""
        rows = self._read("SELECT question_id, criterion, COUNT(*) FROM answers GROUP BY question_id, criterion")
        table = pd.DataFrame(0, index=sorted(self.key.question_ids), columns=list(self.key.criteria), dtype="int64")
        for question_id, criterion, count in rows:
            table.loc[question_id, criterion] = count
        table.index.name = "question_id"
        table["answers"] = table.sum(axis=1)
        return table
