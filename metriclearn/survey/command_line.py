"""`metriclearn-survey`: render a dataset's pictures, build or serve its survey, turn the answers into a dataset.

    metriclearn-survey render DATASET_DIR                       # DATASET_DIR/stimuli/*.png + manifest.json
    metriclearn-survey build DATASET_DIR --out site/            # static files for any web host
    metriclearn-survey build DATASET_DIR --jatos --out study.jzip   # a JATOS study archive
    metriclearn-survey import answers-*.json --dataset DATASET_DIR --out collected/   # or JATOS's .zip / .txt export
    metriclearn-survey serve DATASET_DIR --db answers.sqlite --port 8000 [--invited ids.txt]
    metriclearn-survey serve POOL_DIR --db answers.sqlite --adaptive information_gain --questions 12 \
        [--pool 2000 --pool-seed 0 --robot planar3]   # each next question chosen by the server from the pool
    metriclearn-survey status --db answers.sqlite               # answers per question and criterion, live
    metriclearn-survey reissue --db answers.sqlite --participant ID   # a new token for a lost browser
    metriclearn-survey export --db answers.sqlite --out collected/ [--exclude-inattentive]

``build`` and ``serve`` draw the pictures first where the dataset has none (with a progress bar),
and take ``--config FILE`` (`metriclearn.survey.config`: consent, instructions, prompts,
attention checks). A problem (a missing file, answers of another survey, a folder that holds a
dataset) is one line on stderr and exit code 2.

>>> parse_args(["export", "--db", "a.sqlite", "--out", "x"]).exclude_inattentive
False
"""

from __future__ import annotations

import argparse
import hashlib
import shlex
import sys
from pathlib import Path
from urllib.parse import urlencode

from metriclearn.data import load_dataset
from metriclearn.data.format import METADATA_FILE, QUESTIONS_FILE
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.survey.adaptive import POLICIES, AdaptiveOptions
from metriclearn.survey.answers import ParticipantFile, SurveyKey, answers_record, read_answers_file
from metriclearn.survey.collected import write_collected
from metriclearn.survey.config import load_config
from metriclearn.survey.jatos import ARCHIVES, TEXT_EXPORTS, build_jatos, jatos_results
from metriclearn.survey.json_file import parse_json
from metriclearn.survey.pool_folder import draw_pool_folder
from metriclearn.survey.server import ServerLimits, make_server, serve_until_stopped
from metriclearn.survey.site import build_site
from metriclearn.survey.stimuli import ensure_stimuli, render_stimuli
from metriclearn.survey.store import AnswerStore, Participant

