"""The starts at which a start-dependent metric M(q_s) is reported and drawn: a few, labelled, per robot.

A constant metric is one matrix; a conditional one (`metriclearn.model.metrics.Conditional`) is a
matrix per start, so its bootstrap intervals and its tile figures show it at a few starts that
differ in the joint it is expected to depend on most (`SPANNED`): for jaco7 the shoulder yaw
joint_3 at 0, pi/2 and pi (the centres of the three regions of
`metriclearn.analysis.start_dependence`, the paper's Fig. "constantproblems"), for planar3 the
elbow at a quarter, half and three quarters of its range. The other joints sit at a reference
start (`reference_start`): 0 for a continuous joint, the middle of a limited joint's range.

>>> from metriclearn import robots
>>> list(reference_starts(robots.load("jaco7")))
['joint_3=0', 'joint_3=1.571', 'joint_3=3.142']
"""

from __future__ import annotations

import math

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.robots import Robot

__all__ = ["SPANNED", "reference_start", "reference_starts"]

#: Per robot: the spanned joint's index and its values at the reported starts (None: its range's quartiles).
SPANNED: dict[str, tuple[int, tuple[float, ...] | None]] = {
    "jaco7": (2, (0.0, math.pi / 2, math.pi)),
    "planar3": (1, None),
}


def reference_start(robot: Robot) -> torch.Tensor:
    """The start the reported starts vary from: (d,) float64, 0 for a continuous joint, mid-range for a limited one."""
    middle = (robot.lower + robot.upper) / 2
    return torch.where(robot.continuous, torch.zeros_like(middle), middle).to(torch.float64)


def reference_starts(robot: Robot) -> dict[str, torch.Tensor]:
    """The reported starts (d,) by label: ``joint_3=1.571`` (the spanned joint's value in radians, 4 digits)."""
    if robot.name not in SPANNED:
        raise MetricLearnError(
            f"no reference starts for robot {robot.name!r} (a conditional metric is reported at them); "
            f"expected one of {sorted(SPANNED)}"
        )
    joint, values = SPANNED[robot.name]
    if values is None:
        low, high = float(robot.lower[joint]), float(robot.upper[joint])
        values = tuple(low + share * (high - low) for share in (0.25, 0.5, 0.75))
    starts = {}
    for value in values:
        start = reference_start(robot)
        start[joint] = value
        starts[f"{robot.joint_names[joint]}={value:.4g}"] = start
    return starts
