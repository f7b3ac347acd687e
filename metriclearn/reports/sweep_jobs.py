"""The jobs of a `metriclearn-train -m` or `metriclearn-evaluate -m` sweep, each checked from its files (`load_jobs`).

A job is a folder under the sweep directory with ``.hydra/`` (Hydra's record of it) or a
``metrics.json``. Each is checked, from its files only (never the logs):

- complete: it has ``metrics.json``, which a run writes last; without one it is running (its
  lock is held), killed (a stale lock) or ended without a result;
- current: the overrides recorded in ``metrics.json`` are those of ``.hydra/overrides.yaml``
  (otherwise the file is stale, from an earlier run in that folder);
- intact: the checkpoint is there with the SHA-256 that ``metrics.json`` records (training jobs;
  a mixture run, ``metric=mixture``, has no checkpoint: its ``participants.csv`` instead);
- converged (``converged: false`` runs are marked ``*`` in the tables).

A `Job` that is complete, current and intact is tabled (`metriclearn.reports.sweep_summary.kl_tables`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import yaml

from metriclearn.errors import MetricLearnError
from metriclearn.learning.durable_files import file_sha256
from metriclearn.learning.run_directory import (
    CHECKPOINT_FILE,
    METRICS_FILE,
    PARTICIPANTS_FILE,
    lock_state,
)

__all__ = ["HELDOUT_COLUMNS", "Job", "find_jobs", "inspect_job", "load_jobs"]

_REQUIRED = ("robot", "criterion", "task", "metric", "normalization", "kl_euclidean", "kl_learned", "n_questions")
# a metriclearn-evaluate evaluation=cv job: the training KL and the held-out KL of every method
_REQUIRED_CV = (
    "robot",
    "criterion",
    "task",
    "metric",
    "normalization",
    "n_questions",
    "kl_train_euclidean",
    "kl_train_learned",
    *(f"kl_heldout_{m}" for m in ("learned", "euclidean", "fair_euclidean", "chance")),
)
#: the held-out KLs of a cv job beside its training KLs: the record's key -> the tables' column
HELDOUT_COLUMNS = {
    "kl_heldout_euclidean": "held-out Euclidean",
    "kl_heldout_fair_euclidean": "held-out fair Euclidean",
    "kl_heldout_chance": "held-out chance",
    "kl_heldout_truth": "held-out truth",
}


class Job(NamedTuple):
    """One job folder: its metrics.json record (None when missing or unreadable), its problems, whether it is tabled."""

    folder: Path
    record: dict | None
    problems: list[str]
    tabled: bool


def find_jobs(root: Path) -> list[Path]:
    """The job folders under `root` (itself included): those with .hydra/ or a metrics.json, sorted."""
    return sorted({p.parent for p in root.rglob(".hydra") if p.is_dir()} | {p.parent for p in root.rglob(METRICS_FILE)})


def _incomplete(folder: Path) -> str:
    state = lock_state(folder)
    if state is None:
        return f"incomplete: no {METRICS_FILE} (the run failed or was stopped before its end)"
    status, pid = state
    if status == "running":
        return f"running (pid {pid}): no {METRICS_FILE} yet"
    return f"killed: no {METRICS_FILE}, and the lock of its run (pid {pid}) is stale"


_TEXT_KEYS = ("robot", "criterion", "metric", "normalization")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _value_problem(record: dict, required: Sequence[str]) -> str | None:
    """What is wrong with a record's values (text keys, the tabled KLs, n_questions, converged, matrix), or None; a
    record that is not tabled (a bootstrap, a recovery) has nothing `required`."""
    if not required:
        return None
    for key in _TEXT_KEYS:
        if not isinstance(record[key], str):
            return f"{key!r} is {record[key]!r}; expected text"
    if record["task"] is not None and not isinstance(record["task"], str):
        return f"'task' is {record['task']!r}; expected text or null"
    for key in [k for k in required if k.startswith("kl_")] + [k for k in HELDOUT_COLUMNS if k in record]:
        value = record[key]
        if value is None and key not in required:
            continue  # a baseline the job has not (the truth of a dataset that is not simulated)
        if not _is_number(value):
            return f"{key!r} is {str(value)[:40]!r}; expected a number"
        if not math.isfinite(value):
            return f"{key!r} is {value}; a KL divergence is a finite number (the fit failed)"
    if (
        isinstance(record["n_questions"], bool)
        or not isinstance(record["n_questions"], int)
        or record["n_questions"] < 1
    ):
        return f"'n_questions' is {record['n_questions']!r}; expected an integer >= 1"
    if "converged" in record and not isinstance(record["converged"], bool):
        return f"'converged' is {record['converged']!r}; expected true or false"
    matrix = record.get("matrix")
    if matrix is not None and not (
        isinstance(matrix, list)
        and all(isinstance(row, list) and len(row) == len(matrix) and all(_is_number(v) for v in row) for row in matrix)
    ):
        return f"'matrix' is not a square list of lists of numbers ({str(matrix)[:60]})"
    return None


def inspect_job(folder: Path) -> Job:
    """Check one job folder (see the module docstring)."""
    record, problem = _read_record(folder)
    if record is None:
        return Job(folder, None, [problem], False)
    problems = _stale(folder, record)
    evaluation = record.get("evaluation")
    if evaluation is not None:  # no checkpoint: an evaluation's fits are batched, its record is its result
        if record.get("converged") is False:
            problems.append("not every fit converged")
        return Job(folder, record, problems, evaluation == "cv" and not problems)
    if record["metric"] == "mixture":
        return _mixture_job(folder, record, problems)
    problems += _checkpoint_problems(folder, record)
    tabled = not problems
    if record.get("converged") is False:
        problems.append(f"not converged (gradient norm {record.get('gradient_norm')})")
    return Job(folder, record, problems, tabled)


def _read_record(folder: Path) -> tuple[dict | None, str | None]:
    """The job's metrics.json record with every key its writer gives, each of the right form; else (None, why)."""
    file = folder / METRICS_FILE
    if not file.is_file():
        return None, _incomplete(folder)
    try:
        record = json.loads(file.read_text())
    except ValueError as exc:
        return None, f"{METRICS_FILE} is not valid JSON ({exc})"
    evaluation = record.get("evaluation") if isinstance(record, dict) else None
    required = _REQUIRED_CV if evaluation == "cv" else _REQUIRED if evaluation is None else ()
    missing = [key for key in required if key not in record] if isinstance(record, dict) else list(_REQUIRED)
    if missing:
        writer = f"metriclearn-evaluate evaluation={evaluation}" if evaluation else "metriclearn-train"
        return None, f"{METRICS_FILE} lacks the keys {missing}; expected a metrics.json written by {writer}"
    wrong = _value_problem(record, required)
    if wrong:
        return None, f"{METRICS_FILE}: {wrong}"
    return record, None


