"""Robots: float64 pytorch-kinematics chains behind one `Robot` API, by name.

>>> from metriclearn import robots
>>> robots.load("jaco7").dof
7
"""

from __future__ import annotations

from collections.abc import Callable

from metriclearn.errors import MetricLearnError
from metriclearn.robots.jaco7 import jaco7
from metriclearn.robots.planar3 import PlanarArm, planar3
from metriclearn.robots.robot import Robot, wrap_angle

__all__ = ["ROBOTS", "load", "Robot", "PlanarArm", "planar3", "jaco7", "wrap_angle"]

ROBOTS: dict[str, Callable[..., Robot]] = {"planar3": planar3, "jaco7": jaco7}


def load(name: str, **options) -> Robot:
    """The robot registered under `name`; options go to its factory (planar3: link_lengths)."""
    if name not in ROBOTS:
        raise MetricLearnError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}")
    try:
        return ROBOTS[name](**options)
    except TypeError as exc:
        raise MetricLearnError(f"robot {name!r}: bad options {options!r} ({exc})") from None
