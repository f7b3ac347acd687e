"""The served survey as a hostile client and a careless operator meet it, through the real server on localhost (its
process where the test is about the process, else the same server in a thread of the test process): crafted
manifests, a connection flood with slow clients, forged answers, a foreign database, malformed posts and wrong
command-line arguments."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import sqlite3
import subprocess
import threading
import time
import urllib.parse
from pathlib import Path

import pytest

from metriclearn.data import load_dataset, write_dataset
from metriclearn.survey import render_stimuli

from survey_helpers import Server, ThreadServer, dealt, entry, get, post, small_dataset, survey_command

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return small_dataset(tmp_path_factory.mktemp("survey") / "small")


def copy_of(dataset: Path, folder: Path) -> Path:
    data = load_dataset(dataset)
    write_dataset(folder, data.questions, data.responses, data.metadata)
    render_stimuli(folder)
    return folder


def serve_fails(*args) -> str:
    """`metriclearn-survey serve ARGS --port 0 --quiet` (later ARGS override those), which must exit 2 before serving
    with one line on stderr; returns it. Run in this process, in a thread: every refusal comes before serving, and a
    serve that did not refuse stops at once there (signal handlers belong to the main thread) instead of serving."""
    outcome: list[tuple[int, str, str]] = []
    worker = threading.Thread(
        target=lambda: outcome.append(survey_command("serve", "--port", "0", "--quiet", *args)), daemon=True
    )
    worker.start()
    worker.join(timeout=60)
    assert outcome, "serve did not refuse before serving"
    code, stdout, stderr = outcome[0]
    assert code == 2 and "serving" not in stdout, (stdout, stderr)
    assert len(stderr.splitlines()) == 1, stderr
    return stderr


def raw_request(url: str, data: bytes) -> tuple[int, dict]:
    """Send `data` as it is (no client library tidying it) and read the reply: its status and JSON body."""
    address = urllib.parse.urlsplit(url)
    with socket.create_connection((address.hostname, address.port), timeout=10) as connection:
        connection.sendall(data)
        reply = b""
        while chunk := connection.recv(65536):
            reply += chunk
    head, _, body = reply.partition(b"\r\n\r\n")
    return int(head.split()[1]), json.loads(body)


def test_a_crafted_manifest_publishes_nothing_and_build_writes_only_under_out(dataset, tmp_path):
    evil = copy_of(dataset, tmp_path / "evil")
    manifest_path = evil / "stimuli" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    secret = tmp_path / "secret.txt"
    secret.write_text("the operator's secret\n")
    digest = hashlib.sha256(secret.read_bytes()).hexdigest()
    escape = os.path.relpath(secret, evil / "stimuli")
    for name, message in [
        (escape, "is not a plain file name"),
        ("/etc/passwd", "is not a plain file name"),
        ("q0_link.png", "a link"),
    ]:
        manifest["questions"]["0"]["start"] = name
        manifest["sha256"][name] = digest
        manifest_path.write_text(json.dumps(manifest))
        (evil / "stimuli" / "q0_link.png").unlink(missing_ok=True)
        (evil / "stimuli" / "q0_link.png").symlink_to(secret)
        assert message in serve_fails(evil, "--db", tmp_path / "a.sqlite")
        out = tmp_path / "a" / "b" / "site"
        code, _, stderr = survey_command("build", evil, "--out", out)
        assert code == 2 and message in stderr and len(stderr.splitlines()) == 1, stderr
        assert not (tmp_path / "a").exists() or not any(p.is_file() for p in (tmp_path / "a").rglob("*"))
    assert not (tmp_path / "a.sqlite").exists()

    # a link inside an --overwrite folder cannot lead the build's writes elsewhere
    out = tmp_path / "site"
    assert survey_command("build", dataset, "--out", out)[0] == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for path in (out / "stimuli").iterdir():
        path.unlink()
    (out / "stimuli").rmdir()
    (out / "stimuli").symlink_to(elsewhere)
    code, _, stderr = survey_command("build", dataset, "--out", out, "--overwrite")
    assert code == 2 and "leads outside" in stderr, stderr
    assert list(elsewhere.iterdir()) == []

    # the URL's own traversal, sent as it is (curl --path-as-is)
    server = ThreadServer(dataset, tmp_path / "answers.sqlite")  # the same waitress server, in a thread
    try:
        for path in ("/stimuli/../../../../../etc/passwd", "/stimuli/..%2f..%2fquestions.csv", "/../questions.csv"):
            status, reply = raw_request(
                server.url, f"GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode()
            )
            assert status == 404 and "no such page" in reply["error"], (path, status, reply)
    finally:
        server.stop()


class SlowClient:
    """A connection that sends a request's first header line, then one byte at a time (a slowloris client)."""

    def __init__(self, url: str):
        address = urllib.parse.urlsplit(url)
        self.socket = socket.create_connection((address.hostname, address.port), timeout=10)
        self.socket.sendall(b"POST /api/answers HTTP/1.1\r\nHost: x\r\n")
        self.dropped = False

    def trickle(self) -> None:
        try:
            self.socket.sendall(b"X")
        except OSError:
            self.dropped = True

    def close(self) -> None:
        self.socket.close()


