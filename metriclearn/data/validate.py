"""Validation of a preference dataset: every problem raises, naming file, line and column.

Checks run in passes, and the first problem of the first failing pass is reported:
metadata.yaml (keys, robot, dof, joint names, m, criteria); then for questions.csv and
responses.csv in turn the header (missing, extra or repeated columns), the cell values
(parse, NaN, inf, empty) in reading order, and the row meanings (ids, labels, constraint) in
row order. Rows are named as `line L (data row r)`: L counts lines as an editor does (the
header is line 1) and r counts data rows from 1, so r = L - 1.

>>> location("questions.csv", 0, "task")
"questions.csv, line 2 (data row 1), column 'task'"
"""

from __future__ import annotations

import datetime
import re
from collections.abc import Callable, Mapping, Sequence
from typing import NoReturn

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import format as fmt
from metriclearn.errors import MetricLearnError

__all__ = [
    "location",
    "check_header",
    "parse_cells",
    "first_failure",
    "validate_metadata",
    "validate_questions",
    "validate_responses",
]

_INTEGER = re.compile(r"[+-]?\d+")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)

#: One row-level check: (column label, column position, failing rows, message for a failing row).
Check = tuple[str, int, np.ndarray, Callable[[int], str]]


def location(file: str, row: int | None = None, column: str | None = None) -> str:
    """`file, line L (data row r), column 'c'` for a 0-based data row (None: the whole file/row)."""
    parts = [file]
    if row is not None:
        parts.append("line 1 (header)" if row < 0 else f"line {row + 2} (data row {row + 1})")
    if column is not None:
        parts.append(f"column {column!r}")
    return ", ".join(parts)


def _fail(file: str, row: int | None, column: str | None, message: str) -> NoReturn:
    raise MetricLearnError(f"{location(file, row, column)}: {message}")


def check_header(file: str, header: Sequence[str], expected: Sequence[str], context: str) -> None:
    """Raise on a repeated, missing or unexpected column (in that order)."""
    seen: set[str] = set()
    for name in header:
        if name in seen:
            _fail(file, -1, name, f"column {name!r} appears twice")
        seen.add(name)
    for name in expected:
        if name not in seen:
            _fail(file, -1, name, f"missing column {name!r}; expected the columns {list(expected)} ({context})")
    for name in header:
        if name not in expected:
            _fail(file, -1, name, f"unexpected column {name!r}; expected the columns {list(expected)} ({context})")


def _cell_problems(text: pd.Series, kind: str) -> tuple[np.ndarray, list[str | None], pd.Series]:
    """Parse one column of raw text: (bad mask, reason per row, parsed values)."""
    values = text.to_numpy(dtype=object)
    reasons: list[str | None] = [None] * len(values)
    if kind == "str":
        parsed = text.astype(str)
        for i, v in enumerate(values):
            if v == "":
                reasons[i] = "empty cell; expected a non-empty text"
    elif kind == "int":
        for i, v in enumerate(values):
            if not _INTEGER.fullmatch(v):
                reasons[i] = "empty cell; expected an integer" if v == "" else f"value {v!r} is not an integer"
        parsed = pd.Series([int(v) if r is None else 0 for v, r in zip(values, reasons)], dtype="int64")
    else:
        parsed = pd.to_numeric(text, errors="coerce").astype("float64")
        numbers = parsed.to_numpy()
        for i, v in enumerate(values):
            if v == "":
                reasons[i] = "empty cell; expected a finite number"
            elif _NAN.fullmatch(v.strip()):
                reasons[i] = f"value {v!r} is NaN; expected a finite number"
            elif np.isnan(numbers[i]):
                reasons[i] = f"value {v!r} is not a number"
            elif np.isinf(numbers[i]):
                reasons[i] = f"value {v!r} is infinite; expected a finite number"
    return np.array([r is not None for r in reasons]), reasons, parsed


def parse_cells(file: str, raw: pd.DataFrame, kinds: Mapping[str, str]) -> pd.DataFrame:
    """Typed copy of a raw text table; raises on the first bad cell in reading order.

    Args:
        raw: the data rows as text, columns as in the file.
        kinds: column -> "str", "int" or "float".
    """
    parsed, bad, reasons = {}, [], []
    for name in raw.columns:
        mask, why, parsed[name] = _cell_problems(raw[name].reset_index(drop=True), kinds[name])
        bad.append(mask)
        reasons.append(why)
    if raw.columns.size and len(raw):
        grid = np.stack(bad, axis=1)
        if grid.any():
            row, col = np.argwhere(grid)[0]
            _fail(file, int(row), raw.columns[col], reasons[col][row])
    return pd.DataFrame(parsed, columns=list(raw.columns))


