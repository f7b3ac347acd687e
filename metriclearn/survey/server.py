"""The survey served from this machine: the site, and each answer stored in SQLite as it arrives.

`make_server(dataset_dir, db, host, port)` returns a `ThreadingHTTPServer` (the standard
library's; one thread per connection) that serves the survey's site in ``server`` mode and
three JSON endpoints:

- ``POST /api/session`` ``{participant_id, token}``: a new participant gets a token (token
  null); a returning one must send the token they were given (the page keeps it in the
  browser's localStorage) and gets back what they already answered; anybody else is 409.
- ``POST /api/answers`` ``{participant_id, token, answers: [...], attention: [...]}``: one
  page's entries (`metriclearn.survey.answers`), stored in one transaction and committed before
  the 200, so an acknowledged answer survives a killed server.
- ``POST /api/finish`` ``{participant_id, token}``: the participant reached the end.

``GET /api/status`` gives the answers per question and criterion. A malformed body is 400, a
question, criterion, choice or position the survey does not have 422, a wrong token 403, an
answer given before 409, a body over 64 KiB 413; each with ``{"error": "..."}`` naming the
entry and key, and the server goes on.
"""

from __future__ import annotations

import json
import sys
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.survey.answers import SubmissionError, check_participant_id, parse_entries
from metriclearn.survey.config import load_config
from metriclearn.survey.site import site_files
from metriclearn.survey.store import AnswerStore

__all__ = ["MAX_BODY", "SurveyServer", "make_server"]

MAX_BODY = 64 * 1024
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".png": "image/png", ".json": "application/json",
                 ".md": "text/markdown; charset=utf-8"}


class SurveyServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer holding the site's files and the answer store."""

    daemon_threads = True  # a stalled browser never keeps the server from stopping
    # socketserver's default backlog of 5 resets connections when a class of participants starts at once
    request_queue_size = 128

    def __init__(self, address: tuple[str, int], files: dict[str, bytes], store: AnswerStore, quiet: bool):
        super().__init__(address, SurveyHandler)
        self.files, self.store, self.quiet = files, store, quiet

    def server_close(self) -> None:
        super().server_close()
        self.store.close()


class SurveyHandler(BaseHTTPRequestHandler):
    server: SurveyServer
    timeout = 60  # seconds a connection may idle mid-request before its thread gives up

    def log_message(self, format: str, *args: Any) -> None:
        if not self.server.quiet:
            sys.stderr.write(f"{self.address_string()} {format % args}\n")

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, payload: dict[str, Any]) -> None:
        self._send(status, json.dumps(payload).encode(), "application/json")

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0].lstrip("/") or "index.html"
        if path == "api/status":
            counts = self.server.store.counts()
            self._json(200, {"answers": {str(q): {c: int(n) for c, n in row.items()} for q, row in counts.iterrows()}})
        elif path in self.server.files:
            self._send(200, self.server.files[path], CONTENT_TYPES.get(Path(path).suffix, "application/octet-stream"))
        else:
            self._json(404, {"error": f"no such page: /{path}"})

    def _body(self) -> dict[str, Any]:
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            raise SubmissionError("the request has no Content-Length; expected a JSON body", 411)
        if int(length) > MAX_BODY:
            raise SubmissionError(f"the body has {length} bytes; at most {MAX_BODY} are accepted", 413)
        raw = self.rfile.read(int(length))
        try:
            payload = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SubmissionError(f"the body is not UTF-8 JSON ({exc}); expected a JSON object") from None
        if not isinstance(payload, dict):
            raise SubmissionError(f"the body is a JSON {type(payload).__name__}; expected an object")
        return payload

    def do_POST(self) -> None:
        store = self.server.store
        try:
            path = self.path.split("?", 1)[0]
            handlers = {"/api/session": self._session, "/api/answers": self._answers, "/api/finish": self._finish}
            if path not in handlers:
                raise SubmissionError(f"no such endpoint: POST {path}; expected one of {sorted(handlers)}", 404)
            payload = self._body()
            participant_id = check_participant_id("participant_id", payload.get("participant_id"))
            status, reply = handlers[path](store, payload, participant_id)
        except SubmissionError as exc:
            self._json(exc.status, {"error": str(exc)})
            return
        self._json(status, reply)

    def _session(self, store: AnswerStore, payload: dict[str, Any], participant_id: str) -> tuple[int, dict[str, Any]]:
        token = payload.get("token")
        if token is not None and not isinstance(token, str):
            raise SubmissionError(f"token: {str(token)[:60]!r} is not text or null")
        token, answered, attention = store.start_session(participant_id, token, self.headers.get("User-Agent", ""))
        return 200, {"participant_id": participant_id, "token": token, "answered": answered, "attention": attention}

    def _answers(self, store: AnswerStore, payload: dict[str, Any], participant_id: str) -> tuple[int, dict[str, Any]]:
        unknown = sorted(set(payload) - {"participant_id", "token", "answers", "attention"})
        if unknown:
            raise SubmissionError(f"unknown keys {unknown}; expected participant_id, token, answers, attention")
        answers, checks = parse_entries(payload, store.key, participant_id, "body")
        store.add(participant_id, payload.get("token"), answers, checks)
        return 200, {"stored": {"answers": len(answers), "attention": len(checks)}}

    def _finish(self, store: AnswerStore, payload: dict[str, Any], participant_id: str) -> tuple[int, dict[str, Any]]:
        store.finish(participant_id, payload.get("token"))
        return 200, {"finished": participant_id}


def make_server(dataset_dir: str | Path, db: str | Path, host: str = "127.0.0.1", port: int = 8000,
                config_path: str | Path | None = None, quiet: bool = False) -> SurveyServer:
    """The survey server of a dataset (its stimuli rendered), storing into `db`; port 0 picks a free port."""
    config = load_config(config_path, load_dataset(dataset_dir).criteria)
    files = site_files(dataset_dir, config, "server")
    store = AnswerStore.create(db, dataset_dir)
    try:
        return SurveyServer((host, port), files, store, quiet)
    except OSError as exc:
        store.close()
        raise MetricLearnError(f"cannot listen on {host}:{port} ({exc.strerror}); choose another --port or --host") from None