def test_a_connection_flood_with_slow_clients_leaves_the_survey_answering(dataset, tmp_path):
    # a survey the slow clients starved would keep a GET waiting until their request timeout dropped them; a loaded
    # machine slows the flooded server's every request by a second or more, far less than that
    timeout = 5
    server = Server(dataset, tmp_path / "answers.sqlite", "--request-timeout", str(timeout), "--idle-timeout", "2")
    stop = threading.Event()
    address = urllib.parse.urlsplit(server.url)

    def half_sent_requests() -> int:  # opened, half a request sent, closed at once: 3,000 of them
        for n in range(3000):
            if stop.is_set():
                return n
            with socket.create_connection((address.hostname, address.port), timeout=10) as connection:
                connection.sendall(b'POST /api/answers HTTP/1.1\r\nContent-Length: 100\r\n\r\n{"par')
        return 3000

    slow = [SlowClient(server.url) for _ in range(200)]
    flood = threading.Thread(target=half_sent_requests)
    flood.start()
    waits = []
    try:
        began = time.monotonic()
        while time.monotonic() - began < timeout + 3:
            for client in slow:
                client.trickle()
            asked = time.monotonic()
            status, body = get(f"{server.url}/api/status")
            waits.append(time.monotonic() - asked)
            assert status == 200 and "answers" in json.loads(body)
            time.sleep(0.3)
        # the request timeout dropped every trickling client, though each sent a byte every 0.3 s
        for client in slow:
            client.trickle()
            client.trickle()
        assert all(client.dropped for client in slow), sum(client.dropped for client in slow)
    finally:
        stop.set()
        flood.join(timeout=60)
        for client in slow:
            client.close()
    assert max(waits) < timeout / 2, f"a legitimate GET waited {max(waits):.2f} s (request timeout {timeout} s)"

    asked = time.monotonic()
    server.process.terminate()  # SIGTERM
    _, stderr = server.process.communicate(timeout=5)
    assert time.monotonic() - asked < 5 and server.process.returncode is not None
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr[:2000]


def test_the_server_deals_orders_and_checks_and_refuses_what_it_did_not_deal(dataset, tmp_path):
    server = ThreadServer(dataset, tmp_path / "answers.sqlite")
    try:
        session = server.start("p01")
        token, plan = session["token"], session["plan"]
        assert sorted(p["question_id"] for p in plan if p["kind"] == "question") == [0, 1, 18, 19]
        checks = [p for p in plan if p["kind"] == "check"]
        assert [c["check_index"] for c in checks] == [0, 1] and all(c["choice_order"].count(-1) == 1 for c in checks)
        answers = f"{server.url}/api/answers"

        def body(answer_list=(), attention=()):
            return {"participant_id": "p01", "token": token, "answers": list(answer_list), "attention": list(attention)}

        order, question_position = dealt(plan, 0)
        other = tuple(reversed(order))
        check = checks[0]
        start_first = [-1, *[j for j in check["choice_order"] if j != -1]]
        forged_order = start_first if start_first != check["choice_order"] else [*start_first[1:], -1]
        refused = {
            "a client-chosen order": post(answers, body([entry(0, "closeness", 0, other, question_position)])),
            "another question position": post(answers, body([entry(0, "closeness", 0, order, question_position + 1)])),
            "a forged check_index": post(answers, body(attention=[{**_check(check), "check_index": 1000}])),
            "a check shown elsewhere": post(
                answers, body(attention=[{**_check(check), "choice_order": forged_order, "position": 0}])
            ),
        }
        for name, (status, reply) in refused.items():
            assert status == 422 and isinstance(reply["error"], str), (name, status, reply)
        assert "1000 is out of range; expected an integer in 0..1" in refused["a forged check_index"][1]["error"]
        assert "in the order the server dealt" in refused["a client-chosen order"][1]["error"]

        passed = {**_check(check), "position": check["choice_order"].index(-1)}
        assert post(answers, body([entry(0, "closeness", 0, order, question_position)], [passed]))[0] == 200
        assert post(f"{server.url}/api/finish", {"participant_id": "p01", "token": token})[0] == 200
        status, reply = post(answers, body([entry(0, "naturalness", 0, order, question_position)]))
        assert status == 409 and "finished the survey" in reply["error"], reply
        status, reply = post(f"{server.url}/api/finish", {"participant_id": "p01", "token": token})
        assert status == 409
        # a resumed session gets the plan it was dealt, not a new one
        status, again = post(f"{server.url}/api/session", {"participant_id": "p01", "token": token})
        assert status == 200 and again["plan"] == plan
    finally:
        server.stop()
    code, stdout, _ = survey_command("status", "--db", tmp_path / "answers.sqlite")
    assert code == 0 and "attention checks: 1 of 1 passed" in stdout


