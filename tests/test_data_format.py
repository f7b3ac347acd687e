"""The dataset format: writer/loader round trip and one test per kind of bad input.

Each bad-input case edits one cell, line or key of a valid folder and checks that the error
names the file, the line (header = line 1, data row r = line r + 1) and the column or key.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest
import torch
import yaml

from metriclearn import robots
from metriclearn.data import load_dataset, write_dataset
from metriclearn.data.format import TARGET_TOLERANCE, question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.queries import generate
from simulated_datasets import small_dataset


@pytest.fixture(scope="module")
def valid_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("valid") / "ds"
    write_dataset(folder, *small_dataset())
    return folder


def test_round_trip_is_exact(tmp_path):
    questions, responses, metadata = small_dataset()
    written = write_dataset(tmp_path / "ds", questions, responses, metadata)
    loaded = load_dataset(tmp_path / "ds")
    pd.testing.assert_frame_equal(loaded.questions, questions, check_dtype=False)
    pd.testing.assert_frame_equal(loaded.responses, responses, check_dtype=False)
    # float64 values come back bit for bit
    assert (loaded.questions.select_dtypes("float64").to_numpy() == questions.select_dtypes("float64").to_numpy()).all()
    assert loaded.metadata == metadata and written.metadata == metadata
    assert (loaded.robot, loaded.dof, loaded.m, loaded.criteria) == ("planar3", 3, 4, ("naturalness", "closeness"))
    targets, starts, choices = loaded.tensors()
    assert targets.shape == (4, 2) and starts.shape == (4, 3) and choices.shape == (4, 4, 3)


def test_choices_satisfy_the_constraint_but_the_start_need_not(valid_folder):
    data = load_dataset(valid_folder)
    targets, starts, choices = question_tensors(data.questions, data.joint_names, data.m, 2)
    robot = robots.load("planar3")
    assert ((robot.end_effector(choices) - targets[:, None]).norm(dim=-1) <= TARGET_TOLERANCE).all()
    assert ((robot.end_effector(starts) - targets).norm(dim=-1) > 0.1).all()


def test_writer_writes_nothing_for_invalid_data(tmp_path):
    questions, responses, metadata = small_dataset()
    responses.loc[2, "choice"] = 7
    with pytest.raises(MetricLearnError, match=r"responses\.csv, line 4 \(data row 3\), column 'choice'"):
        write_dataset(tmp_path / "bad", questions, responses, metadata)
    assert not (tmp_path / "bad").exists()


def test_writer_refuses_to_overwrite_without_asking(tmp_path, valid_folder):
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    with pytest.raises(MetricLearnError, match="overwrite=True"):
        write_dataset(folder, *small_dataset())
    write_dataset(folder, *small_dataset(), overwrite=True)


# -- bad inputs -------------------------------------------------------------------------------


def edit_table(name: str, change: Callable[[pd.DataFrame], pd.DataFrame]) -> Callable[[Path], None]:
    """An edit that rewrites one CSV through a text DataFrame."""

    def apply(folder: Path) -> None:
        table = pd.read_csv(folder / name, dtype=str, keep_default_na=False)
        change(table).to_csv(folder / name, index=False, lineterminator="\n")

    return apply


def set_cell(name: str, row: int, column: str, value: str) -> Callable[[Path], None]:
    def change(table: pd.DataFrame) -> pd.DataFrame:
        table.loc[row, column] = value
        return table

    return edit_table(name, change)


def edit_lines(name: str, change: Callable[[list[str]], list[str]]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        lines = (folder / name).read_text().splitlines()
        (folder / name).write_text("\n".join(change(lines)) + "\n")

    return apply


def edit_metadata(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        meta = yaml.safe_load((folder / "metadata.yaml").read_text())
        change(meta)
        (folder / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))

    return apply


def shift_choice(row: int, j: int, joint: str, delta: float) -> Callable[[Path], None]:
    def change(table: pd.DataFrame) -> pd.DataFrame:
        column = f"choice{j}_{joint}"
        table.loc[row, column] = repr(float(table.loc[row, column]) + delta)
        return table

    return edit_table("questions.csv", change)


def outside_limit_choice(folder: Path) -> None:
    """Replace choice 1 of question row 1 (a contraction) by a configuration that reaches the target with the
    wrist beyond its limit (from the analytic curve, which reports it as invalid)."""
    robot = robots.load("planar3")
    table = pd.read_csv(folder / "questions.csv", dtype=str, keep_default_na=False)
    target = torch.tensor([float(table.loc[1, "target_x"]), float(table.loc[1, "target_y"])], dtype=torch.float64)
    phi = torch.linspace(-math.pi, math.pi, 7201, dtype=torch.float64)
    q, _ = robot.ik_curve(target, phi)
    reaches = (robot.end_effector(q) - target).norm(dim=-1) < 1e-9
    wrist, elbow = q[..., 2], q[..., 1]
    bad_wrist = ((wrist > robot.upper[2] + 0.05) | (wrist < robot.lower[2] - 0.05)) & (elbow > robot.lower[1]) & (elbow < robot.upper[1])
    config = q[reaches & bad_wrist][0]
    for k, joint in enumerate(robot.joint_names):
        table.loc[1, f"choice1_{joint}"] = repr(config[k].item())
    table.to_csv(folder / "questions.csv", index=False, lineterminator="\n")


BAD_INPUTS = {
    "missing column": (
        edit_table("questions.csv", lambda t: t.drop(columns=["start_elbow"])),
        ["questions.csv, line 1 (header), column 'start_elbow'", "missing column", "dof=3"],
    ),
    "extra column": (
        edit_table("questions.csv", lambda t: t.assign(comment="x")),
        ["questions.csv, line 1 (header), column 'comment'", "unexpected column"],
    ),
    "repeated column": (
        edit_lines("responses.csv", lambda ls: [ls[0] + ",choice"] + [line + ",0" for line in ls[1:]]),
        ["responses.csv, line 1 (header), column 'choice'", "appears twice"],
    ),
    "questions for another robot's dof": (
        edit_table("questions.csv", lambda t: t.drop(columns=[c for c in t.columns if c.endswith("_wrist")])),
        ["questions.csv, line 1 (header), column 'start_wrist'", "missing column", "dof=3"],
    ),
    "wrong dof in metadata": (
        edit_metadata(lambda m: m.update(dof=7)),
        ["metadata.yaml, key 'dof'", "7", "dof 3"],
    ),
    "wrong joint names in metadata": (
        edit_metadata(lambda m: m.update(joint_names=["a", "b", "c"])),
        ["metadata.yaml, key 'joint_names'", "'shoulder'"],
    ),
    "missing metadata key": (
        edit_metadata(lambda m: m.pop("criteria")),
        ["metadata.yaml, key 'criteria'", "missing"],
    ),
    "unknown robot in metadata": (
        edit_metadata(lambda m: m.update(robot="ur5")),
        ["metadata.yaml, key 'robot'", "'ur5'", "planar3"],
    ),
    "simulated without ground truth": (
        edit_metadata(lambda m: m.pop("ground_truth")),
        ["metadata.yaml, key 'ground_truth'"],
    ),
    "NaN": (
        set_cell("questions.csv", 1, "choice2_wrist", "nan"),
        ["questions.csv, line 3 (data row 2), column 'choice2_wrist'", "'nan' is NaN"],
    ),
    "inf": (
        set_cell("questions.csv", 3, "target_y", "-inf"),
        ["questions.csv, line 5 (data row 4), column 'target_y'", "infinite"],
    ),
    "not a number": (
        set_cell("questions.csv", 0, "start_shoulder", "abc"),
        ["questions.csv, line 2 (data row 1), column 'start_shoulder'", "'abc' is not a number"],
    ),
    "empty cell": (
        set_cell("responses.csv", 4, "participant_id", ""),
        ["responses.csv, line 6 (data row 5), column 'participant_id'", "empty cell"],
    ),
    "blank line": (
        edit_lines("responses.csv", lambda ls: ls[:3] + [""] + ls[3:]),
        ["responses.csv, line 4 (data row 3), column 'participant_id'", "empty cell"],
    ),
    "ragged line": (
        edit_lines("responses.csv", lambda ls: ls[:5] + [ls[5] + ",9"] + ls[6:]),
        ["responses.csv", "line 6", "as many fields as the header"],
    ),
    "non-integer choice": (
        set_cell("responses.csv", 6, "choice", "1.5"),
        ["responses.csv, line 8 (data row 7), column 'choice'", "'1.5' is not an integer"],
    ),
    "choice out of range": (
        set_cell("responses.csv", 7, "choice", "4"),
        ["responses.csv, line 9 (data row 8), column 'choice'", "out of range", "0..3"],
    ),
    "unknown criterion": (
        set_cell("responses.csv", 2, "criterion", "beauty"),
        ["responses.csv, line 4 (data row 3), column 'criterion'", "'beauty'", "naturalness"],
    ),
    "unknown question id": (
        set_cell("responses.csv", 9, "question_id", "99"),
        ["responses.csv, line 11 (data row 10), column 'question_id'", "unknown question_id 99"],
    ),
    "same answer twice": (
        edit_lines("responses.csv", lambda ls: ls[:12] + [ls[3]] + ls[12:]),
        ["responses.csv, line 13 (data row 12), column 'criterion'", "a second time", "first on line 4"],
    ),
    "duplicate question id": (
        set_cell("questions.csv", 2, "question_id", "0"),
        ["questions.csv, line 4 (data row 3), column 'question_id'", "already used on line 2"],
    ),
    "wrong robot in a row": (
        set_cell("questions.csv", 1, "robot", "jaco7"),
        ["questions.csv, line 3 (data row 2), column 'robot'", "'jaco7'", "'planar3'"],
    ),
    "unknown task label": (
        set_cell("questions.csv", 0, "task", "reach"),
        ["questions.csv, line 2 (data row 1), column 'task'", "unknown task 'reach'", "contraction"],
    ),
    "task label contradicting the geometry": (
        set_cell("questions.csv", 3, "task", "contraction"),
        ["questions.csv, line 5 (data row 4), column 'task'", "disagrees with the geometry", "'expansion'"],
    ),
    "choice off the target": (
        shift_choice(2, 3, "elbow", 1e-3),
        ["questions.csv, line 4 (data row 3), column 'choice3_shoulder'", "choice 3", "does not satisfy", "1e-06 m"],
    ),
    "choice outside the joint limits": (
        outside_limit_choice,
        ["questions.csv, line 3 (data row 2), column 'choice1_wrist'", "outside the joint limits"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS), ids=list(BAD_INPUTS))
def test_bad_input_is_reported_with_file_line_and_column(case, valid_folder, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    edit, expected = BAD_INPUTS[case]
    edit(folder)
    with pytest.raises(MetricLearnError) as info:
        load_dataset(folder)
    for text in expected:
        assert text in str(info.value), f"{text!r} not in {info.value}"


def test_first_problem_in_reading_order_is_reported(valid_folder, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    set_cell("questions.csv", 2, "start_wrist", "x")(folder)
    set_cell("questions.csv", 1, "choice3_wrist", "y")(folder)
    set_cell("questions.csv", 1, "choice1_elbow", "z")(folder)
    with pytest.raises(MetricLearnError, match=r"line 3 \(data row 2\), column 'choice1_elbow'.*'z'"):
        load_dataset(folder)


def test_missing_file_and_folder_are_named(valid_folder, tmp_path):
    with pytest.raises(MetricLearnError, match="does not exist"):
        load_dataset(tmp_path / "nowhere")
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    (folder / "responses.csv").unlink()
    with pytest.raises(MetricLearnError, match=r"responses\.csv: missing"):
        load_dataset(folder)


def test_robot_options_build_the_robot_the_questions_were_made_for(tmp_path):
    _, responses, metadata = small_dataset()
    questions = generate(robots.load("planar3", link_lengths=(1.2, 0.8, 0.4)), 2, 2, m=4, seed=5, progress=False)
    with pytest.raises(MetricLearnError, match="does not satisfy the question's constraint"):
        write_dataset(tmp_path / "default_arm", questions, responses, metadata)
    data = write_dataset(tmp_path / "long_arm", questions, responses, {**metadata, "robot_options": {"link_lengths": [1.2, 0.8, 0.4]}})
    assert data.metadata["robot_options"] == {"link_lengths": [1.2, 0.8, 0.4]}
    with pytest.raises(MetricLearnError, match=r"metadata.yaml.*robot_options.*link_lengths"):
        write_dataset(tmp_path / "bad", questions, responses, {**metadata, "robot_options": {"link_lengths": [1.0, -1.0, 1.0]}})
