"""Validation of a dataset's metadata.yaml: every key's type before its value, each problem naming the key.

In order: the mapping and its keys, the robot (its name, options and scene), the study's shape
(dof, joint names, m, criteria), how it was made (`created`) and whether it is simulated (a
simulated dataset records its ground truth, a human one has none).
"""

from __future__ import annotations

import datetime
from collections.abc import Mapping
from typing import NoReturn

from metriclearn import robots
from metriclearn.data import format as fmt
from metriclearn.data.quoting import shown
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Scene

__all__ = ["validate_metadata"]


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
