"""Validation of a preference dataset: every problem raises, naming file, line and column.

Checks run in passes, and the first problem of the first failing pass is reported:
metadata.yaml (keys and their types, robot, dof, joint names, m, criteria); then for
questions.csv and responses.csv in turn the header (the number of choices against m; missing,
extra or repeated columns), the cell values (parse, NaN, inf, empty, 64-bit range) in reading
order, and the row meanings (ids, labels, joint limits, constraint) in row order. Rows are named
as `line L (data row r)`: L counts lines as an editor does (the header is line 1) and r counts
data rows from 1, so r = L - 1. Every message stays short (under 1 KB) whatever the files hold:
quoted values are cut (`shown`) and lists of expected items abbreviated (`listing`).

>>> location("questions.csv", 0, "task")
"questions.csv, line 2 (data row 1), column 'task'"
>>> listing(range(100))
'[0, 1, 2, 3, 4, 5, ..., 98, 99] (100 items)'
"""

from __future__ import annotations

import datetime
import re
import reprlib
from collections.abc import Callable, Mapping, Sequence
from typing import NoReturn

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import format as fmt
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Scene

__all__ = [
    "location",
    "shown",
    "listing",
    "check_header",
    "parse_cells",
    "first_failure",
    "validate_metadata",
    "validate_questions",
    "validate_responses",
]

#: An integer cell: ASCII digits, an optional minus (not "+2", a full-width "２" or a padded " 2").
_INTEGER = re.compile(r"-?[0-9]+")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)
_INT64 = (-(2**63), 2**63 - 1)
_CHOICE = re.compile(r"choice(\d{1,9})_(.+)")  # a choice column; more digits than any m can be is not one

#: One row-level check: (column label, column position, failing rows, message for a failing row).
Check = tuple[str, int, np.ndarray, Callable[[int], str]]

_SHOWN = reprlib.Repr()  # reprlib never builds the whole repr of a huge value, only what is shown
_SHOWN.maxlevel, _SHOWN.maxdict, _SHOWN.maxlist, _SHOWN.maxtuple, _SHOWN.maxset = 3, 6, 6, 6, 6
_SHOWN.maxstring = _SHOWN.maxlong = _SHOWN.maxother = 60


def shown(value: object, limit: int = 80) -> str:
    """`repr(value)`, cut to about `limit` characters with '...' (long text, lists, huge numbers)."""
    text = _SHOWN.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def listing(items: Sequence[object], limit: int = 8) -> str:
    """`[a, b, c]` with every item `shown`; of more than `limit` items, the first limit - 2, '...', the last 2
    and the count."""
    items = list(items)
    if len(items) <= limit:
        return "[" + ", ".join(map(shown, items)) + "]"
    head, tail = ", ".join(map(shown, items[: limit - 2])), ", ".join(map(shown, items[-2:]))
    return f"[{head}, ..., {tail}] ({len(items)} items)"


def location(file: str, row: int | None = None, column: str | None = None) -> str:
    """`file, line L (data row r), column 'c'` for a 0-based data row (None: the whole file/row)."""
    parts = [file]
    if row is not None:
        parts.append("line 1 (header)" if row < 0 else f"line {row + 2} (data row {row + 1})")
    if column is not None:
        parts.append(f"column {shown(column)}")
    return ", ".join(parts)


def _fail(file: str, row: int | None, column: str | None, message: str) -> NoReturn:
    raise MetricLearnError(f"{location(file, row, column)}: {message}")


def check_header(file: str, header: Sequence[str], expected: Sequence[str], context: str) -> None:
    """Raise on a repeated, missing or unexpected column (in that order)."""
    seen: set[str] = set()
    for name in header:
        if name in seen:
            _fail(file, -1, name, f"column {shown(name)} appears twice")
        seen.add(name)
    columns = f"expected the columns {listing(expected, 20)} ({context})"  # planar3's 20 in full
    for name in expected:
        if name not in seen:
            _fail(file, -1, name, f"missing column {shown(name)}; {columns}")
    known = set(expected)
    for name in header:
        if name not in known:
            _fail(file, -1, name, f"unexpected column {shown(name)}; {columns}")


