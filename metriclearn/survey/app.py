"""The served survey as a WSGI application: the site's files and three JSON endpoints over the answer store.

- ``POST /api/session`` ``{participant_id, token}``: a new participant (token null; an invited
  id where the survey has a list, `metriclearn.survey.participants`) gets a token and the plan
  the server dealt them (`metriclearn.survey.plan`); a returning one must send their token
  and gets back the same plan and what they already answered; anybody else is 409.
- ``POST /api/answers`` ``{participant_id, token, answers: [...], attention: [...]}``: one
  page's entries (`metriclearn.survey.answers`), each checked against the participant's plan,
  stored in one transaction and committed before the 200.
- ``POST /api/finish`` ``{participant_id, token}``: the participant reached the end; nothing is
  accepted from them after it (409).
- ``POST /api/next`` ``{participant_id, token}``, in an adaptive survey only
  (`metriclearn.survey.adaptive`): the participant's next question page, chosen by the server and
  recorded before it is sent (a served page not yet answered is sent again; ``{"page": null}``
  once every question was served). Answers are accepted only to questions served this way.

``GET /api/status`` gives the answers per question and criterion (and, adaptive, the estimate's
version). Every refusal is JSON
``{"error": "..."}`` naming the entry and key: a malformed body 400, a question, criterion,
choice, position, order or check the survey (or the plan) does not have 422, a wrong token or
an id not invited 403, a repeat or an answer after finishing 409, a body over 64 KiB 413, and a
store that cannot write (a full disk) 503; the server goes on.
"""

from __future__ import annotations

import json
import sqlite3
import sys
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from metriclearn.errors import MetricLearnError
from metriclearn.survey.adaptive import AdaptiveSurvey
from metriclearn.survey.answers import SubmissionError, check_participant_id, parse_entries
from metriclearn.survey.json_file import parse_json
from metriclearn.survey.plan import deal_adaptive_plan, deal_plan
from metriclearn.survey.store import AnswerStore

__all__ = ["MAX_BODY", "SurveyApp"]

MAX_BODY = 64 * 1024
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".png": "image/png",
    ".json": "application/json",
    ".md": "text/markdown; charset=utf-8",
}
REASONS = {
    200: "OK",
    400: "Bad Request",
    403: "Forbidden",
    404: "Not Found",
    405: "Method Not Allowed",
    409: "Conflict",
    411: "Length Required",
    413: "Content Too Large",
    422: "Unprocessable Content",
    500: "Internal Server Error",
    503: "Service Unavailable",
}
Reply = tuple[int, dict[str, Any]]


