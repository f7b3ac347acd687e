"""What makes a file a metriclearn survey store: its SQLite schema and record, how it is opened, made and verified.

A store is an SQLite file whose ``survey`` table records its format and version
(`STORE_FORMAT`, `STORE_VERSION`), the dataset's questions.csv and metadata.yaml text and the
policy that chooses the questions (`survey_record`). `make_store` makes a new one in one
transaction (a file is a store with its record, or not a store at all); `stored_record` reads
an existing file's record without writing to it and refuses anything else: another program's
database, another file, another version.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import sqlite3
from pathlib import Path

from metriclearn.data import load_dataset
from metriclearn.data.format import METADATA_FILE, QUESTIONS_FILE
from metriclearn.errors import MetricLearnError
from metriclearn.survey.served import SERVED_SCHEMA

__all__ = [
    "SCHEMA",
    "STORE_FORMAT",
    "STORE_VERSION",
    "connect",
    "is_new",
    "make_store",
    "now",
    "stored_record",
    "survey_record",
]

#: The survey table's record of what the file is: a store of this format and version, nothing else.
STORE_FORMAT, STORE_VERSION = "metriclearn-survey-store", "3"
TABLES = {"survey", "participants", "answers", "attention", "served"}
SQLITE_HEADER = b"SQLite format 3\x00"
SCHEMA = (
    """
CREATE TABLE survey (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE participants (
    participant_id TEXT PRIMARY KEY, token_sha256 TEXT NOT NULL, started TEXT NOT NULL, finished TEXT,
    user_agent TEXT NOT NULL, plan TEXT NOT NULL);
CREATE TABLE answers (
    participant_id TEXT NOT NULL REFERENCES participants, question_id INTEGER NOT NULL, criterion TEXT NOT NULL,
    choice INTEGER NOT NULL, position INTEGER NOT NULL, choice_order TEXT NOT NULL, question_position INTEGER NOT NULL,
    rt_ms REAL NOT NULL, received TEXT NOT NULL, policy TEXT NOT NULL, pool_index INTEGER, estimate_version INTEGER,
    PRIMARY KEY (participant_id, question_id, criterion));
CREATE TABLE attention (
    participant_id TEXT NOT NULL REFERENCES participants, check_index INTEGER NOT NULL, question_id INTEGER NOT NULL,
    position INTEGER NOT NULL, choice_order TEXT NOT NULL, passed INTEGER NOT NULL, rt_ms REAL NOT NULL,
    received TEXT NOT NULL, PRIMARY KEY (participant_id, check_index));
"""
    + SERVED_SCHEMA
)


def now() -> str:
    """The current UTC time, ISO 8601 to the millisecond."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


def is_new(path: Path) -> bool:
    """No file there yet, or an empty one (SQLite's own empty database); a folder or a missing parent raises."""
    if path.is_dir():
        raise MetricLearnError(f"--db {str(path)!r} is a folder; expected an SQLite file (made if missing)")
    if not path.parent.is_dir():
        raise MetricLearnError(f"--db {str(path)!r}: folder {str(path.parent)!r} does not exist; create it first")
    return not path.exists() or path.stat().st_size == 0


def stored_record(path: Path, connection: sqlite3.Connection) -> dict[str, str]:
    """The survey table of an existing file, read without writing to it; anything but a store of this version raises,
    with `connection` closed."""
    try:
        return _read_record(path, connection)
    except MetricLearnError:
        connection.close()
        raise


def _read_record(path: Path, connection: sqlite3.Connection) -> dict[str, str]:
    with path.open("rb") as file:
        header = file.read(len(SQLITE_HEADER))
    if header != SQLITE_HEADER:
        raise MetricLearnError(f"{path}: not an SQLite database; expected a metriclearn survey store (or a new file)")
    try:
        tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.OperationalError as exc:  # a WAL database in a read-only folder cannot even be read
        raise MetricLearnError(
            f"{path}: cannot open it ({exc}); the file and its folder must be writable (a read-only "
            "folder or file system?)"
        ) from None
    except sqlite3.DatabaseError as exc:
        raise MetricLearnError(f"{path}: not a readable SQLite database ({exc})") from None
    try:
        record = dict(connection.execute("SELECT key, value FROM survey")) if "survey" in tables else {}
    except sqlite3.DatabaseError:  # a "survey" table of another program's making
        record = {}
    if not TABLES <= tables or record.get("format") != STORE_FORMAT:
        raise MetricLearnError(
            f"{path}: not a metriclearn survey store (tables {sorted(tables)[:8]}); it is left as it "
            "is: choose a new --db file"
        )
    if record.get("version") != STORE_VERSION:
        raise MetricLearnError(
            f"{path}: a metriclearn survey store of version {record.get('version')!r}; this metriclearn "
            f"reads version {STORE_VERSION}: export it with the metriclearn that made it"
        )
    return record


def connect(path: Path) -> sqlite3.Connection:
    # autocommit mode: every write below opens and commits its own transaction explicitly
    try:
        return sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=30.0)
    except sqlite3.Error as exc:
        raise MetricLearnError(
            f"--db {str(path)!r}: cannot open or make it ({exc}); its folder must be writable (a "
            "read-only folder or file system?)"
        ) from None


def survey_record(folder: Path, policy: str) -> dict[str, str]:
    """The survey table of a new store for the dataset in `folder`, its questions chosen by `policy`."""
    data = load_dataset(folder)
    return {
        "format": STORE_FORMAT,
        "version": STORE_VERSION,
        "questions.csv": (folder / QUESTIONS_FILE).read_bytes().decode("utf-8-sig"),
        "metadata.yaml": (folder / METADATA_FILE).read_bytes().decode("utf-8-sig"),
        "dataset": str(folder.resolve()),
        "questions_sha256": hashlib.sha256((folder / QUESTIONS_FILE).read_bytes()).hexdigest(),
        "question_ids": json.dumps(data.questions["question_id"].tolist()),
        "policy": policy,
    }


def make_store(path: Path, connection: sqlite3.Connection, record: dict[str, str]) -> None:
    """The schema and `record` written into the new file at `path`, in one transaction; MetricLearnError, with
    `connection` closed, where it cannot be written."""
    try:
        connection.execute("BEGIN IMMEDIATE")
        for statement in SCHEMA.split(";")[:-1]:
            connection.execute(statement)
        connection.executemany("INSERT INTO survey VALUES (?, ?)", record.items())
        connection.execute("COMMIT")
    except sqlite3.Error as exc:
        connection.close()
        raise MetricLearnError(
            f"{path}: cannot make the answers database ({exc}); the folder must be writable, with free space"
        ) from None