def _integer_problem(v: str) -> str | None:
    if not _INTEGER.fullmatch(v):
        return (
            "empty cell; expected an integer"
            if v == ""
            else f"value {shown(v)} is not an integer written in ASCII digits (e.g. 2 or -1)"
        )
    # more than 19 digits cannot be int64 (and int() of thousands of digits is refused by Python itself)
    if len(v.lstrip("-").lstrip("0")) > 19 or not _INT64[0] <= int(v) <= _INT64[1]:
        return f"value {shown(v)} is outside the 64-bit integer range {_INT64[0]}..{_INT64[1]}"
    return None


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
        reasons = [_integer_problem(v) for v in values]
        parsed = pd.Series([int(v) if r is None else 0 for v, r in zip(values, reasons)], dtype="int64")
    else:
        parsed = pd.to_numeric(text, errors="coerce").astype("float64")
        numbers = parsed.to_numpy()
        for i, v in enumerate(values):
            if v == "":
                reasons[i] = "empty cell; expected a finite number"
            elif _NAN.fullmatch(v.strip()):
                reasons[i] = f"value {shown(v)} is NaN; expected a finite number"
            elif np.isnan(numbers[i]):
                reasons[i] = f"value {shown(v)} is not a number"
            elif np.isinf(numbers[i]):
                reasons[i] = f"value {shown(v)} is infinite; expected a finite number"
    return np.array([r is not None for r in reasons]), reasons, parsed


def parse_cells(file: str, raw: pd.DataFrame, kinds: Mapping[str, str]) -> pd.DataFrame:
    """Typed copy of a raw text table; raises on the first bad cell in reading order.

    Args:
        raw: the data rows as text, columns as in the file.
        kinds: column -> "str", "int" (int64) or "float".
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


def _kind(value: object) -> str:
    """What a YAML value is, in the words of the messages: 'text', 'an integer', 'a list', ..."""
    kinds = (
        (bool, "a boolean"),
        (int, "an integer"),
        (float, "a decimal number"),
        (str, "text"),
        (list, "a list"),
        (Mapping, "a mapping"),
        (datetime.date, "a date"),
        (type(None), "null"),
    )
    return next((name for kind, name in kinds if isinstance(value, kind)), type(value).__name__)


def _typed(file: str, key: str, value: object, ok: bool, expected: str) -> None:
    """Raise unless `ok`: the key's value must be `expected` (e.g. 'an integer'), not what it is."""
    if not ok:
        _key(file, key, f"must be {expected}, not {_kind(value)} ({shown(value)})")


def validate_metadata(file: str, metadata: object) -> robots.Robot:
    """Check metadata.yaml's content and return the robot it names; every key's type is checked before its value.

    In order: the mapping and its keys, the robot (`_robot_keys`), the study's shape (`_shape_keys`),
    how it was made (`_created_keys`) and whether it is simulated (`_simulated_keys`).
    """
    if not isinstance(metadata, Mapping):
        raise MetricLearnError(
            f"{file}: expected a mapping with keys {list(fmt.METADATA_KEYS)}, got {_kind(metadata)} ({shown(metadata)})"
        )
    for key in fmt.METADATA_KEYS:
        if key not in metadata:
            _key(file, key, f"missing; metadata needs the keys {list(fmt.METADATA_KEYS)}")
    robot = _robot_keys(file, metadata)
    _shape_keys(file, metadata, robot)
    _created_keys(file, metadata["created"])
    _simulated_keys(file, metadata)
    return robot


def _robot_keys(file: str, metadata: Mapping) -> robots.Robot:
    """The robot that `robot` and `robot_options` build, its `scene` (if any) checked against it."""
    name = metadata["robot"]
    _typed(file, "robot", name, isinstance(name, str), f"a robot's name as text, one of {sorted(robots.ROBOTS)}")
    if name not in robots.ROBOTS:
        _key(file, "robot", f"unknown robot {shown(name)}; expected one of {sorted(robots.ROBOTS)}")
    options = metadata.get("robot_options", {})
    _typed(
        file,
        "robot_options",
        options,
        isinstance(options, Mapping),
        "a mapping of robots.load options, e.g. {link_lengths: [1.0, 0.9, 0.5]}",
    )
    try:
        robot = robots.load(name, **options)
    except (MetricLearnError, TypeError) as exc:  # TypeError: an option name that is not text
        reason = " ".join(str(exc).split())  # robots.load's own message, whole (shown would cut it at 60 characters)
        _key(file, "robot_options", f"{shown(dict(options))} cannot build robot {name!r}: {reason}")
    if "scene" in metadata:
        try:
            Scene.from_dict(metadata["scene"], "scene").check(robot.workspace_dim, "scene")
        except MetricLearnError as exc:
            _key(file, "scene", f"{exc} (a name in {sorted(SCENES)} or a mapping: see datasets/README.md)")
    return robot