class SurveyApp:
    """The WSGI callable: `files` by URL path, `store` for the answers, the plan's number of attention checks, the
    invited ids (None: anyone may start a session) and the adaptive design (None: every question dealt up front)."""

    def __init__(
        self,
        files: dict[str, bytes],
        store: AnswerStore,
        attention_checks: int,
        invited: frozenset[str] | None = None,
        adaptive: AdaptiveSurvey | None = None,
    ):
        self.files, self.store, self.attention_checks, self.invited = files, store, attention_checks, invited
        self.adaptive = adaptive
        self.posts: dict[str, Callable[[dict[str, Any], str, dict[str, Any]], Reply]] = {
            "/api/session": self._session,
            "/api/answers": self._answers,
            "/api/finish": self._finish,
        }
        if adaptive is not None:
            self.posts["/api/next"] = self._next

    def __call__(self, environ: dict[str, Any], start_response: Callable) -> Iterable[bytes]:
        try:
            status, body, content_type = self._respond(environ)
        except SubmissionError as exc:
            status, body, content_type = exc.status, _json({"error": str(exc)}), "application/json"
        except sqlite3.Error as exc:  # a full disk, a file made read-only while serving
            print(f"metriclearn-survey: the answer store cannot write: {exc}", file=sys.stderr, flush=True)
            status, body = (
                503,
                _json(
                    {
                        "error": f"the answers could not be stored ({exc}); nothing of this request was "
                        "stored, try again later"
                    }
                ),
            )
            content_type = "application/json"
        except Exception:  # a defect: the operator sees the traceback, the client a JSON 500 without it
            traceback.print_exc()
            status, body, content_type = (
                500,
                _json({"error": "internal error; nothing of this request was stored"}),
                "application/json",
            )
        start_response(
            f"{status} {REASONS.get(status, '')}",
            [
                ("Content-Type", content_type),
                ("Content-Length", str(len(body))),
                ("Cache-Control", "no-store"),
                ("X-Content-Type-Options", "nosniff"),
            ],
        )
        return [body]

    def _respond(self, environ: dict[str, Any]) -> tuple[int, bytes, str]:
        method, path = environ["REQUEST_METHOD"], environ.get("PATH_INFO", "/")
        if method in ("GET", "HEAD"):
            name = path.lstrip("/") or "index.html"
            if name == "api/status":
                return 200, _json(self._status()), "application/json"
            if name not in self.files:
                raise SubmissionError(f"no such page: /{name[:200]}", 404)
            return 200, self.files[name], CONTENT_TYPES.get(Path(name).suffix, "application/octet-stream")
        if method != "POST":
            raise SubmissionError(f"method {method[:20]} is not served; expected GET or POST", 405)
        if path not in self.posts:
            raise SubmissionError(f"no such endpoint: POST {path[:200]}; expected one of {sorted(self.posts)}", 404)
        payload = _body(environ)
        participant_id = check_participant_id("participant_id", payload.get("participant_id"))
        status, reply = self.posts[path](payload, participant_id, environ)
        return status, _json(reply), "application/json"

    def _status(self) -> dict[str, Any]:
        counts = {str(q): {c: int(n) for c, n in row.items()} for q, row in self.store.counts().iterrows()}
        if self.adaptive is None:
            return {"answers": counts}
        return {
            "answers": counts,
            "policy": self.adaptive.options.policy,
            "estimate_version": self.adaptive.published().version,
        }

    def _plan(self) -> list[dict[str, Any]]:
        if self.adaptive is None:
            return deal_plan(self.store.key, self.attention_checks)
        return deal_adaptive_plan(
            self.store.key, self.adaptive.tasks, self.adaptive.options.questions, self.attention_checks
        )

    def _session(self, payload: dict[str, Any], participant_id: str, environ: dict[str, Any]) -> Reply:
        _only(payload, ("participant_id", "token"))
        token = _token(payload)
        if self.invited is not None and participant_id not in self.invited:
            raise SubmissionError(
                f"participant id {participant_id[:60]!r} is not invited to this survey; use the link you were given",
                403,
            )
        session = self.store.start_session(participant_id, token, environ.get("HTTP_USER_AGENT", ""), self._plan())
        return 200, {
            "participant_id": participant_id,
            "token": session.token,
            "answered": session.answered,
            "attention": session.attention,
            "plan": session.plan,
        }

    def _answers(self, payload: dict[str, Any], participant_id: str, environ: dict[str, Any]) -> Reply:
        _only(payload, ("participant_id", "token", "answers", "attention"))
        answers, checks = parse_entries(payload, self.store.key, participant_id, "body", self.attention_checks)
        self.store.add(participant_id, _token(payload), answers, checks)
        if self.adaptive is not None and answers:
            self.adaptive.answered()
        return 200, {"stored": {"answers": len(answers), "attention": len(checks)}}

    def _next(self, payload: dict[str, Any], participant_id: str, environ: dict[str, Any]) -> Reply:
        _only(payload, ("participant_id", "token"))
        token = _token(payload)
        pending = self.store.pending(participant_id, token)
        if pending.page is None and pending.position is not None:  # chosen outside the store's lock, then recorded
            return 200, {"page": self.store.serve(participant_id, token, self.adaptive.choose(pending))}
        return 200, {"page": pending.page}

    def _finish(self, payload: dict[str, Any], participant_id: str, environ: dict[str, Any]) -> Reply:
        _only(payload, ("participant_id", "token"))
        self.store.finish(participant_id, _token(payload))
        return 200, {"finished": participant_id}


def _json(payload: dict[str, Any]) -> bytes:
    return json.dumps(payload).encode()


def _only(payload: dict[str, Any], keys: tuple[str, ...]) -> None:
    unknown = sorted(set(payload) - set(keys))
    if unknown:
        raise SubmissionError(f"unknown keys {[k[:40] for k in unknown][:10]}; expected {', '.join(keys)}")


def _token(payload: dict[str, Any]) -> str | None:
    token = payload.get("token")
    if token is not None and not isinstance(token, str):
        raise SubmissionError(f"token: {str(token)[:60]!r} is not text or null")
    return token


def _body(environ: dict[str, Any]) -> dict[str, Any]:
    """The request's JSON object (waitress has already refused a body over MAX_BODY or a malformed length)."""
    length = int(environ.get("CONTENT_LENGTH") or 0)
    if length == 0:
        raise SubmissionError("the request has no body; expected a JSON object", 411)
    raw = environ["wsgi.input"].read(length)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SubmissionError(f"the body is not UTF-8 ({exc}); expected a JSON object") from None
    try:
        payload = parse_json(text, "body", "expected a JSON object")
    except MetricLearnError as exc:
        raise SubmissionError(str(exc)) from None
    if not isinstance(payload, dict):
        raise SubmissionError(f"the body is a JSON {type(payload).__name__}; expected an object")
    return payload
