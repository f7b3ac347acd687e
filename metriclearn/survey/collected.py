"""Collected answers as a dataset folder that `load_dataset` reads and `metriclearn-train` fits.

`write_collected` writes, through `metriclearn.data.write_dataset` (so the folder is valid by
construction): the survey's questions.csv unchanged, responses.csv (one row per answer, the
dataset's 0-based choice index) and metadata.yaml (the source's, with ``simulated: false``, no
``ground_truth`` or ``calibration``, ``created`` naming the command, and a ``survey`` record:
where the answers came from, the participants, the exclusions). Beside them, files the loader
ignores: participants.csv (per participant: started, finished, answers, attention checks passed
and taken, excluded), attention.csv (every check: the order shown, the picture clicked,
passed) and answer_times.csv (every answer with its display position, the order shown, the
question's place in the participant's order, the response time and the policy that chose the
question: ``plan``, or an adaptive survey's policy with the pool index and the estimate's version
it was chosen under), all participants included.
With ``exclude_inattentive`` a participant who failed any attention check is left out of
responses.csv (and marked excluded in participants.csv).
"""

from __future__ import annotations

import datetime
import io
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from metriclearn.data import PreferenceData, write_dataset
from metriclearn.data.format import RESPONSE_COLUMNS
from metriclearn.errors import MetricLearnError
from metriclearn.survey.answers import START_PICTURE, Answer, AttentionResult
from metriclearn.survey.store import Participant

__all__ = ["EXTRA_FILES", "write_collected"]

EXTRA_FILES = ("participants.csv", "attention.csv", "answer_times.csv")
#: metadata keys that describe simulated answers: a collected dataset drops them.
SIMULATION_KEYS = ("ground_truth", "calibration")


def _questions_frame(questions_text: str) -> pd.DataFrame:
    # Text cells, so that write_dataset writes every number back exactly as the survey's questions.csv holds it.
    return pd.read_csv(io.StringIO(questions_text), dtype=str, keep_default_na=False, na_filter=False)


def _metadata(source: dict[str, Any], command: str, survey: dict[str, Any]) -> dict[str, Any]:
    head = {key: source[key] for key in ("robot", "dof", "m", "criteria", "joint_names")}
    rest = {
        key: value
        for key, value in source.items()
        if key not in (*head, "created", "simulated", "survey", *SIMULATION_KEYS)
    }
    created = {"command": command, "seed": None, "date": datetime.date.today().isoformat()}
    return {**head, "created": created, "simulated": False, **rest, "survey": survey}


def _frame(rows: list[dict[str, Any]], columns: Sequence[str]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(columns))


def write_collected(
    out: str | Path,
    questions_text: str,
    metadata_text: str,
    participants: Sequence[Participant],
    answers: Sequence[Answer],
    checks: Sequence[AttentionResult],
    source: str | list[str],
    command: str,
    exclude_inattentive: bool = False,
    overwrite: bool = False,
    policy: str = "plan",
) -> PreferenceData:
    """Write the collected answers of one survey as a dataset folder; returns what `load_dataset(out)` returns.
    An adaptive survey's (`policy` not "plan") questions.csv keeps only the pool's questions that were answered (a
    fit needs answers to every question it is given), with their ids; metadata's ``survey`` records the policy and
    the pool's size."""
    out = Path(out)
    failed = sorted({c.participant_id for c in checks if not c.passed})
    excluded = failed if exclude_inattentive else []
    kept = [a for a in answers if a.participant_id not in excluded]
    if not kept:
        reason = f" after excluding {len(excluded)} participants who failed an attention check" if excluded else ""
        raise MetricLearnError(f"{source}: no answers to write{reason}; a dataset needs at least one answer")
    questions = pool = _questions_frame(questions_text)
    if policy != "plan":
        asked = {str(a.question_id) for a in kept}
        questions = pool[pool["question_id"].isin(asked)].reset_index(drop=True)
    question_rank = {int(q): k for k, q in enumerate(questions["question_id"])}
    source_metadata = yaml.safe_load(metadata_text)
    responses = _responses(kept, question_rank, source_metadata["criteria"])
    survey = {
        "source": source,
        "participants": len(participants),
        "answers": len(kept),
        "attention_checks": len(checks),
        "failed_attention": failed,
        "excluded": excluded,
        "exclusion": "participants who failed any attention check" if exclude_inattentive else "none",
        "policy": policy,
        **({} if policy == "plan" else {"pool_size": len(pool), "questions_answered": len(questions)}),
    }
    data = write_dataset(out, questions, responses, _metadata(source_metadata, command, survey), overwrite=overwrite)
    _write_csv(_participants_frame(participants, answers, checks, excluded), out / "participants.csv")
    _write_csv(_attention_frame(checks), out / "attention.csv")
    _write_csv(_answer_times_frame(answers), out / "answer_times.csv")
    return data


