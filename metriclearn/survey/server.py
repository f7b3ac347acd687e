"""The survey served from this machine: a WSGI app (`metriclearn.survey.app`) under waitress, with its limits.

`make_server(dataset_dir, db, limits)` returns a `SurveyServer`: waitress's TCP server (an
event loop that buffers every request whole before one of a few worker threads sees it, so a
slow client holds a socket, not a thread), with

- at most `ServerLimits.connections` open connections (past that, new ones wait in the
  listen backlog until one closes);
- request headers of at most 16 KiB and bodies of at most `MAX_BODY` (64 KiB), refused with
  431/413 before the rest is read;
- idle connections closed after `ServerLimits.idle_timeout` seconds, and a request not
  received whole within `ServerLimits.request_timeout` seconds of its first byte dropped, so
  that clients trickling bytes cannot hold connections forever;
- every refusal waitress itself makes (a malformed request line, a bad ``Content-Length``)
  answered as JSON ``{"error": ...}``, as the app answers its own.

`serve_until_stopped(server)` runs it until SIGINT or SIGTERM, then stops the workers and
closes the answer store.
"""

from __future__ import annotations

import json
import logging
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from waitress.channel import HTTPChannel
from waitress.parser import HTTPRequestParser
from waitress.server import TcpWSGIServer
from waitress.task import ErrorTask

from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.survey.adaptive import AdaptiveOptions, AdaptiveSurvey
from metriclearn.survey.app import MAX_BODY, SurveyApp
from metriclearn.survey.config import load_config
from metriclearn.survey.participants import load_invited
from metriclearn.survey.site import site_files
from metriclearn.survey.store import AnswerStore

__all__ = ["ServerLimits", "SurveyServer", "make_server", "serve_until_stopped"]

MAX_HEADERS = 16 * 1024


@dataclass(frozen=True)
class ServerLimits:
    """How much the server gives any client: open connections, worker threads and the two timeouts (seconds)."""

    connections: int = 500
    threads: int = 8
    idle_timeout: int = 60
    request_timeout: int = 30

    def __post_init__(self) -> None:
        for name, low in (("connections", 1), ("threads", 1), ("idle_timeout", 1), ("request_timeout", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise MetricLearnError(f"server limit {name}={value!r}; expected an integer >= {low}")


class _JsonErrorTask(ErrorTask):
    """waitress's own refusals (a bad request line or Content-Length, oversized headers or body) as JSON."""

    def execute(self) -> None:
        error = self.request.error
        body = json.dumps({"error": f"{error.reason}: {error.body}"}).encode()
        self.status = f"{error.code} {error.reason}"
        self.response_headers.append(("Content-Type", "application/json"))
        self.set_close_on_finish()
        self.content_length = len(body)
        self.write(body)


class _TimedParser(HTTPRequestParser):
    """A request parser that remembers when the request's first byte arrived (for the request timeout)."""

    def __init__(self, adj) -> None:
        super().__init__(adj)
        self.began = time.monotonic()


class _SurveyChannel(HTTPChannel):
    error_task_class = _JsonErrorTask
    parser_class = _TimedParser


class SurveyServer(TcpWSGIServer):
    """waitress's TCP server with JSON refusals and a deadline for receiving each request; `store` is the app's."""

    channel_class = _SurveyChannel

    def __init__(self, app: SurveyApp, host: str, port: int, limits: ServerLimits, quiet: bool):
        self.app, self.limits = app, limits
        super().__init__(
            app,
            map={},
            host=host,
            port=port,
            threads=limits.threads,
            connection_limit=limits.connections,
            channel_timeout=limits.idle_timeout,
            cleanup_interval=1,
            max_request_header_size=MAX_HEADERS,
            max_request_body_size=MAX_BODY,
            asyncore_use_poll=True,
            ident="metriclearn-survey",
            clear_untrusted_proxy_headers=True,
            log_socket_errors=not quiet,
        )

    @property
    def store(self) -> AnswerStore:
        return self.app.store

    def maintenance(self, now: float) -> None:
        super().maintenance(now)
        deadline = time.monotonic() - self.limits.request_timeout
        for channel in list(self.active_channels.values()):
            request = channel.request
            if isinstance(request, _TimedParser) and not request.completed and request.began < deadline:
                channel.will_close = True

    def close(self) -> None:
        super().close()
        if self.app.adaptive is not None:
            self.app.adaptive.close()
        self.store.close()


def make_server(
    dataset_dir: str | Path,
    db: str | Path,
    host: str = "127.0.0.1",
    port: int = 8000,
    config_path: str | Path | None = None,
    quiet: bool = False,
    limits: ServerLimits = ServerLimits(),
    invited: str | Path | None = None,
    adaptive: AdaptiveOptions | None = None,
) -> SurveyServer:
    """The survey server of a dataset (its stimuli rendered), storing into `db`; port 0 picks a free port. With
    `adaptive`, the dataset's questions are the pool and the server chooses each participant's next question
    (`metriclearn.survey.adaptive`).

    Everything a wrong argument can break (the dataset, the config, the database, the address) fails here, with a
    `MetricLearnError`, before anything is served."""
    data = load_dataset(dataset_dir)
    config = load_config(config_path, data.criteria)
    files = site_files(dataset_dir, config, "server")
    allowed = None if invited is None else load_invited(invited)
    if not 0 <= port <= 65535:
        raise MetricLearnError(f"--port {port}: expected a port number in 0..65535 (0 picks a free one)")
    store = AnswerStore.create(db, dataset_dir, "plan" if adaptive is None else adaptive.policy)
    logging.getLogger("waitress").setLevel(logging.ERROR if quiet else logging.INFO)
    try:
        design = None if adaptive is None else AdaptiveSurvey(data, store, adaptive)
    except BaseException:  # a pool the generator would not have drawn, too few questions for --questions
        store.close()
        raise
    try:
        return SurveyServer(
            SurveyApp(files, store, config["attention_checks"], allowed, design), host, port, limits, quiet
        )
    except (OSError, ValueError) as exc:  # waitress raises ValueError for a host it cannot resolve
        if design is not None:
            design.close()
        store.close()
        reason = getattr(exc, "strerror", None) or str(exc)
        raise MetricLearnError(f"cannot listen on {host}:{port} ({reason}); choose another --port or --host") from None


def serve_until_stopped(server: SurveyServer, ready: Callable[[], None] = lambda: None) -> None:
    """Serve until SIGINT (Ctrl-C) or SIGTERM, then stop the worker threads and close the answer store.

    `ready` (announcing the address) runs once both signals stop the server, so a stop sent as soon as it is
    announced is never lost."""
    # Both stop the server even where the shell that started it ignores SIGINT (a background job of a script):
    # Python installs no KeyboardInterrupt handler for a signal ignored at start-up.
    for stop in (signal.SIGINT, signal.SIGTERM):
        signal.signal(stop, signal.default_int_handler)
    try:
        ready()
        server.run()  # waitress's loop returns after stopping its workers on KeyboardInterrupt
    except KeyboardInterrupt:  # a stop that came before the loop began
        pass
    finally:
        server.close()
