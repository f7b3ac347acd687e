"""Robots and their kinematics: the one kinematics layer of metriclearn.

`load(name)` returns a `Robot` from the registry `ROBOTS` (`planar3`, the paper's planar arm,
a `PlanarArm`; `jaco7`, the Kinova Jaco2). A robot is defined by its joint table (`joints`),
from which come:

- `Robot.chain`, the float64 pytorch-kinematics `SerialChain` (`chain`): the reference
  kinematics of `end_effector`, `points` and `jacobian`;
- `Robot.kinematics`, the closed-form batched evaluator to second order (`kinematics`) that the
  constraints and the projection use, checked against the chain;
- `Robot.urdf`, the URDF text (`urdf_writer`; the files under `urdf/`).

Solvers of the robot's geometry live here too: the damped least-squares solver
(`least_squares`) behind `Robot.inverse_kinematics` and the projection's restoration,
planar3's analytic solution curve (`PlanarArm.ik_curve`, `PlanarArm.hand_angle_arcs`), the
jaco7 closed-form subchain IK (`subchain_ik`) and capsule self-collision (`collision`). jaco7's
links carry Kinova's meshes (`link_meshes`, vendored by `kinova_files`; the gripper state
`load("jaco7", fingers="closed" | "open" | "none")`), and `mesh_clearance` is the exact check of
them against a scene with FCL. What is
built per robot is cached by the robot's definition (`Robot.key`, `cache.RobotCache`).

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("jaco7")
>>> q = torch.tensor([0.0, 3.14159265358979, 0.0, 3.14159265358979, 0.0, 3.14159265358979, 0.0], dtype=torch.float64)
>>> arm.end_effector(q).round(decimals=4), arm.kinematics(q).position.round(decimals=4)
(tensor([ 0.0000, -0.0098,  1.2603], dtype=torch.float64), tensor([ 0.0000, -0.0098,  1.2603], dtype=torch.float64))
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from metriclearn.errors import MetricLearnError
from metriclearn.robots.jaco7 import jaco7
from metriclearn.robots.planar3 import PlanarArm, planar3
from metriclearn.robots.robot import Robot, wrap_angle

__all__ = ["ROBOTS", "load", "Robot", "PlanarArm", "planar3", "jaco7", "wrap_angle"]

ROBOTS: dict[str, Callable[..., Robot]] = {"planar3": planar3, "jaco7": jaco7}


def load(name: str, **options) -> Robot:
    """The robot registered under `name`; options go to its factory (planar3: link_lengths, shoulder_limits; jaco7:
    fingers); an option the factory does not take is a MetricLearnError naming it and the factory's options."""
    if name not in ROBOTS:
        raise MetricLearnError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}")
    known = list(inspect.signature(ROBOTS[name]).parameters)
    unknown = [option for option in options if option not in known]
    if unknown:
        raise MetricLearnError(
            f"{unknown[0]}={options[unknown[0]]!r}: robot {name!r} has no option {unknown[0]!r}; expected "
            f"{'one of ' + ', '.join(known) if known else 'none'}"
        )
    try:
        return ROBOTS[name](**options)
    except TypeError as exc:
        raise MetricLearnError(f"robot {name!r}: bad options {options!r} ({exc})") from None