def _responses(kept: Sequence[Answer], question_rank: dict[int, int], criteria: Sequence[str]) -> pd.DataFrame:
    """responses.csv's rows: by participant, then the question's rank (its row in questions.csv), then the
    criterion's place in `criteria`."""
    criterion_rank = {c: k for k, c in enumerate(criteria)}
    kept = sorted(kept, key=lambda a: (a.participant_id, question_rank[a.question_id], criterion_rank[a.criterion]))
    return _frame([{name: getattr(a, name) for name in RESPONSE_COLUMNS} for a in kept], RESPONSE_COLUMNS)


def _write_csv(frame: pd.DataFrame, path: Path) -> None:
    frame.to_csv(path, index=False, lineterminator="\n")


def _participants_frame(
    participants: Sequence[Participant],
    answers: Sequence[Answer],
    checks: Sequence[AttentionResult],
    excluded: Sequence[str],
) -> pd.DataFrame:
    """participants.csv: per participant, started, finished, answers, attention checks passed and taken, excluded."""
    taken = {p.participant_id: [c for c in checks if c.participant_id == p.participant_id] for p in participants}
    answered = pd.Series([a.participant_id for a in answers]).value_counts()
    return _frame(
        [
            {
                "participant_id": p.participant_id,
                "started": p.started,
                "finished": p.finished or "",
                "answers": int(answered.get(p.participant_id, 0)),
                "attention_passed": sum(c.passed for c in taken[p.participant_id]),
                "attention_checks": len(taken[p.participant_id]),
                "excluded": p.participant_id in excluded,
                "user_agent": p.user_agent,
            }
            for p in participants
        ],
        [
            "participant_id",
            "started",
            "finished",
            "answers",
            "attention_passed",
            "attention_checks",
            "excluded",
            "user_agent",
        ],
    )


def _attention_frame(checks: Sequence[AttentionResult]) -> pd.DataFrame:
    """attention.csv: every check, with the order shown and the picture clicked (start or choiceK)."""
    check_rows = [
        {
            **asdict(c),
            "choice_order": " ".join(map(str, c.choice_order)),
            "clicked": "start"
            if c.choice_order[c.position] == START_PICTURE
            else f"choice{c.choice_order[c.position]}",
        }
        for c in checks
    ]
    return _frame(
        check_rows,
        ["participant_id", "check_index", "question_id", "choice_order", "position", "clicked", "passed", "rt_ms"],
    )


def _answer_times_frame(answers: Sequence[Answer]) -> pd.DataFrame:
    """answer_times.csv: every answer, with its display position, the order shown, its place and response time, and
    the policy that chose its question (an adaptive survey's: with the pool index and the estimate's version)."""
    return _frame(
        [{**asdict(a), "choice_order": " ".join(map(str, a.choice_order))} for a in answers],
        [
            "participant_id",
            "question_id",
            "criterion",
            "choice",
            "position",
            "choice_order",
            "question_position",
            "rt_ms",
            "policy",
            "pool_index",
            "estimate_version",
        ],
    )
