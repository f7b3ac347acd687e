"""Validation of a preference dataset's questions.csv and responses.csv: every problem raises, naming file, line
and column.

Checks run in passes, and the first problem of the first failing pass is reported:
metadata.yaml first (`metriclearn.data.metadata_checks.validate_metadata`); then for
questions.csv and responses.csv in turn the header (the number of choices against m; missing,
extra or repeated columns), the cell values (parse, NaN, inf, empty, 64-bit range) in reading
order (`metriclearn.data.cells`), and the row meanings (ids, labels, joint limits, constraint)
in row order. Rows and values are named as `metriclearn.data.quoting` writes them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import format as fmt
from metriclearn.data.cells import Check, check_header, first_failure, parse_cells
from metriclearn.data.quoting import fail, listing, shown
from metriclearn.errors import MetricLearnError

__all__ = ["validate_questions", "validate_responses"]

_CHOICE = re.compile(r"choice(\d{1,9})_(.+)")  # a choice column; more digits than any m can be is not one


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
        fail(
            file,
            -1,
            None,
            f"the header has {columns}, {count} choices per question, but metadata.yaml's m is "
            f"{shown(m)}; m must be the number of choices per question",
        )
    if m * robot.dof > len(header):
        fail(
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
