"""The dataset format: writer/loader round trip and one test per kind of bad input.

Each bad-input case edits one cell, line or key of a valid folder and checks that the error
names the file, the line (header = line 1, data row r = line r + 1) and the column or key.
"""

from __future__ import annotations

import codecs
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
from metriclearn.questions.generator import generate

from simulated_datasets import small_dataset

JACO7_SIM = Path(__file__).resolve().parents[1] / "datasets" / "jaco7_sim"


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


def groups(**cells: list) -> dict:
    """A ground_truth.euclidean_minded record of the small dataset: nobody, apart from the given cells
    (criterion_task=[ids])."""
    record = {c: {"contraction": [], "expansion": []} for c in ("naturalness", "closeness")}
    for cell, ids in cells.items():
        criterion, task = cell.split("_")
        record[criterion][task] = ids
    return record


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
    bad_wrist = (
        ((wrist > robot.upper[2] + 0.05) | (wrist < robot.lower[2] - 0.05))
        & (elbow > robot.lower[1])
        & (elbow < robot.upper[1])
    )
    config = q[reaches & bad_wrist][0]
    for k, joint in enumerate(robot.joint_names):
        table.loc[1, f"choice1_{joint}"] = repr(config[k].item())
    table.to_csv(folder / "questions.csv", index=False, lineterminator="\n")


def latin1_participant(folder: Path) -> None:
    """Data row 3 of responses.csv names participant 'José' in latin-1, as a spreadsheet export writes it."""
    lines = (folder / "responses.csv").read_bytes().split(b"\n")
    lines[3] = b",".join([b"Jos\xe9", *lines[3].split(b",")[1:]])
    (folder / "responses.csv").write_bytes(b"\n".join(lines))


