"""What a metric does to the robot's choices, per problem: displacement, distances, branch, ill-conditioning, collapse.

Every joint difference is wrapped for the continuous joints (`metriclearn.model.choice_model.wrapped_difference`);
"distance" between two configurations, where a tolerance applies, is the largest wrapped joint
difference (radians), as the projection's `distinct_tol` measures it.

>>> import math, torch
>>> from metriclearn import robots
>>> arm = robots.load("planar3")
>>> start = torch.tensor([[3.0, 3.0, 3.0]], dtype=torch.float64)
>>> goal = torch.tensor([[-3.0, 3.5, 3.0]], dtype=torch.float64)
>>> displacement(arm, start, goal).round(decimals=4)         # the shoulder wraps: 6 rad is 0.2832
tensor([[0.2832, 0.5000, 0.0000]], dtype=torch.float64)
>>> branch_changed(arm, start, goal).tolist()                 # elbow 3.0 < pi, 3.5 > pi
[True]
"""

from __future__ import annotations

import torch

from metriclearn.model.choice_model import wrapped_difference
from metriclearn.projection import Projection
from metriclearn.robots import Robot
from metriclearn.robots.branch import same_branch

__all__ = [
    "displacement",
    "joint_distance",
    "largest_joint_difference",
    "workspace_distance",
    "branch_changed",
    "near_tie",
    "jumped",
    "distinct_count",
]


def displacement(robot: Robot, starts: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """|wrap(q - start)| per joint: (..., d) radians."""
    return wrapped_difference(q, starts, robot.continuous).abs()


def joint_distance(robot: Robot, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """||wrap(a - b)||_2: (...,) radians."""
    return wrapped_difference(a, b, robot.continuous).norm(dim=-1)


def largest_joint_difference(robot: Robot, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """max_j |wrap(a - b)_j|: (...,) radians."""
    return wrapped_difference(a, b, robot.continuous).abs().amax(-1)


def workspace_distance(robot: Robot, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The mean distance between corresponding link points (`robot.points`, the fixed base left out): (...,) metres."""
    return (robot.points(a)[..., 1:, :] - robot.points(b)[..., 1:, :]).norm(dim=-1).mean(-1)


def branch_changed(robot: Robot, starts: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Whether the elbow crossed pi from the start (the question filters' rule, `robots.branch`): bool (...)."""
    return ~same_branch(robot, starts, q)


def near_tie(result: Projection, tolerance: float) -> torch.Tensor:
    """Ill-conditioned problems: a distinct runner-up minimum within `tolerance` of the best cost, relative: bool (...)."""
    return result.has_runner_up & (result.runner_up_cost - result.cost <= tolerance * result.cost)


def jumped(robot: Robot, q: torch.Tensor, q_perturbed: torch.Tensor, threshold: float) -> torch.Tensor:
    """Whether the solution moved by more than `threshold` (largest wrapped joint difference) when the start was perturbed."""
    return largest_joint_difference(robot, q, q_perturbed) > threshold


def distinct_count(robot: Robot, q: torch.Tensor, tolerance: float) -> int:
    """Distinct solutions among q (S, d): greedily, in order, a solution farther than `tolerance`
    (largest wrapped joint difference) from every earlier distinct one is a new one."""
    close = largest_joint_difference(robot, q[:, None, :], q[None, :, :]) <= tolerance
    representatives: list[int] = []
    for i in range(q.shape[0]):
        if not close[i, representatives].any():
            representatives.append(i)
    return len(representatives)
