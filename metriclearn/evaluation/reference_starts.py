"""The starts at which a start-dependent metric M(q_s) is reported and drawn: a few, labelled, per robot.

A constant metric is one matrix; a conditional one (`metriclearn.model.metrics.Conditional`) is a
matrix per start, so its bootstrap intervals and its tile figures show it at three starts that
differ in one joint (`SPANNED`): for jaco7 the shoulder yaw joint_3 (at 0, pi/2 and pi, the
centres of the three regions of `metriclearn.analysis.start_dependence`, the paper's Fig.
"constantproblems"), for planar3 the elbow. Where the metric reads other joints only (its
``joints`` option), the first joint it reads is spanned instead. A continuous joint takes 0,
pi/2 and pi, a limited one a quarter, half and three quarters of its range; the other joints
sit at a reference start (`reference_start`): 0 for a continuous joint, mid-range for a limited one.

>>> from metriclearn import robots
>>> list(reference_starts(robots.load("jaco7")))
['joint_3=0', 'joint_3=1.571', 'joint_3=3.142']
>>> list(reference_starts(robots.load("planar3"), reads=[0]))
['shoulder=0', 'shoulder=1.571', 'shoulder=3.142']
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from metriclearn.robots import Robot

__all__ = ["SPANNED", "reference_start", "reference_starts"]

#: Per robot: the joint the reported starts differ in (another robot: its first joint).
SPANNED: dict[str, int] = {"jaco7": 2, "planar3": 1}


def reference_start(robot: Robot) -> torch.Tensor:
    """The start the reported starts vary from: (d,) float64, 0 for a continuous joint, mid-range for a limited one."""
    middle = (robot.lower + robot.upper) / 2
    return torch.where(robot.continuous, torch.zeros_like(middle), middle).to(torch.float64)


def reference_starts(robot: Robot, reads: Sequence[int] | None = None) -> dict[str, torch.Tensor]:
    """The reported starts (d,) by label, ``joint_3=1.571`` (the spanned joint's value in radians, 4 digits);
    `reads`: the joints the metric depends on (None: all)."""
    joint = SPANNED.get(robot.name, 0)
    if reads is not None and joint not in reads:
        joint = list(reads)[0]
    if bool(robot.continuous[joint]):
        values = (0.0, math.pi / 2, math.pi)
    else:
        low, high = float(robot.lower[joint]), float(robot.upper[joint])
        values = tuple(low + share * (high - low) for share in (0.25, 0.5, 0.75))
    starts = {}
    for value in values:
        start = reference_start(robot)
        start[joint] = value
        starts[f"{robot.joint_names[joint]}={value:.4g}"] = start
    return starts
