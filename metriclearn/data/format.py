"""The on-disk schema of a preference dataset (see datasets/README.md) and tensor views of it.

A dataset is a folder with `questions.csv` (one row per question: its start, end-effector
target and m choices), `responses.csv` (one row per answer) and `metadata.yaml`. Joint columns
are named after the robot's joints, e.g. `start_elbow`, `choice2_elbow` for planar3.

>>> question_columns(("shoulder", "elbow", "wrist"), m=2, workspace_dim=2)[:6]
['question_id', 'robot', 'task', 'target_x', 'target_y', 'start_shoulder']
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd
import torch

from metriclearn.robots.robot import LIMIT_TOLERANCE  # re-exported: the dataset checks' slack on the limits

__all__ = [
    "QUESTIONS_FILE",
    "RESPONSES_FILE",
    "METADATA_FILE",
    "TASKS",
    "TARGET_TOLERANCE",
    "LIMIT_TOLERANCE",
    "RESPONSE_COLUMNS",
    "METADATA_KEYS",
    "CREATED_KEYS",
    "target_columns",
    "start_columns",
    "choice_columns",
    "question_columns",
    "choice_count",
    "questions_frame",
    "question_tensors",
]

QUESTIONS_FILE = "questions.csv"
RESPONSES_FILE = "responses.csv"
METADATA_FILE = "metadata.yaml"

TASKS = ("contraction", "expansion")
#: A choice satisfies its question when its end effector is within this distance (m) of the target.
TARGET_TOLERANCE = 1e-6

RESPONSE_COLUMNS = ("participant_id", "question_id", "criterion", "choice")
METADATA_KEYS = ("robot", "dof", "m", "criteria", "joint_names", "created", "simulated")
CREATED_KEYS = ("command", "seed", "date")


def target_columns(workspace_dim: int) -> list[str]:
    """`target_x`, `target_y` and, in 3-D, `target_z`."""
    return [f"target_{axis}" for axis in "xyz"[:workspace_dim]]


def start_columns(joint_names: Sequence[str]) -> list[str]:
    """One `start_<joint>` column per joint."""
    return [f"start_{name}" for name in joint_names]


def choice_columns(joint_names: Sequence[str], j: int) -> list[str]:
    """The columns of choice j (0-based): `choice<j>_<joint>`."""
    return [f"choice{j}_{name}" for name in joint_names]


def question_columns(joint_names: Sequence[str], m: int, workspace_dim: int) -> list[str]:
    """Every column of questions.csv, in the order the writer uses."""
    columns = ["question_id", "robot", "task", *target_columns(workspace_dim), *start_columns(joint_names)]
    for j in range(m):
        columns += choice_columns(joint_names, j)
    return columns


def choice_count(columns: Sequence[str], joint_names: Sequence[str]) -> int:
    """m: how many consecutive choice<j>_<first joint> columns there are from j = 0."""
    m = 0
    while f"choice{m}_{joint_names[0]}" in columns:
        m += 1
    return m


def questions_frame(
    robot_name: str,
    joint_names: Sequence[str],
    question_ids: Sequence[int],
    tasks: Sequence[str],
    targets: torch.Tensor,
    starts: torch.Tensor,
    choices: torch.Tensor,
) -> pd.DataFrame:
    """Assemble questions.csv rows from tensors.

    Args:
        question_ids, tasks: n entries each.
        targets: (n, workspace_dim); starts: (n, d); choices: (n, m, d), all float64.
    Returns:
        A DataFrame with the columns of `question_columns`.
    """
    n, m, d = choices.shape
    columns: dict[str, object] = {
        "question_id": pd.Series(list(question_ids), dtype="int64"),
        "robot": [robot_name] * n,
        "task": list(tasks),
    }
    for k, name in enumerate(target_columns(targets.shape[-1])):
        columns[name] = targets[:, k].tolist()
    for k, name in enumerate(start_columns(joint_names)):
        columns[name] = starts[:, k].tolist()
    for j in range(m):
        for k, name in enumerate(choice_columns(joint_names, j)):
            columns[name] = choices[:, j, k].tolist()
    return pd.DataFrame(columns)


def question_tensors(
    questions: pd.DataFrame, joint_names: Sequence[str], m: int, workspace_dim: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The numbers of a questions DataFrame as float64 tensors, in row order.

    Returns:
        targets (n, workspace_dim), starts (n, d), choices (n, m, d).
    """

    def block(names: list[str]) -> torch.Tensor:
        values = torch.tensor(questions[names].to_numpy(dtype="float64"), dtype=torch.float64)
        return values.reshape(len(questions), len(names))

    targets = block(target_columns(workspace_dim))
    starts = block(start_columns(joint_names))
    choices = torch.stack([block(choice_columns(joint_names, j)) for j in range(m)], dim=1)
    return targets, starts, choices