__all__ = ["main", "parse_args"]


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The command line's arguments: one subcommand (render, build, serve, import, export, status, reissue) and its
    options."""
    parser = argparse.ArgumentParser(prog="metriclearn-survey", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    render = commands.add_parser("render", help="draw every question's start and choices into DATASET_DIR/stimuli/")
    render.add_argument("dataset", type=Path)
    build = _build_parser(commands)
    serve = _serve_parser(commands)
    imported = commands.add_parser("import", help="answers files of a static survey -> a dataset folder")
    for sub in (build, serve, imported):
        sub.add_argument(
            "--config", type=Path, help="survey config (YAML): consent, instructions, prompts, attention checks"
        )
    imported.add_argument(
        "files",
        type=Path,
        nargs="+",
        help="answers files (.json) of a static build, or JATOS exports (.zip, .jrzip, .txt)",
    )
    imported.add_argument("--dataset", type=Path, required=True, help="the dataset the survey was built from")
    export = commands.add_parser("export", help="a served survey's answers -> a dataset folder")
    export.add_argument("--db", type=Path, required=True)
    _output_options(build, imported, export)
    _store_parsers(commands)
    return parser.parse_args(argv)


def _build_parser(commands: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """``build``: the static survey of a dataset."""
    build = commands.add_parser("build", help="write the static survey (answers come back as downloaded JSON files)")
    build.add_argument("dataset", type=Path)
    build.add_argument("--out", type=Path, required=True, help="the site's folder (with --jatos: the .jzip file)")
    build.add_argument("--jatos", action="store_true", help="write a JATOS study archive (.jzip) instead of a folder")
    return build


def _serve_parser(commands: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """``serve``: the answers' store, who may take part, the adaptive policy and its pool, the server's limits."""
    serve = commands.add_parser("serve", help="serve the survey, storing each answer in SQLite as it arrives")
    serve.add_argument("dataset", type=Path)
    serve.add_argument("--db", type=Path, required=True)
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0: every network interface)")
    serve.add_argument("--port", type=int, default=8000, help="0 picks a free port")
    serve.add_argument("--quiet", action="store_true", help="no warnings from the server stack on stderr")
    serve.add_argument(
        "--invited", type=Path, help="text file of the participant ids that may take the survey, one per line"
    )
    serve.add_argument(
        "--adaptive",
        choices=POLICIES,
        help="choose each participant's next question from the pool (DATASET_DIR's questions) as they answer",
    )
    serve.add_argument("--questions", type=int, default=AdaptiveOptions().questions, help="questions per participant")
    serve.add_argument("--pool", type=int, help="draw a pool of this many candidates into the new folder DATASET_DIR")
    serve.add_argument("--pool-seed", type=int, default=0, help="the generator's seed for --pool")
    serve.add_argument("--robot", default="planar3", help="the robot of a --pool")
    defaults = ServerLimits()
    serve.add_argument("--max-connections", type=int, default=defaults.connections, help="open connections at most")
    serve.add_argument(
        "--idle-timeout", type=int, default=defaults.idle_timeout, help="seconds before an idle connection is closed"
    )
    serve.add_argument(
        "--request-timeout",
        type=int,
        default=defaults.request_timeout,
        help="seconds a client has to send a whole request",
    )
    return serve


def _output_options(
    build: argparse.ArgumentParser, imported: argparse.ArgumentParser, export: argparse.ArgumentParser
) -> None:
    """The dataset folder that ``import`` and ``export`` write, and ``--overwrite`` for every command that writes."""
    for sub in (imported, export):
        sub.add_argument("--out", type=Path, required=True)
        sub.add_argument(
            "--exclude-inattentive",
            action="store_true",
            help="leave out of responses.csv every participant who failed an attention check",
        )
    for sub in (build, imported, export):
        sub.add_argument("--overwrite", action="store_true", help="replace what --out holds")


def _store_parsers(commands: argparse._SubParsersAction) -> None:
    """``status`` and ``reissue``: reading a served survey's store, and a participant's new token."""
    status = commands.add_parser("status", help="answers per question and criterion, participants, attention checks")
    status.add_argument("--db", type=Path, required=True)
    reissue = commands.add_parser("reissue", help="a new session token for a participant whose browser lost theirs")
    reissue.add_argument("--db", type=Path, required=True)
    reissue.add_argument("--participant", required=True)


def _command(argv: list[str]) -> str:
    return shlex.join(["metriclearn-survey", *argv])


def _import(args: argparse.Namespace, argv: list[str]) -> str:
    data = load_dataset(args.dataset)
    attention_checks = load_config(args.config, data.criteria)["attention_checks"]
    questions = (args.dataset / QUESTIONS_FILE).read_bytes()
    key = SurveyKey(
        hashlib.sha256(questions).hexdigest(), data.m, data.criteria, frozenset(data.questions["question_id"].tolist())
    )
    files, owners = [], {}
    for path in args.files:
        for where, record in _records(path, key, attention_checks):
            if record.participant_id in owners:
                raise MetricLearnError(
                    f"{where}: participant {record.participant_id!r} is also the participant of "
                    f"{owners[record.participant_id]}; each participant's answers are imported once"
                )
            owners[record.participant_id] = where
            files.append(record)
    written = write_collected(
        args.out,
        questions.decode("utf-8-sig"),
        (args.dataset / METADATA_FILE).read_bytes().decode("utf-8-sig"),
        [Participant(f.participant_id, f.started, f.finished, f.user_agent) for f in files],
        [a for f in files for a in f.answers],
        [c for f in files for c in f.attention],
        [str(path) for path in args.files],
        _command(argv),
        args.exclude_inattentive,
        args.overwrite,
    )
    return f"imported {len(written.responses)} answers of {len(files)} participants into {args.out}"


def _records(path: Path, key: SurveyKey, attention_checks: int) -> list[tuple[str, ParticipantFile]]:
    """The participants' answers in one file: a static build's answers file, or every result of a JATOS export."""
    if path.suffix not in (*ARCHIVES, *TEXT_EXPORTS):
        return [(str(path), read_answers_file(path, key, attention_checks))]
    hint = "expected the answers the survey page submitted to JATOS"
    return [
        (where, answers_record(parse_json(text, where, hint), where, path, key, attention_checks))
        for where, text in jatos_results(path)
    ]


def _export(args: argparse.Namespace, argv: list[str]) -> str:
    store = AnswerStore.open(args.db)
    try:
        written = write_collected(
            args.out,
            store.questions_text,
            store.metadata_text,
            store.participants(),
            store.answers(),
            store.attention(),
            str(args.db),
            _command(argv),
            args.exclude_inattentive,
            args.overwrite,
            store.policy,
        )
    finally:
        store.close()
    participants = written.responses["participant_id"].nunique()
    return f"exported {len(written.responses)} answers of {participants} participants into {args.out}"


def _status(args: argparse.Namespace) -> str:
    store = AnswerStore.open(args.db)
    try:
        counts, participants, checks = store.counts(), store.participants(), store.attention()
    finally:
        store.close()
    finished = sum(p.finished is not None for p in participants)
    passed = sum(c.passed for c in checks)
    return "\n".join(
        [
            f"{args.db}: survey of {store.dataset}",
            f"participants: {len(participants)} started, {finished} finished; attention checks: {passed} of {len(checks)} passed",
            f"answers per question and criterion ({int(counts['answers'].sum())} in all):",
            counts.to_string(),
        ]
    )


def _reissue(args: argparse.Namespace) -> str:
    store = AnswerStore.open(args.db)
    try:
        token = store.reissue(args.participant)
    finally:
        store.close()
    link = urlencode({"participant": args.participant, "token": token})
    return (
        f"new token for participant {args.participant!r} (the old one no longer works); send them the survey's "
        f"address with ?{link} (the page keeps the token and drops it from the address)"
    )


def _serve(args: argparse.Namespace) -> None:
    limits = ServerLimits(
        connections=args.max_connections, idle_timeout=args.idle_timeout, request_timeout=args.request_timeout
    )
    adaptive = None if args.adaptive is None else AdaptiveOptions(args.adaptive, args.questions)
    server = make_server(
        args.dataset, args.db, args.host, args.port, args.config, args.quiet, limits, args.invited, adaptive
    )
    serve_until_stopped(
        server,
        lambda: print(
            f"metriclearn-survey: serving the survey of {args.dataset} at http://{server.effective_host}:"
            f"{server.effective_port}/?participant=ID; answers in {args.db} (Ctrl-C stops)",
            flush=True,
        ),
    )


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    with command_line_errors():
        if args.command == "serve" and args.pool is not None:
            if args.adaptive is None:
                raise MetricLearnError("--pool draws the pool of an adaptive survey; give --adaptive POLICY too")
            draw_pool_folder(args.dataset, args.robot, args.pool, args.pool_seed, progress=True)
        if args.command in ("build", "serve"):
            ensure_stimuli(args.dataset)  # a dataset without pictures gets them drawn first
        if args.command == "render":
            manifest = render_stimuli(args.dataset, progress=True)
            print(
                f"rendered {len(manifest['sha256'])} pictures of {len(manifest['questions'])} questions into "
                f"{args.dataset / 'stimuli'}"
            )
        elif args.command == "build" and args.jatos:
            archive = build_jatos(args.dataset, args.out, args.config, args.overwrite)
            print(f"wrote the JATOS study archive {archive}; import it in JATOS (Study > Import study)")
        elif args.command == "build":
            written = build_site(args.dataset, args.out, args.config, args.overwrite)
            print(f"wrote {len(written)} files into {args.out}; open {args.out / 'index.html'}?participant=ID")
        elif args.command == "serve":
            _serve(args)
        elif args.command == "import":
            print(_import(args, argv))
        elif args.command == "export":
            print(_export(args, argv))
        elif args.command == "reissue":
            print(_reissue(args))
        else:
            print(_status(args))