def _check(page: dict) -> dict:
    return {
        "check_index": page["check_index"],
        "question_id": page["question_id"],
        "position": 0,
        "choice_order": page["choice_order"],
        "rt_ms": 900.0,
    }


def test_invited_ids_and_a_reissued_token(dataset, tmp_path):
    invited = tmp_path / "invited.txt"
    invited.write_text("# the invited\np01\np02\n")
    db = tmp_path / "answers.sqlite"
    server = ThreadServer(dataset, db, invited=invited)
    try:
        status, reply = post(f"{server.url}/api/session", {"participant_id": "intruder", "token": None})
        assert status == 403 and "not invited" in reply["error"]
        lost = server.session("p01")
        status, reply = post(f"{server.url}/api/session", {"participant_id": "p01", "token": None})
        assert status == 409 and "metriclearn-survey reissue" in reply["error"]
        code, stdout, stderr = survey_command("reissue", "--db", db, "--participant", "p01")
        assert code == 0, stderr
        token = urllib.parse.parse_qs(stdout.split("?", 1)[1].split()[0])["token"][0]
        assert post(f"{server.url}/api/session", {"participant_id": "p01", "token": token})[0] == 200
        assert post(f"{server.url}/api/session", {"participant_id": "p01", "token": lost})[0] == 409
    finally:
        server.stop()
    code, _, stderr = survey_command("reissue", "--db", db, "--participant", "p09")
    assert code == 2 and "'p09' has no session" in stderr
    invited.write_text("p01\np01\n")
    assert "invited.txt:2: participant id 'p01' is listed again" in serve_fails(
        dataset, "--db", db, "--invited", invited
    )


def test_a_foreign_database_is_refused_and_left_byte_identical(dataset, tmp_path):
    foreign = tmp_path / "notes.sqlite"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE notes (text TEXT)")
        connection.execute("INSERT INTO notes VALUES ('mine')")
    connection.close()
    text_file = tmp_path / "notes.txt"
    text_file.write_text("not a database\n")
    for path in (foreign, text_file):
        before = path.read_bytes()
        assert "not " in serve_fails(dataset, "--db", path)
        for command in (["status", "--db", path], ["export", "--db", path, "--out", tmp_path / "out"]):
            code, _, stderr = survey_command(*command)
            assert code == 2 and len(stderr.splitlines()) == 1 and str(path) in stderr, stderr
        assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [
            "notes.sqlite",
            "notes.txt",
        ]


