"""Shared by the survey tests: a small rendered dataset, a real `metriclearn-survey serve` process or the same server
in a thread of the test process, JSON posts."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

from metriclearn.data import load_dataset, write_dataset
from metriclearn.survey import render_stimuli
from metriclearn.survey.command_line import main
from metriclearn.survey.server import make_server

REPO = Path(__file__).resolve().parents[1]
_SURVEY = shutil.which("metriclearn-survey")
SURVEY = [_SURVEY] if _SURVEY else [sys.executable, "-m", "metriclearn.survey"]
_TRAIN = shutil.which("metriclearn-train")
TRAIN = [_TRAIN] if _TRAIN else [sys.executable, "-m", "metriclearn.cli.train"]
#: Two contraction and two expansion questions of the shipped planar3 dataset.
QUESTION_ROWS = [0, 1, 18, 19]
#: An adaptive survey's tiny pool: four questions of each task.
POOL_ROWS = [0, 1, 2, 3, 18, 19, 20, 21]


def small_dataset(folder: Path, rows: list[int] = QUESTION_ROWS) -> Path:
    """planar3_sim's questions `rows` (QUESTION_ROWS: ids 0, 1, 18, 19), no answers, pictures rendered."""
    data = load_dataset(REPO / "datasets" / "planar3_sim")
    write_dataset(folder, data.questions.iloc[rows], data.responses.head(0), data.metadata)
    render_stimuli(folder)
    return folder


def entry(question_id: int, criterion: str, position: int, order=(0, 1, 2, 3), question_position: int = 0) -> dict:
    return {
        "question_id": question_id,
        "criterion": criterion,
        "position": position,
        "choice_order": list(order),
        "question_position": question_position,
        "rt_ms": 1234.5,
    }


def post(url: str, payload, raw: bytes | None = None) -> tuple[int, dict]:
    """POST JSON (or `raw` bytes); returns the status and the decoded JSON reply, errors included."""
    data = raw if raw is not None else json.dumps(payload).encode()
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=30) as response:
        return response.status, response.read()


class Survey:
    """A serving survey at `url`: its participants' sessions."""

    url: str

    def start(self, participant_id: str) -> dict:
        """A new participant's session: the reply with its token and the plan the server dealt."""
        status, reply = post(f"{self.url}/api/session", {"participant_id": participant_id, "token": None})
        assert status == 200, reply
        return reply

    def session(self, participant_id: str) -> str:
        return self.start(participant_id)["token"]


class Server(Survey):
    """`metriclearn-survey serve DATASET --db DB --port 0 --quiet` in its own process; `url` once it listens."""

    def __init__(self, dataset: Path, db: Path, *extra: str, ignore_sigint: bool = False):
        # ignore_sigint: started as a background job of a script is, with SIGINT ignored from the start.
        ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
        self.process = subprocess.Popen(
            [*SURVEY, "serve", str(dataset), "--db", str(db), "--port", "0", "--quiet", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=ignore,
        )
        line = self.process.stdout.readline()
        found = re.search(r"at (http://[\d.]+:\d+)/", line)
        assert found, (
            f"the server did not start: {line!r} {self.process.stderr.read() if self.process.poll() is not None else ''}"
        )
        self.url = found.group(1)

    def alive(self) -> bool:
        return self.process.poll() is None

    def kill(self) -> None:
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)
        self.process.stdout.close()
        self.process.stderr.close()

    def stop(self) -> str:
        """SIGINT (Ctrl-C), as a researcher stops it; returns its stderr."""
        self.process.send_signal(signal.SIGINT)
        _, stderr = self.process.communicate(timeout=10)
        return stderr


class ThreadServer(Survey):
    """The server `Server`'s process runs (`make_server(dataset, db, port=0, quiet=True, ...)`), served by a thread of
    this process: for the tests that are about what it answers, not about its process (start-up, signals, a kill),
    which saves an interpreter's start-up and imports per server. `stop` ends the loop, shuts waitress's worker threads
    down and closes every connection and the answer store, as the process does on Ctrl-C before it exits."""

    def __init__(self, dataset: Path, db: Path, **options):
        self.server = make_server(dataset, db, port=0, quiet=True, **options)
        self.url = f"http://{self.server.effective_host}:{self.server.effective_port}"
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._serve, name="survey-server", daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        server = self.server
        try:
            while not self.stopping.is_set():  # waitress's own loop, one poll at a time so that `stop` is seen
                server.asyncore.loop(timeout=0.05, use_poll=True, map=server._map, count=1)
        finally:
            server.task_dispatcher.shutdown()
            server.asyncore.close_all(server._map)  # the connections, waitress's trigger, the server and its store

    def alive(self) -> bool:
        return self.thread.is_alive()

    def stop(self) -> str:
        """Stops serving and closes the store; returns "" (a thread has no stderr of its own)."""
        self.stopping.set()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive(), "the server's thread did not stop"
        return ""


def dealt(plan: list[dict], question_id: int) -> tuple[tuple[int, ...], int]:
    """The choice order and question position a plan dealt for a question."""
    page = next(p for p in plan if p["kind"] == "question" and p["question_id"] == question_id)
    return tuple(page["choice_order"]), page["question_position"]


def survey_command(*args: str) -> tuple[int, str, str]:
    """`metriclearn-survey ARGS` in this process (no interpreter start-up): exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(arg) for arg in args])
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def wait_until(condition, timeout: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)