def first_failure(file: str, checks: Sequence[Check]) -> None:
    """Raise for the earliest failing row; at that row, the check with the leftmost column."""
    best: tuple[int, int, int] | None = None
    for index, (_, position, mask, _) in enumerate(checks):
        rows = np.flatnonzero(mask)
        if rows.size and (best is None or (rows[0], position, index) < best):
            best = (int(rows[0]), position, index)
    if best is not None:
        row, _, index = best
        column, _, _, message = checks[index]
        _fail(file, row, column, message(row))


def _key(file: str, key: str, message: str) -> NoReturn:
    raise MetricLearnError(f"{file}, key {key!r}: {message}")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def validate_metadata(file: str, metadata: object) -> robots.Robot:
    """Check metadata.yaml's content and return the robot it names."""
    if not isinstance(metadata, Mapping):
        raise MetricLearnError(
            f"{file}: expected a mapping with keys {list(fmt.METADATA_KEYS)}, got {type(metadata).__name__}"
        )
    for key in fmt.METADATA_KEYS:
        if key not in metadata:
            _key(file, key, f"missing; metadata needs the keys {list(fmt.METADATA_KEYS)}")
    name = metadata["robot"]
    if not isinstance(name, str) or name not in robots.ROBOTS:
        _key(file, "robot", f"unknown robot {name!r}; expected one of {sorted(robots.ROBOTS)}")
    options = metadata.get("robot_options", {})
    if not isinstance(options, Mapping):
        _key(file, "robot_options", f"{options!r}; expected a mapping of robots.load options, e.g. {{link_lengths: [1.0, 0.9, 0.5]}}")
    try:
        robot = robots.load(name, **options)
    except MetricLearnError as exc:
        _key(file, "robot_options", str(exc))
    if metadata["dof"] != robot.dof or not _is_int(metadata["dof"]):
        _key(file, "dof", f"dof {metadata['dof']!r} does not match robot {name!r}, which has dof {robot.dof}")
    if metadata["joint_names"] != list(robot.joint_names):
        joints = list(robot.joint_names)
        _key(file, "joint_names", f"{metadata['joint_names']!r} does not match robot {name!r}'s joints {joints}")
    if not _is_int(metadata["m"]) or metadata["m"] < 2:
        _key(file, "m", f"{metadata['m']!r}; expected the number of choices per question, an integer >= 2")
    criteria = metadata["criteria"]
    if (
        not isinstance(criteria, list)
        or not criteria
        or not all(isinstance(c, str) and c for c in criteria)
        or len(set(criteria)) != len(criteria)
    ):
        _key(file, "criteria", f"{criteria!r}; expected a non-empty list of distinct names, e.g. [naturalness]")
    created = metadata["created"]
    if not isinstance(created, Mapping) or any(k not in created for k in fmt.CREATED_KEYS):
        _key(file, "created", f"{created!r}; expected a mapping with keys {list(fmt.CREATED_KEYS)}")
    if not isinstance(created["command"], str):
        _key(file, "created.command", f"{created['command']!r}; expected the command line as text")
    if created["seed"] is not None and not _is_int(created["seed"]):
        _key(file, "created.seed", f"{created['seed']!r}; expected an integer or null")
    if not isinstance(created["date"], (str, datetime.date)):
        _key(file, "created.date", f"{created['date']!r}; expected an ISO date")
    if not isinstance(metadata["simulated"], bool):
        _key(file, "simulated", f"{metadata['simulated']!r}; expected true or false")
    if metadata["simulated"] and not isinstance(metadata.get("ground_truth"), Mapping):
        _key(file, "ground_truth", "simulated data must record its ground truth (metrics, beta, lapse) as a mapping")
    if not metadata["simulated"] and "ground_truth" in metadata:
        _key(file, "ground_truth", "present, but simulated is false; human data has no ground truth")
    return robot


def _constraint_checks(
    table: pd.DataFrame, robot: robots.Robot, m: int, position: Mapping[str, int]
) -> list[Check]:
    """The task label agrees with the geometry; every choice is within the limits and reaches the target."""
    names = robot.joint_names
    targets, starts, choices = fmt.question_tensors(table, names, m, robot.workspace_dim)
    geometric = np.array(robot.task(starts, targets), dtype=object)

    def label_message(r: int) -> str:
        side = "farther from" if geometric[r] == "contraction" else "no farther from"
        return (f"task {table['task'][r]!r} disagrees with the geometry: the start's end effector is {side} "
                f"the base than the target, so the task is {geometric[r]!r}")

    contradicted = (table["task"].isin(fmt.TASKS) & (table["task"] != geometric)).to_numpy()
    checks: list[Check] = [("task", position["task"], contradicted, label_message)]
    lower, upper, tol = robot.lower, robot.upper, fmt.LIMIT_TOLERANCE
    outside = ~robot.continuous & ((choices < lower - tol) | (choices > upper + tol))
    reached = robot.end_effector(choices)
    miss = (reached - targets[:, None, :]).norm(dim=-1)
    for j in range(m):
        columns = fmt.choice_columns(names, j)
        for k, column in enumerate(columns):

            def limit_message(r: int, j: int = j, k: int = k) -> str:
                return (f"choice {j} has {names[k]} = {choices[r, j, k].item()!r}, outside the joint limits "
                        f"[{lower[k].item():.6g}, {upper[k].item():.6g}]")

            checks.append((column, position[column], outside[:, j, k].numpy(), limit_message))

        def miss_message(r: int, j: int = j, columns: list[str] = columns) -> str:
            return (f"choice {j} (columns {columns}) does not satisfy the question's constraint: its end effector "
                    f"{reached[r, j].tolist()} is {miss[r, j].item():.3g} m from the target {targets[r].tolist()}; "
                    f"the tolerance is {fmt.TARGET_TOLERANCE:g} m")

        checks.append((columns[0], position[columns[0]], (miss[:, j] > fmt.TARGET_TOLERANCE).numpy(), miss_message))
    return checks


