"""Simultaneous participants of an adaptive served survey over real HTTP: answers acknowledged against stored, and
the time each waits for its next question.

Starts ``metriclearn-survey serve POOL_DIR --adaptive information_gain --questions Q --port 0 --quiet`` as its own
process on localhost (the pictures of a pool without them are rendered first, not timed), then --clients threads,
each a participant with its own connections (urllib), wait at a barrier and then each complete a whole survey at
once: ``POST /api/session``, then for every question ``POST /api/next`` (timed: the server chooses it with the
estimate its worker thread last published) and ``POST /api/answers`` with every criterion's answer (a random
choice), then ``POST /api/finish``. After SIGINT stops the server, the answers acknowledged (a 200) are compared
with the rows of the SQLite store. It prints the answers acknowledged, stored and lost, p50/p95/max of the time to
the next question and of the answer posts, the estimate versions the questions were chosen under, and the wall time.

    OMP_NUM_THREADS=1 python scripts/bench_survey_load.py --clients 24 --questions 12
    OMP_NUM_THREADS=1 python scripts/bench_survey_load.py --pool-dir pool/   # e.g. one `serve --pool 2000` drew

Without --pool-dir the pool is the questions of datasets/planar3_sim (no answers) in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from metriclearn.data import load_dataset, write_dataset

REPO = Path(__file__).resolve().parents[1]


def _post(url: str, payload: dict) -> tuple[int, dict]:
    request = urllib.request.Request(
        url, data=json.dumps(payload).encode(), headers={"Content-Type": "application/json"}, method="POST"
    )
    try:
        with urllib.request.urlopen(request, timeout=120) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


@dataclass
class Participant:
    """One simulated participant: what it was acknowledged and how long each request took (seconds)."""

    name: str
    acknowledged: list[tuple[str, int, str]] = field(default_factory=list)
    next_times: list[float] = field(default_factory=list)
    answer_times: list[float] = field(default_factory=list)
    versions: list[int] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)


def _complete_survey(url: str, name: str, criteria: list[str], barrier: threading.Barrier) -> Participant:
    """A whole adaptive survey for participant `name`, begun once every participant has its session."""
    me, rng = Participant(name), random.Random(name)
    status, session = _post(f"{url}/api/session", {"participant_id": name, "token": None})
    if status != 200:
        raise RuntimeError(f"{name}: session refused: {session}")
    who = {"participant_id": name, "token": session["token"]}
    barrier.wait(timeout=120)
    while True:
        begin = time.perf_counter()
        status, reply = _post(f"{url}/api/next", who)
        me.next_times.append(time.perf_counter() - begin)
        if status != 200:
            me.refused.append(f"next {status}: {reply}")
            break
        page = reply["page"]
        if page is None:
            me.next_times.pop()  # the end of the survey, not a question
            break
        me.versions.append(page["estimate_version"])
        position = rng.randrange(len(page["choice_order"]))
        entries = [
            {
                "question_id": page["question_id"],
                "criterion": criterion,
                "position": position,
                "choice_order": page["choice_order"],
                "question_position": page["question_position"],
                "rt_ms": 1000.0,
            }
            for criterion in criteria
        ]
        begin = time.perf_counter()
        status, reply = _post(f"{url}/api/answers", {**who, "answers": entries, "attention": []})
        me.answer_times.append(time.perf_counter() - begin)
        if status != 200:
            me.refused.append(f"answers {status}: {reply}")
            break
        me.acknowledged += [(name, page["question_id"], criterion) for criterion in criteria]
    _post(f"{url}/api/finish", who)
    return me


def _pool_folder(folder: Path) -> Path:
    """planar3_sim's questions without answers, written into `folder`."""
    data = load_dataset(REPO / "datasets" / "planar3_sim")
    write_dataset(folder, data.questions, data.responses.head(0), data.metadata)
    return folder


def _start_server(pool: Path, db: Path, questions: int) -> tuple[subprocess.Popen, str]:
    survey = shutil.which("metriclearn-survey")
    command = [survey] if survey else [sys.executable, "-m", "metriclearn.survey"]
    process = subprocess.Popen(
        [*command, "serve", str(pool), "--db", str(db), "--port", "0", "--quiet"]
        + ["--adaptive", "information_gain", "--questions", str(questions)],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = process.stdout.readline()
    found = re.search(r"at (http://[\d.]+:\d+)/", line)
    if not found:
        process.kill()
        raise RuntimeError(f"the server did not start: {line!r}")
    return process, found.group(1)


def _percentiles(label: str, seconds: list[float]) -> str:
    ms = 1e3 * np.array(seconds)
    return (
        f"{label}: p50 {np.percentile(ms, 50):7.1f} ms  p95 {np.percentile(ms, 95):7.1f} ms  "
        f"max {ms.max():7.1f} ms  ({len(ms)} requests)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=24)
    parser.add_argument("--questions", type=int, default=12, help="questions per participant (serve --questions)")
    parser.add_argument("--pool-dir", type=Path, help="the pool folder to serve (default: planar3_sim's questions)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        pool = args.pool_dir or _pool_folder(Path(scratch) / "pool")
        criteria = load_dataset(pool).criteria
        db = Path(scratch) / "answers.sqlite"
        started = time.perf_counter()
        server, url = _start_server(pool, db, args.questions)
        print(f"server up in {time.perf_counter() - started:.1f} s at {url}; pool {pool}", flush=True)
        barrier = threading.Barrier(args.clients)
        try:
            began = time.perf_counter()
            with ThreadPoolExecutor(max_workers=args.clients) as threads:
                futures = [
                    threads.submit(_complete_survey, url, f"load{n:02d}", criteria, barrier)
                    for n in range(args.clients)
                ]
                participants = [future.result() for future in futures]
            wall = time.perf_counter() - began
        finally:
            server.send_signal(signal.SIGINT)
            server.wait(timeout=60)
        with sqlite3.connect(db) as connection:
            stored = connection.execute("SELECT participant_id, question_id, criterion FROM answers").fetchall()
    acknowledged = [row for p in participants for row in p.acknowledged]
    lost = sorted(set(acknowledged) - set(stored))
    versions = [v for p in participants for v in p.versions]
    print(f"{args.clients} participants x {args.questions} questions x {len(criteria)} criteria, wall {wall:.1f} s")
    print(f"answers acknowledged {len(acknowledged)}, stored {len(stored)}, acknowledged but not stored {len(lost)}")
    for p in participants:
        for refusal in p.refused:
            print(f"  {p.name} refused: {refusal}")
    print(_percentiles("time to the next question", [t for p in participants for t in p.next_times]))
    print(_percentiles("answer post", [t for p in participants for t in p.answer_times]))
    print(f"estimate versions the questions were chosen under: {min(versions)}..{max(versions)}")


if __name__ == "__main__":
    main()
