"""`metriclearn-survey serve`: bad posts refused while it stays up and 24 simultaneous participants (its server in a
thread of the test process, `survey_helpers.ThreadServer`), a SIGKILL mid-survey and Ctrl-C (the real process), export
and status."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
from concurrent.futures import ThreadPoolExecutor

import pytest

from metriclearn.data import PreferenceDataset, load_dataset

from survey_helpers import Server, ThreadServer, dealt, entry, get, post, small_dataset, survey_command, wait_until

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
QUESTIONS = (0, 1, 18, 19)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return small_dataset(tmp_path_factory.mktemp("survey") / "small")


def page(question_id: int, position: int, order=(0, 1, 2, 3), question_position: int = 0) -> list[dict]:
    return [entry(question_id, c, position, order, question_position) for c in CRITERIA]


def export(db, out, *extra) -> tuple[int, str, str]:
    return survey_command("export", "--db", db, "--out", out, *extra)


def test_bad_posts_are_refused_with_a_message_and_the_server_stays_up(dataset, tmp_path):
    server = ThreadServer(dataset, tmp_path / "answers.sqlite")
    try:
        started = server.start("p01")
        token, plan = started["token"], started["plan"]
        answers = f"{server.url}/api/answers"

        def body(answers_list, attention=(), participant="p01", key=token):
            return {"participant_id": participant, "token": key, "answers": answers_list, "attention": list(attention)}

        refused = {
            "not JSON": (400, post(answers, None, raw=b"{not json")),
            "a list": (400, post(answers, [1, 2])),
            "missing key": (
                400,
                post(answers, body([{k: v for k, v in entry(0, "closeness", 1).items() if k != "rt_ms"}])),
            ),
            "bool position": (400, post(answers, body([{**entry(0, "closeness", 1), "position": True}]))),
            "unknown question": (422, post(answers, body([entry(99, "closeness", 1)]))),
            "unknown criterion": (422, post(answers, body([entry(0, "beauty", 1)]))),
            "position out of range": (422, post(answers, body([entry(0, "closeness", 4)]))),
            "choice out of range": (422, post(answers, body([entry(0, "closeness", 0, order=(0, 1, 2, 4))]))),
            "order not a permutation": (422, post(answers, body([entry(0, "closeness", 0, order=(0, 0, 1, 2))]))),
            "negative response time": (400, post(answers, body([{**entry(0, "closeness", 1), "rt_ms": -1}]))),
            "repeat within a post": (409, post(answers, body([entry(0, "closeness", 1), entry(0, "closeness", 2)]))),
            "check without the start": (
                422,
                post(
                    answers,
                    body(
                        [],
                        [
                            {
                                "check_index": 0,
                                "question_id": 0,
                                "position": 0,
                                "choice_order": [0, 1, 2, 3],
                                "rt_ms": 5.0,
                            }
                        ],
                    ),
                ),
            ),
            "wrong token": (403, post(answers, body([entry(0, "closeness", 1)], key="forged"))),
            "no session": (403, post(answers, body([entry(0, "closeness", 1)], participant="p99"))),
            "someone else's id": (409, post(f"{server.url}/api/session", {"participant_id": "p01", "token": None})),
            "empty id": (400, post(f"{server.url}/api/session", {"participant_id": " ", "token": None})),
            "too large": (413, post(answers, None, raw=b" " * (64 * 1024 + 1))),
            "unknown endpoint": (404, post(f"{server.url}/api/delete", body([]))),
        }
        # a valid answer and an invalid one in one post: neither is stored
        refused["half valid"] = (422, post(answers, body([entry(1, "closeness", 1), entry(1, "beauty", 1)])))
        for name, (expected, (status, reply)) in refused.items():
            assert status == expected, (name, status, reply)
            assert isinstance(reply["error"], str) and len(reply["error"]) > 20, (name, reply)
        assert "'beauty' is not a criterion" in refused["unknown criterion"][1][1]["error"]
        assert "question 99 is not a question" in refused["unknown question"][1][1]["error"]
        assert (
            "answers[0].position: 4 is out of range; expected an integer in 0..3"
            in refused["position out of range"][1][1]["error"]
        )
        assert server.alive()

        # the display order is undone: position 0 of the order the server dealt is that order's first choice
        order, question_position = dealt(plan, 0)
        assert post(answers, body(page(0, 0, order, question_position)))[0] == 200
        status, reply = post(answers, body([entry(0, "closeness", 3, order, question_position)]))
        assert status == 409 and "cannot be changed" in reply["error"]
        status, session = post(f"{server.url}/api/session", {"participant_id": "p01", "token": token})
        assert status == 200 and sorted(map(tuple, session["answered"])) == sorted((0, c) for c in CRITERIA)
        assert get(f"{server.url}/")[0] == 200 and get(f"{server.url}/stimuli/q18_choice3.png")[1][:4] == b"\x89PNG"
        with pytest.raises(urllib.error.HTTPError, match="404"):
            get(f"{server.url}/../questions.csv")
        counts = json.loads(get(f"{server.url}/api/status")[1])["answers"]
        assert counts["0"] == {**{c: 1 for c in CRITERIA}, "answers": 4} and counts["1"]["answers"] == 0
    finally:
        server.stop()

    out = tmp_path / "collected"
    code, _, stderr = export(tmp_path / "answers.sqlite", out)
    assert code == 0, stderr
    data = load_dataset(out)
    assert data.responses[["participant_id", "question_id", "choice"]].drop_duplicates().values.tolist() == [
        ["p01", 0, order[0]]
    ]
    assert data.metadata["simulated"] is False and "ground_truth" not in data.metadata
    assert data.metadata["created"]["command"].startswith("metriclearn-survey export --db")
    code, _, stderr = export(tmp_path / "answers.sqlite", out)
    assert code == 2 and "already holds" in stderr


def test_twenty_four_simultaneous_participants_lose_no_answer(dataset, tmp_path):
    server = ThreadServer(dataset, tmp_path / "answers.sqlite")
    clients = 24
    start = threading.Barrier(clients)
    tokens = {}

    def participant(name: str) -> list[tuple]:
        session = server.start(name)
        tokens[name] = session["token"]
        start.wait(timeout=30)  # every client has its session: now all post at once
        sent = []
        for k, question_id in enumerate(QUESTIONS):
            order, question_position = dealt(session["plan"], question_id)
            position = (int(name[1:]) + k) % 4
            status, reply = post(
                f"{server.url}/api/answers",
                {
                    "participant_id": name,
                    "token": tokens[name],
                    "attention": [],
                    "answers": page(question_id, position, order, question_position),
                },
            )
            assert status == 200, reply
            sent += [(name, question_id, c, order[position]) for c in CRITERIA]
        return sent

    try:
        began = time.monotonic()
        with ThreadPoolExecutor(max_workers=clients) as pool:
            futures = [pool.submit(participant, f"p{n:02d}") for n in range(clients)]
            sent = [row for future in futures for row in future.result(timeout=60)]
        elapsed = time.monotonic() - began
    finally:
        server.stop()
    assert elapsed < 30, f"{clients} participants took {elapsed:.1f} s"
    code, _, stderr = export(tmp_path / "answers.sqlite", tmp_path / "collected")
    assert code == 0, stderr
    data = load_dataset(tmp_path / "collected")
    stored = data.responses[["participant_id", "question_id", "criterion", "choice"]].itertuples(index=False, name=None)
    assert sorted(stored) == sorted(sent) and len(sent) == clients * len(QUESTIONS) * len(CRITERIA)
    assert PreferenceDataset(data, "closeness", "expansion").batch()["counts"].sum().item() == 2 * clients

    code, stdout, stderr = survey_command("status", "--db", tmp_path / "answers.sqlite")
    assert code == 0, stderr
    assert f"participants: {clients} started, 0 finished" in stdout
    assert f"({clients * 16} in all)" in stdout
    assert [line.split() for line in stdout.splitlines() if line.startswith("18 ")] == [["18", *["24"] * 4, "96"]]


def test_a_server_killed_mid_survey_keeps_every_acknowledged_answer(dataset, tmp_path):
    db = tmp_path / "answers.sqlite"
    server = Server(dataset, db)
    sessions = {f"k{n}": server.start(f"k{n}") for n in range(4)}
    tokens = {name: session["token"] for name, session in sessions.items()}
    acknowledged, lock, stop = [], threading.Lock(), threading.Event()

    def keep_answering(name: str) -> None:
        for k, question_id in enumerate(QUESTIONS):
            order, question_position = dealt(sessions[name]["plan"], question_id)
            for criterion in CRITERIA:  # one post per answer, so that many are in flight when the kill comes
                if stop.is_set():
                    return
                try:
                    status, _ = post(
                        f"{server.url}/api/answers",
                        {
                            "participant_id": name,
                            "token": tokens[name],
                            "attention": [],
                            "answers": [entry(question_id, criterion, k % 4, order, question_position)],
                        },
                    )
                except (OSError, urllib.error.URLError):
                    return  # the server is gone: this answer was never acknowledged
                if status == 200:
                    with lock:
                        acknowledged.append((name, question_id, criterion, order[k % 4]))

    threads = [threading.Thread(target=keep_answering, args=(name,)) for name in tokens]
    for thread in threads:
        thread.start()
    wait_until(lambda: len(acknowledged) >= 20, what="20 acknowledged answers")
    server.kill()
    stop.set()
    for thread in threads:
        thread.join(timeout=30)
    assert len(acknowledged) < 4 * 16, "the kill came after the survey ended; nothing was in flight"

    restarted = ThreadServer(dataset, db)  # the killed process's store, opened again: its own process is no subject
    try:
        status, session = post(f"{restarted.url}/api/session", {"participant_id": "k0", "token": tokens["k0"]})
        assert status == 200  # the participant's token survived too: they continue where they were
        # Every answer it was told was stored, and at most the one in flight at the kill besides
        # (committed before its 200 could be sent: stored, never acknowledged).
        mine = {(q, c) for name, q, c, _ in acknowledged if name == "k0"}
        answered = {tuple(a) for a in session["answered"]}
        assert mine <= answered and len(answered - mine) <= 1
    finally:
        restarted.stop()
    code, _, stderr = export(db, tmp_path / "collected")
    assert code == 0, stderr
    stored = set(load_dataset(tmp_path / "collected").responses.itertuples(index=False, name=None))
    assert set(acknowledged) <= stored


def test_ctrl_c_stops_a_server_started_with_sigint_ignored(dataset, tmp_path):
    # A background job of a shell script inherits SIGINT ignored; the server must still stop on Ctrl-C.
    server = Server(dataset, tmp_path / "answers.sqlite", ignore_sigint=True)
    assert server.alive()
    server.stop()
    assert server.process.returncode is not None