def validate_questions(file: str, raw: pd.DataFrame, robot: robots.Robot, m: int) -> pd.DataFrame:
    """Check questions.csv (raw text, header as columns); return it typed, in the writer's column order."""
    expected = fmt.question_columns(robot.joint_names, m, robot.workspace_dim)
    context = (f"robot {robot.name!r} has dof={robot.dof} joints {list(robot.joint_names)}, "
               f"workspace_dim={robot.workspace_dim}, m={m} choices")
    check_header(file, list(raw.columns), expected, context)
    if len(raw) == 0:
        raise MetricLearnError(f"{file}: no data rows; a dataset needs at least one question")
    kinds = {c: "int" if c == "question_id" else "str" if c in ("robot", "task") else "float" for c in expected}
    table = parse_cells(file, raw, kinds)[expected]
    position = {c: i for i, c in enumerate(raw.columns)}
    ids = table["question_id"]
    first_use = ids.groupby(ids).transform(lambda s: s.index[0]).to_numpy()
    checks: list[Check] = [
        ("question_id", position["question_id"], ids.duplicated().to_numpy(),
         lambda r: f"question_id {ids[r]} is already used on line {first_use[r] + 2}; ids must be unique"),
        ("robot", position["robot"], (table["robot"] != robot.name).to_numpy(),
         lambda r: f"robot {table['robot'][r]!r} does not match metadata.yaml's robot {robot.name!r}"),
        ("task", position["task"], ~table["task"].isin(fmt.TASKS).to_numpy(),
         lambda r: f"unknown task {table['task'][r]!r}; expected one of {list(fmt.TASKS)}"),
        *_constraint_checks(table, robot, m, position),
    ]
    first_failure(file, checks)
    return table


def validate_responses(
    file: str, raw: pd.DataFrame, questions: pd.DataFrame, criteria: Sequence[str], m: int
) -> pd.DataFrame:
    """Check responses.csv (raw text) against the validated questions and return it typed."""
    expected = list(fmt.RESPONSE_COLUMNS)
    context = "one row per answer: who, which question, which criterion, which choice (0-based)"
    check_header(file, list(raw.columns), expected, context)
    kinds = {"participant_id": "str", "question_id": "int", "criterion": "str", "choice": "int"}
    table = parse_cells(file, raw, kinds)[expected]
    position = {c: i for i, c in enumerate(raw.columns)}
    keys = ["participant_id", "question_id", "criterion"]
    repeated = table.duplicated(subset=keys).to_numpy()
    first = table.groupby(keys, sort=False).cumcount().to_numpy()
    known_ids = set(questions["question_id"].tolist())

    def duplicate_message(r: int) -> str:
        same = (table[keys] == table.loc[r, keys]).all(axis=1).to_numpy() & (first == 0)
        earlier = int(np.flatnonzero(same)[0])
        return (f"participant {table['participant_id'][r]!r} answers question {table['question_id'][r]} for criterion "
                f"{table['criterion'][r]!r} a second time (first on line {earlier + 2}); each may answer once")

    checks: list[Check] = [
        ("question_id", position["question_id"], ~table["question_id"].isin(known_ids).to_numpy(),
         lambda r: f"unknown question_id {table['question_id'][r]}; questions.csv has ids {sorted(known_ids)}"),
        ("criterion", position["criterion"], ~table["criterion"].isin(list(criteria)).to_numpy(),
         lambda r: f"unknown criterion {table['criterion'][r]!r}; metadata.yaml lists {list(criteria)}"),
        ("choice", position["choice"], ((table["choice"] < 0) | (table["choice"] >= m)).to_numpy(),
         lambda r: f"choice {table['choice'][r]} is out of range; expected a 0-based index in 0..{m - 1}"),
        ("criterion", max(position[k] for k in keys), repeated, duplicate_message),
    ]
    first_failure(file, checks)
    return table