def _shape_keys(file: str, metadata: Mapping, robot: robots.Robot) -> None:
    """dof and joint_names match the robot; m (choices per question) >= 2; criteria distinct names."""
    name = metadata["robot"]
    dof, joint_names, m, criteria = (metadata[key] for key in ("dof", "joint_names", "m", "criteria"))
    _typed(file, "dof", dof, _is_int(dof), "an integer")
    if dof != robot.dof:
        _key(file, "dof", f"dof {dof} does not match robot {name!r}, which has dof {robot.dof}")
    joints = list(robot.joint_names)
    _typed(
        file,
        "joint_names",
        joint_names,
        isinstance(joint_names, list) and all(isinstance(j, str) for j in joint_names),
        f"a list of joint names as text, {joints}",
    )
    if joint_names != joints:
        _key(file, "joint_names", f"{shown(joint_names)} does not match robot {name!r}'s joints {joints}")
    _typed(file, "m", m, _is_int(m), "an integer, the number of choices per question")
    if m < 2:
        _key(file, "m", f"{m}; expected the number of choices per question, an integer >= 2")
    _typed(
        file,
        "criteria",
        criteria,
        isinstance(criteria, list) and all(isinstance(c, str) for c in criteria),
        "a list of criterion names as text, e.g. [naturalness]",
    )
    if not criteria or not all(criteria) or len(set(criteria)) != len(criteria):
        _key(file, "criteria", f"{shown(criteria)}; expected a non-empty list of distinct names, e.g. [naturalness]")


def _created_keys(file: str, created: object) -> None:
    """created: a mapping of the command line, the seed (or null) and the date."""
    _typed(file, "created", created, isinstance(created, Mapping), f"a mapping with keys {list(fmt.CREATED_KEYS)}")
    for key in fmt.CREATED_KEYS:
        if key not in created:
            _key(file, f"created.{key}", f"missing; created needs the keys {list(fmt.CREATED_KEYS)}")
    command, seed, date = (created[key] for key in fmt.CREATED_KEYS)
    _typed(file, "created.command", command, isinstance(command, str), "the command line as text")
    _typed(file, "created.seed", seed, seed is None or _is_int(seed), "an integer or null")
    _typed(file, "created.date", date, isinstance(date, (str, datetime.date)), "an ISO date, e.g. 2024-01-01")


def _simulated_keys(file: str, metadata: Mapping) -> None:
    """simulated: true or false; simulated data records its ground truth, human data has none."""
    simulated = metadata["simulated"]
    _typed(file, "simulated", simulated, isinstance(simulated, bool), "true or false")
    if simulated and not isinstance(metadata.get("ground_truth"), Mapping):
        _key(file, "ground_truth", "simulated data must record its ground truth (metrics, beta, lapse) as a mapping")
    if not simulated and "ground_truth" in metadata:
        _key(file, "ground_truth", "present, but simulated is false; human data has no ground truth")


def _limit_checks(
    robot: robots.Robot, columns: Sequence[str], values: torch.Tensor, what: str, position: Mapping[str, int]
) -> list[Check]:
    """One check per joint column: a limited joint's value (n, d) within the robot's limits (+- LIMIT_TOLERANCE)."""
    names, lower, upper, tol = robot.joint_names, robot.lower, robot.upper, fmt.LIMIT_TOLERANCE
    outside = ~robot.continuous & ((values < lower - tol) | (values > upper + tol))
    checks: list[Check] = []
    for k, column in enumerate(columns):

        def message(r: int, k: int = k) -> str:
            return (
                f"{what} has {names[k]} = {values[r, k].item()!r}, outside the joint limits "
                f"[{lower[k].item():.6g}, {upper[k].item():.6g}] of the limited joint {names[k]!r}"
            )

        checks.append((column, position[column], outside[:, k].numpy(), message))
    return checks


def _constraint_checks(table: pd.DataFrame, robot: robots.Robot, m: int, position: Mapping[str, int]) -> list[Check]:
    """The task label agrees with the geometry; the start and every choice are within the limits; every choice
    reaches the target."""
    names = robot.joint_names
    targets, starts, choices = fmt.question_tensors(table, names, m, robot.workspace_dim)
    geometric = np.array(robot.task(starts, targets), dtype=object)

    def label_message(r: int) -> str:
        side = "farther from" if geometric[r] == "contraction" else "no farther from"
        return (
            f"task {table['task'][r]!r} disagrees with the geometry: the start's end effector is {side} "
            f"the base than the target, so the task is {geometric[r]!r}"
        )

    contradicted = (table["task"].isin(fmt.TASKS) & (table["task"] != geometric)).to_numpy()
    checks: list[Check] = [("task", position["task"], contradicted, label_message)]
    checks += _limit_checks(robot, fmt.start_columns(names), starts, "the start", position)
    reached = robot.kinematics(choices).position  # closed form: validation loads no pytorch-kinematics (matplotlib)
    miss = (reached - targets[:, None, :]).norm(dim=-1)
    for j in range(m):
        columns = fmt.choice_columns(names, j)
        checks += _limit_checks(robot, columns, choices[:, j], f"choice {j}", position)

        def miss_message(r: int, j: int = j, columns: list[str] = columns) -> str:
            return (
                f"choice {j} (columns {columns}) does not satisfy the question's constraint: its end effector "
                f"{reached[r, j].tolist()} is {miss[r, j].item():.3g} m from the target {targets[r].tolist()}; "
                f"the tolerance is {fmt.TARGET_TOLERANCE:g} m"
            )

        checks.append((columns[0], position[columns[0]], (miss[:, j] > fmt.TARGET_TOLERANCE).numpy(), miss_message))
    return checks