def start_outside_limit(folder: Path) -> None:
    """Data row 2's start gets the wrist 0.01 rad beyond its upper limit; its task label follows the new start, so
    that the limit is the row's only problem."""
    robot = robots.load("planar3")
    table = pd.read_csv(folder / "questions.csv", dtype=str, keep_default_na=False)
    table.loc[1, "start_wrist"] = repr(float(robot.upper[2]) + 0.01)
    start = torch.tensor([[float(table.loc[1, f"start_{joint}"]) for joint in robot.joint_names]], dtype=torch.float64)
    target = torch.tensor([[float(table.loc[1, "target_x"]), float(table.loc[1, "target_y"])]], dtype=torch.float64)
    table.loc[1, "task"] = robot.task(start, target)[0]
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
    "full-width digit choice": (
        set_cell("responses.csv", 6, "choice", "\uff12"),
        ["responses.csv, line 8 (data row 7), column 'choice'", "'\uff12' is not an integer written in ASCII digits"],
    ),
    "plus-signed choice": (
        set_cell("responses.csv", 6, "choice", "+2"),
        ["responses.csv, line 8 (data row 7), column 'choice'", "'+2' is not an integer written in ASCII digits"],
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
    "not UTF-8 (a latin-1 export)": (
        latin1_participant,
        ["responses.csv, line 4 (data row 3), byte 4 of the line", "byte 0xe9 after 'Jos'", "save it as UTF-8"],
    ),
    "question_id beyond int64": (
        set_cell("questions.csv", 1, "question_id", str(2**63)),
        ["questions.csv, line 3 (data row 2), column 'question_id'", "outside the 64-bit integer range"],
    ),
    "choice of 5000 digits": (
        set_cell("responses.csv", 0, "choice", "9" * 5000),
        ["responses.csv, line 2 (data row 1), column 'choice'", "outside the 64-bit integer range"],
    ),
    "m = 3e6": (
        edit_metadata(lambda m: m.update(m=3_000_000)),
        ["questions.csv, line 1 (header)", "j = 0..3, 4 choices per question", "m is 3000000"],
    ),
    "m = 1e30": (
        edit_metadata(lambda m: m.update(m=10**30)),
        ["questions.csv, line 1 (header)", "4 choices per question", f"m is {10**30}"],
    ),
    "m below the choices": (
        edit_metadata(lambda m: m.update(m=3)),
        ["questions.csv, line 1 (header)", "4 choices per question", "m is 3"],
    ),
    "dof as text": (
        edit_metadata(lambda m: m.update(dof="3")),
        ["metadata.yaml, key 'dof'", "must be an integer, not text ('3')"],
    ),
    "dof as a decimal number": (
        edit_metadata(lambda m: m.update(dof=3.0)),
        ["metadata.yaml, key 'dof'", "must be an integer, not a decimal number (3.0)"],
    ),
    "m as text": (
        edit_metadata(lambda m: m.update(m="4")),
        ["metadata.yaml, key 'm'", "must be an integer", "not text ('4')"],
    ),
    "robot as a list": (
        edit_metadata(lambda m: m.update(robot=["planar3"])),
        ["metadata.yaml, key 'robot'", "not a list (['planar3'])"],
    ),
    "joint names as text": (
        edit_metadata(lambda m: m.update(joint_names="shoulder, elbow, wrist")),
        ["metadata.yaml, key 'joint_names'", "not text ('shoulder, elbow, wrist')"],
    ),
    "criteria as text": (
        edit_metadata(lambda m: m.update(criteria="naturalness")),
        ["metadata.yaml, key 'criteria'", "not text ('naturalness')"],
    ),
    "simulated as text": (
        edit_metadata(lambda m: m.update(simulated="true")),
        ["metadata.yaml, key 'simulated'", "must be true or false, not text ('true')"],
    ),
    "seed as text": (
        edit_metadata(lambda m: m["created"].update(seed="5")),
        ["metadata.yaml, key 'created.seed'", "must be an integer or null, not text ('5')"],
    ),
    "robot options as a list": (
        edit_metadata(lambda m: m.update(robot_options=[1.0, 0.9, 0.5])),
        ["metadata.yaml, key 'robot_options'", "must be a mapping", "not a list"],
    ),
    "a robot option the robot lacks": (
        edit_metadata(lambda m: m.update(robot_options={"link_count": 3})),
        [
            "metadata.yaml, key 'robot_options'",
            "link_count=3: robot 'planar3' has no option 'link_count'; expected one of link_lengths, shoulder_limits",
        ],
    ),
    "group record as a list": (
        edit_metadata(lambda m: m["ground_truth"].update(euclidean_minded=["p01"])),
        [
            "metadata.yaml, key 'ground_truth.euclidean_minded'",
            "criterion -> task -> list",
            "['naturalness', 'closeness']",
        ],
    ),
    "group record without a task": (
        edit_metadata(
            lambda m: m["ground_truth"].update(
                euclidean_minded={"naturalness": {"contraction": [], "expansion": []}, "closeness": {"contraction": []}}
            )
        ),
        [
            "metadata.yaml, key 'ground_truth.euclidean_minded.closeness'",
            "at least those of questions.csv ['contraction', 'expansion']",
        ],
    ),
    "group record of an unknown task": (
        edit_metadata(
            lambda m: m["ground_truth"].update(
                euclidean_minded=groups() | {"closeness": {"contraction": [], "expansion": [], "sideways": ["p01"]}}
            )
        ),
        [
            "metadata.yaml, key 'ground_truth.euclidean_minded.closeness'",
            "with tasks among ['contraction', 'expansion'] and at least those of questions.csv",
        ],
    ),
    "group record naming a participant twice": (
        edit_metadata(lambda m: m["ground_truth"].update(euclidean_minded=groups(naturalness_contraction=["p01"] * 2))),
        ["metadata.yaml, key 'ground_truth.euclidean_minded.naturalness.contraction'", "'p01' is listed twice"],
    ),
    "group record of numbers": (
        edit_metadata(lambda m: m["ground_truth"].update(euclidean_minded=groups(naturalness_expansion=[1, 2]))),
        ["key 'ground_truth.euclidean_minded.naturalness.expansion'", "[1, 2]; expected a list of participant ids"],
    ),
    "start outside the joint limits": (
        start_outside_limit,
        [
            "questions.csv, line 3 (data row 2), column 'start_wrist'",
            "the start has wrist = ",
            "outside the joint limits [1.0472, 5.23599] of the limited joint 'wrist'",
        ],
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


#: Inputs that make long messages unless every quoted value and list is bounded: (edit, base folder; None: the
#: small planar3 dataset).
LONG_INPUTS: dict[str, tuple[Callable[[Path], None], Path | None]] = {
    "a 100 kB cell": (set_cell("questions.csv", 0, "start_shoulder", "x" * 100_000), None),
    "a 100 kB column name": (edit_table("questions.csv", lambda t: t.assign(**{"c" * 100_000: "1"})), None),
    "a 100 kB criterion": (set_cell("responses.csv", 0, "criterion", "z" * 100_000), None),
    "5000 criteria, one twice": (
        edit_metadata(lambda m: m.update(criteria=[f"c{i}" for i in range(5000)] + ["c0"])),
        None,
    ),
    "jaco7's 41 columns, one missing": (
        edit_table("questions.csv", lambda t: t.drop(columns=["choice3_joint_7"])),
        JACO7_SIM,
    ),
}


@pytest.mark.parametrize("case", [*BAD_INPUTS, *LONG_INPUTS])
def test_every_data_error_message_is_under_1_kb(case, valid_folder, tmp_path):
    edit, base = (BAD_INPUTS[case][0], None) if case in BAD_INPUTS else LONG_INPUTS[case]
    folder = tmp_path / "ds"
    shutil.copytree(base or valid_folder, folder)
    edit(folder)
    with pytest.raises(MetricLearnError) as info:
        load_dataset(folder)
    message = str(info.value)
    assert len(message.encode()) < 1024 and "\n" not in message, message[:2000]
    assert str(folder) in message  # the file is named


def test_a_byte_order_mark_is_accepted_and_latin1_metadata_is_located(valid_folder, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    for name in ("questions.csv", "responses.csv", "metadata.yaml"):  # as Excel's "CSV UTF-8" writes them
        (folder / name).write_bytes(codecs.BOM_UTF8 + (folder / name).read_bytes())
    assert list(load_dataset(folder).questions.columns) == list(load_dataset(valid_folder).questions.columns)
    lines = (folder / "metadata.yaml").read_bytes().split(b"\n")
    row = next(i for i, line in enumerate(lines) if b"command: pytest" in line)
    lines[row] = lines[row].replace(b"pytest", b"pyt\xe9st")
    (folder / "metadata.yaml").write_bytes(b"\n".join(lines))
    column = lines[row].index(b"\xe9") + 1
    offset = sum(len(line) + 1 for line in lines[:row]) + column - 1
    with pytest.raises(
        MetricLearnError,
        match=rf"metadata\.yaml, line {row + 1}, byte {column} of the line "
        rf"\(byte {offset} of the file\): byte 0xe9 after '.*pyt' is not UTF-8",
    ):
        load_dataset(folder)


def test_the_64_bit_bounds_are_ids_and_a_continuous_start_may_be_any_angle(valid_folder, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(valid_folder, folder)
    low, high = str(-(2**63)), str(2**63 - 1)
    set_cell("questions.csv", 0, "question_id", low)(folder)
    set_cell("questions.csv", 1, "question_id", high)(folder)
    set_cell("questions.csv", 0, "start_shoulder", "100.0")(folder)  # the shoulder is continuous
    edit_table("responses.csv", lambda t: t.assign(question_id=t.question_id.replace({"0": low, "1": high})))(folder)
    data = load_dataset(folder)
    assert data.questions["question_id"].tolist() == [-(2**63), 2**63 - 1, 2, 3]
    assert data.questions["start_shoulder"][0] == 100.0
    assert set(data.responses["question_id"]) == {-(2**63), 2**63 - 1, 2, 3}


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
    data = write_dataset(
        tmp_path / "long_arm", questions, responses, {**metadata, "robot_options": {"link_lengths": [1.2, 0.8, 0.4]}}
    )
    assert data.metadata["robot_options"] == {"link_lengths": [1.2, 0.8, 0.4]}
    with pytest.raises(MetricLearnError, match=r"metadata.yaml.*robot_options.*link_lengths"):
        write_dataset(
            tmp_path / "bad", questions, responses, {**metadata, "robot_options": {"link_lengths": [1.0, -1.0, 1.0]}}
        )