def _stale(folder: Path, record: dict) -> list[str]:
    """A problem when the record's overrides are not the ones Hydra wrote into the folder's .hydra/overrides.yaml."""
    overrides = folder / ".hydra" / "overrides.yaml"
    if not overrides.is_file():
        return []
    expected = yaml.safe_load(overrides.read_text()) or []
    if record.get("overrides") == expected:
        return []
    return [
        f"stale: {METRICS_FILE} is of a run with overrides {record.get('overrides')}, "
        f".hydra/overrides.yaml of one with {expected}"
    ]


def _checkpoint_problems(folder: Path, record: dict) -> list[str]:
    """A training run's checkpoint problem: missing, unverifiable (no checksum recorded) or not the recorded one."""
    checkpoint = folder / record.get("checkpoint", CHECKPOINT_FILE)
    if not checkpoint.is_file():
        return [f"checkpoint {checkpoint.name} is missing"]
    if "checkpoint_sha256" not in record:
        return [f"{METRICS_FILE} records no checkpoint_sha256, so checkpoint {checkpoint.name} cannot be verified"]
    if file_sha256(checkpoint) != record["checkpoint_sha256"]:
        return [f"checkpoint {checkpoint.name}'s SHA-256 is not the one {METRICS_FILE} records (replaced or damaged)"]
    return []


def _mixture_job(folder: Path, record: dict, problems: list[str]) -> Job:
    """A mixture run has no checkpoint: intact when its participants.csv has the SHA-256 metrics.json records."""
    participants = folder / str(record.get("participants_file", PARTICIPANTS_FILE))
    if not isinstance(record.get("components"), list) or not record["components"]:
        problems.append(f"{METRICS_FILE} of a mixture run has no 'components' list")
    elif not participants.is_file():
        problems.append(f"{participants.name} is missing")
    elif file_sha256(participants) != record.get("participants_sha256"):
        problems.append(f"{participants.name}'s SHA-256 is not the one {METRICS_FILE} records (replaced or damaged)")
    tabled = not problems
    if record.get("converged") is False:
        problems.append(f"not converged (EM stopped after {record.get('iterations')} iterations)")
    return Job(folder, record, problems, tabled)


def load_jobs(sweep_dir: str | Path) -> list[Job]:
    """Every job under `sweep_dir`, inspected."""
    root = Path(sweep_dir)
    if not root.is_dir():
        raise MetricLearnError(f"sweep directory {str(root)!r} does not exist")
    folders = find_jobs(root)
    if not folders:
        raise MetricLearnError(
            f"no jobs (folders with .hydra/ or {METRICS_FILE}) under {str(root)!r}; "
            "expected the output of metriclearn-train -m"
        )
    return [inspect_job(folder) for folder in folders]
