"""The adaptive served survey (`metriclearn-survey serve --adaptive information_gain`) through its WSGI app in this
process: the server chooses and records each question, refuses an answer to one it did not serve, refits in its worker
thread, and stores the policy, pool index and estimate version with every answer; stores of another version or policy
are refused. The browser run and the export that trains are in test_survey_browser.py."""

from __future__ import annotations

import io
import json
import sqlite3
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest

from metriclearn.errors import MetricLearnError
from metriclearn.survey.adaptive import AdaptiveOptions
from metriclearn.survey.server import make_server
from metriclearn.survey.store import AnswerStore

from survey_helpers import POOL_ROWS, entry, small_dataset, wait_until

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    return small_dataset(tmp_path_factory.mktemp("adaptive") / "pool", POOL_ROWS)


def call(app, path: str, payload: dict | None = None) -> tuple[int, dict]:
    """One request to the WSGI app: POST `payload` as JSON, or GET; the status and the decoded reply."""
    body = b"" if payload is None else json.dumps(payload).encode()
    environ = {
        "REQUEST_METHOD": "GET" if payload is None else "POST",
        "PATH_INFO": path,
        "CONTENT_LENGTH": str(len(body)),
        "wsgi.input": io.BytesIO(body),
    }
    status = []
    reply = b"".join(app(environ, lambda line, headers: status.append(int(line.split()[0]))))
    return status[0], json.loads(reply)


def test_the_server_chooses_each_question_and_refuses_one_it_did_not_serve(pool, tmp_path):
    db = tmp_path / "answers.sqlite"
    server = make_server(pool, db, port=0, quiet=True, adaptive=AdaptiveOptions("information_gain", questions=3))
    app = server.app
    try:
        _, session = call(app, "/api/session", {"participant_id": "p01", "token": None})
        who = {"participant_id": "p01", "token": session["token"]}
        questions = [page for page in session["plan"] if page["kind"] == "question"]
        assert [sorted(page) for page in questions] == [["kind", "question_position", "task"]] * 3
        assert sorted(page["task"] for page in questions).count("contraction") in (1, 2)

        def answer(question_id, order, position, criteria=CRITERIA):
            return call(
                app,
                "/api/answers",
                {**who, "answers": [entry(question_id, c, 1, order, position) for c in criteria], "attention": []},
            )

        status, reply = answer(0, (0, 1, 2, 3), 0)
        assert status == 422 and "was not served to this participant" in reply["error"], reply
        status, served = call(app, "/api/next", who)
        page = served["page"]
        assert status == 200 and page["question_position"] == 0 and page["task"] == questions[0]["task"]
        assert (page["policy"], page["estimate_version"]) == ("information_gain", 0)
        assert call(app, "/api/next", who)[1]["page"] == page  # not answered yet: the same page again
        other = next(q for q in (0, 1, 2, 3, 18, 19, 20, 21) if q != page["question_id"])
        status, reply = answer(other, page["choice_order"], 0)
        assert status == 422 and f"question {other} was not served" in reply["error"]
        status, reply = answer(page["question_id"], tuple(reversed(page["choice_order"])), 0)
        assert status == 422 and "in the order the server dealt" in reply["error"]
        assert answer(page["question_id"], page["choice_order"], 0)[0] == 200

        # an update takes at most DesignOptions.update_iterations solver steps, so the worker may publish
        # versions 1, 2, ... before its fit settles: the next question comes from one of them, not from version 0
        wait_until(lambda: call(app, "/api/status")[1]["estimate_version"] >= 1, 60, "the worker's refit")
        _, second = call(app, "/api/next", who)
        assert second["page"]["question_id"] != page["question_id"] and second["page"]["estimate_version"] >= 1
        assert second["page"]["question_position"] == 1
    finally:
        server.close()
    with sqlite3.connect(db) as connection:
        stored = connection.execute(
            "SELECT criterion, choice, policy, pool_index, estimate_version FROM answers"
        ).fetchall()
        served_rows = connection.execute("SELECT question_position, question_id FROM served").fetchall()
    row = POOL_ROWS.index(page["question_id"])  # the pool's row: planar3_sim's ids are its rows
    assert sorted(stored) == sorted((c, page["choice_order"][1], "information_gain", row, 0) for c in CRITERIA)
    assert sorted(served_rows) == [(0, page["question_id"]), (1, second["page"]["question_id"])]


def test_stores_of_another_version_or_policy_are_refused(pool, tmp_path):
    db = tmp_path / "answers.sqlite"
    AnswerStore.create(db, pool).close()
    with pytest.raises(MetricLearnError, match="chosen by 'plan'; serving it with 'information_gain'"):
        AnswerStore.create(db, pool, "information_gain")
    with sqlite3.connect(db) as connection:
        connection.execute("UPDATE survey SET value = '2' WHERE key = 'version'")
    with pytest.raises(MetricLearnError, match="of version '2'; this metriclearn reads version 3"):
        AnswerStore.open(db)


def test_simultaneous_adaptive_participants_lose_no_answer(pool, tmp_path):
    """Six participants at once, each asking for its next question and answering it three times over: every
    acknowledged answer is stored, nobody is served a question twice, and the worker's estimate moved on."""
    db = tmp_path / "answers.sqlite"
    server = make_server(pool, db, port=0, quiet=True, adaptive=AdaptiveOptions("information_gain", questions=3))
    app, clients = server.app, 6
    barrier = threading.Barrier(clients)

    def participant(name: str) -> list[tuple[str, int, str]]:
        _, session = call(app, "/api/session", {"participant_id": name, "token": None})
        who, acknowledged = {"participant_id": name, "token": session["token"]}, []
        barrier.wait(timeout=30)
        while (page := call(app, "/api/next", who)[1]["page"]) is not None:
            entries = [
                entry(page["question_id"], c, 2, page["choice_order"], page["question_position"]) for c in CRITERIA
            ]
            status, reply = call(app, "/api/answers", {**who, "answers": entries, "attention": []})
            assert status == 200, reply
            acknowledged += [(name, page["question_id"], c) for c in CRITERIA]
        return acknowledged

    try:
        with ThreadPoolExecutor(max_workers=clients) as threads:
            sent = [row for rows in threads.map(participant, [f"s{n}" for n in range(clients)]) for row in rows]
        wait_until(lambda: call(app, "/api/status")[1]["estimate_version"] >= 1, 60, "the worker's refit")
    finally:
        server.close()
    with sqlite3.connect(db) as connection:
        stored = connection.execute("SELECT participant_id, question_id, criterion FROM answers").fetchall()
        served = connection.execute(
            "SELECT participant_id, COUNT(DISTINCT question_id) FROM served GROUP BY 1"
        ).fetchall()
    assert len(sent) == clients * 3 * len(CRITERIA) and sorted(stored) == sorted(sent)
    assert sorted(served) == [(f"s{n}", 3) for n in range(clients)]