def test_malformed_posts_get_a_json_4xx_and_import_refuses_the_same(dataset, tmp_path):
    server = ThreadServer(dataset, tmp_path / "answers.sqlite")
    url = f"{server.url}/api/session"
    bodies = {
        "30,000-deep JSON": b'{"participant_id": ' + b"[" * 30000 + b"]" * 30000 + b"}",
        "a 5,000-digit integer": b'{"participant_id": "p01", "token": ' + b"9" * 5000 + b"}",
        "a lone surrogate": b'{"participant_id": "p01", "token": "\\ud800"}',
    }
    try:
        for name, data in bodies.items():
            status, reply = post(url, None, raw=data)
            assert 400 <= status < 500 and isinstance(reply["error"], str), (name, status, reply)
        for length in ("\u00b2".encode(), b"-1", b"1e3", b"99999999999999999999"):
            status, reply = raw_request(
                server.url,
                b"POST /api/session HTTP/1.1\r\nHost: x\r\nContent-Length: "
                + length
                + b"\r\nConnection: close\r\n\r\n{}",
            )
            assert 400 <= status < 500 and isinstance(reply["error"], str), (length, status, reply)
        assert get(f"{server.url}/api/status")[0] == 200
    finally:
        server.stop()

    sha = hashlib.sha256((dataset / "questions.csv").read_bytes()).hexdigest()
    valid = {
        "format": "metriclearn-survey-answers",
        "version": 1,
        "questions_sha256": sha,
        "participant_id": "ann",
        "started": "s",
        "finished": "f",
        "user_agent": "u",
        "answers": [],
        "attention": [],
    }
    files = {name: data for name, data in bodies.items()}
    files["version true"] = json.dumps({**valid, "version": True}).encode()
    files["version 1.0"] = json.dumps({**valid, "version": 1.0}).encode()
    for name, data in files.items():
        path = tmp_path / "answers.json"
        path.write_bytes(data)
        code, _, stderr = survey_command("import", path, "--dataset", dataset, "--out", tmp_path / "out")
        assert code == 2 and len(stderr.splitlines()) == 1 and "answers.json" in stderr, (name, stderr)


def test_operator_mistakes_are_one_line_and_exit_2_before_serving(dataset, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        # serve_fails checks the exit code 2 and the one line; the later --port overrides its --port 0
        assert f"cannot listen on 127.0.0.1:{port}" in serve_fails(
            dataset, "--db", tmp_path / "a.sqlite", "--port", str(port)
        )
    (tmp_path / "folder.sqlite").mkdir()
    schema = tmp_path / "schema.sqlite"
    with sqlite3.connect(schema) as connection:  # the store's tables, but not made by metriclearn
        for table in ("survey", "participants", "answers", "attention"):
            connection.execute(f"CREATE TABLE {table} (x)")
    connection.close()
    for args, message in [
        (["--port", "99999"], "--port 99999: expected a port number in 0..65535"),
        (["--host", "999.1.1.1"], "cannot listen on 999.1.1.1"),
        (["--max-connections", "0"], "connections=0; expected an integer >= 1"),
    ]:
        assert message in serve_fails(dataset, "--db", tmp_path / "b.sqlite", *args)
    for db, message in [
        (tmp_path / "folder.sqlite", "is a folder"),
        (tmp_path / "missing" / "a.sqlite", "does not exist; create it first"),
        (schema, "not a metriclearn survey store"),
    ]:
        assert message in serve_fails(dataset, "--db", db)


@contextlib.contextmanager
def small_filesystem(folder: Path, size: str):
    """A tmpfs of `size` mounted at `folder` (root only: where it cannot be mounted, the test is skipped)."""
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip()}); needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=True)


def test_a_read_only_database_is_refused_before_serving(dataset, tmp_path):
    with small_filesystem(tmp_path / "ro", "4m") as folder:
        db = folder / "answers.sqlite"
        ThreadServer(dataset, db).stop()  # a store the server made, then the file system read-only
        subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)
        assert "cannot open it (unable to open database file); the file and its folder must be writable" in serve_fails(
            dataset, "--db", db
        )
        assert "new.sqlite': cannot open or make it" in serve_fails(dataset, "--db", folder / "new.sqlite")


def test_a_full_disk_is_a_503_with_json_and_the_server_goes_on(dataset, tmp_path):
    with small_filesystem(tmp_path / "full", "2m") as folder:
        server = Server(dataset, folder / "answers.sqlite")
        try:
            session = server.start("p01")
            order, position = dealt(session["plan"], 0)
            filler = folder / "filler"
            with open(filler, "wb", buffering=0) as file:  # every byte the file system has left
                with contextlib.suppress(OSError):
                    while True:
                        file.write(b"\0" * 4096)
            body = {
                "participant_id": "p01",
                "token": session["token"],
                "attention": [],
                "answers": [entry(0, c, 0, order, position) for c in CRITERIA],
            }
            status, reply = post(f"{server.url}/api/answers", body)
            assert status == 503 and "could not be stored" in reply["error"], (status, reply)
            filler.unlink()
            assert post(f"{server.url}/api/answers", body)[0] == 200  # space again: the same answers are stored
        finally:
            stderr = server.stop()
        assert "Traceback" not in stderr
