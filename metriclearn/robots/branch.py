"""The elbow branch: which side of pi (the straight elbow) a configuration's elbow is on.

The paper's question filters keep every choice's elbow on the start's side ("no flip"), and
`project(..., keep_branch=True)` keeps the goal there: one rule for both. The elbow is
planar3's `elbow` and jaco7's `joint_4` (`ELBOWS`). A configuration is on the start's branch
when (q[elbow] < pi) == (q_start[elbow] < pi); as bounds of the elbow (`branch_bounds`) that is
[lower limit, pi - BRANCH_GAP] for a start below pi and [pi, upper limit] otherwise.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("planar3")
>>> start = torch.tensor([0.0, 2.0, 3.0], dtype=torch.float64)
>>> bool(same_branch(arm, start, torch.tensor([1.0, 3.5, 3.0], dtype=torch.float64)))
False
"""

from __future__ import annotations

import math

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["ELBOWS", "BRANCH_GAP", "elbow_index", "same_branch", "branch_bounds"]

#: The elbow joint of each robot whose branch the filters and `keep_branch` keep.
ELBOWS = {"planar3": "elbow", "jaco7": "joint_4"}
#: How far below pi the upper bound of a below-pi branch lies (pi itself is the other side).
BRANCH_GAP = 1e-9


def elbow_index(robot) -> int:
    """The index of the robot's elbow joint (`ELBOWS`)."""
    if robot.name not in ELBOWS:
        raise MetricLearnError(f"robot {robot.name!r} has no elbow branch defined; expected one of {sorted(ELBOWS)}")
    return robot.joint_names.index(ELBOWS[robot.name])


def same_branch(robot, q_start: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Whether configurations q (..., d) have the elbow on q_start's (..., d) side of pi: bool (...)."""
    e = elbow_index(robot)
    return (q[..., e] < math.pi) == (q_start[..., e] < math.pi)


def branch_bounds(robot, q_start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The joint bounds (N, d) each that keep the elbow on each start's (N, d) branch (others: the limits)."""
    e = elbow_index(robot)
    lower = robot.lower.to(q_start.device).expand_as(q_start).clone()
    upper = robot.upper.to(q_start.device).expand_as(q_start).clone()
    below = q_start[:, e] < math.pi
    upper[:, e] = torch.where(below, math.pi - BRANCH_GAP, upper[:, e])
    lower[:, e] = torch.where(below, lower[:, e], math.pi)
    return lower, upper