def _check_choice_count(file: str, header: Sequence[str], robot: robots.Robot, m: int) -> None:
    """metadata.yaml's m against the header's choice<j>_<joint> columns, before any list of size m is built: the
    expected header then has at most dof + 6 more names than the file's."""
    joints = set(robot.joint_names)
    found = [int(match[1]) for column in header if (match := _CHOICE.fullmatch(column)) and match[2] in joints]
    count = max(found) + 1 if found else 0
    if count != m:
        columns = f"choice<j>_<joint> columns for j = 0..{count - 1}" if count else "no choice<j>_<joint> columns"
        _fail(
            file,
            -1,
            None,
            f"the header has {columns}, {count} choices per question, but metadata.yaml's m is "
            f"{shown(m)}; m must be the number of choices per question",
        )
    if m * robot.dof > len(header):
        _fail(
            file,
            -1,
            None,
            f"the header has {len(found)} choice<j>_<joint> columns, but m = {m} choices of "
            f"{robot.dof} joints need {m * robot.dof}",
        )


def validate_questions(file: str, raw: pd.DataFrame, robot: robots.Robot, m: int) -> pd.DataFrame:
    """Check questions.csv (raw text, header as columns); return it typed, in the writer's column order."""
    _check_choice_count(file, list(raw.columns), robot, m)
    expected = fmt.question_columns(robot.joint_names, m, robot.workspace_dim)
    context = (
        f"robot {robot.name!r} has dof={robot.dof} joints {list(robot.joint_names)}, "
        f"workspace_dim={robot.workspace_dim}, m={m} choices"
    )
    check_header(file, list(raw.columns), expected, context)
    if len(raw) == 0:
        raise MetricLearnError(f"{file}: no data rows; a dataset needs at least one question")
    kinds = {c: "int" if c == "question_id" else "str" if c in ("robot", "task") else "float" for c in expected}
    table = parse_cells(file, raw, kinds)[expected]
    position = {c: i for i, c in enumerate(raw.columns)}
    ids = table["question_id"]
    first_use = ids.groupby(ids).transform(lambda s: s.index[0]).to_numpy()
    checks: list[Check] = [
        (
            "question_id",
            position["question_id"],
            ids.duplicated().to_numpy(),
            lambda r: f"question_id {ids[r]} is already used on line {first_use[r] + 2}; ids must be unique",
        ),
        (
            "robot",
            position["robot"],
            (table["robot"] != robot.name).to_numpy(),
            lambda r: f"robot {shown(table['robot'][r])} does not match metadata.yaml's robot {robot.name!r}",
        ),
        (
            "task",
            position["task"],
            ~table["task"].isin(fmt.TASKS).to_numpy(),
            lambda r: f"unknown task {shown(table['task'][r])}; expected one of {list(fmt.TASKS)}",
        ),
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
        return (
            f"participant {shown(table['participant_id'][r])} answers question {table['question_id'][r]} for criterion "
            f"{shown(table['criterion'][r])} a second time (first on line {earlier + 2}); each may answer once"
        )

    checks: list[Check] = [
        (
            "question_id",
            position["question_id"],
            ~table["question_id"].isin(known_ids).to_numpy(),
            lambda r: (
                f"unknown question_id {table['question_id'][r]}; questions.csv has ids {listing(sorted(known_ids))}"
            ),
        ),
        (
            "criterion",
            position["criterion"],
            ~table["criterion"].isin(list(criteria)).to_numpy(),
            lambda r: f"unknown criterion {shown(table['criterion'][r])}; metadata.yaml lists {listing(criteria)}",
        ),
        (
            "choice",
            position["choice"],
            ((table["choice"] < 0) | (table["choice"] >= m)).to_numpy(),
            lambda r: f"choice {table['choice'][r]} is out of range; expected a 0-based index in 0..{m - 1}",
        ),
        ("criterion", max(position[k] for k in keys), repeated, duplicate_message),
    ]
    first_failure(file, checks)
    return table
