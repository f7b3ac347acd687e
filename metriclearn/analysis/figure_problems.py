"""The problems the paper's figures show: Euclidean and a metric's solutions compared, one problem picked by rule.

The paper shows hand-picked examples. The figures here pick by a stated rule instead:
`compare_solutions` projects every start onto its constraint with the paper's Euclidean
I/sqrt(d) and with a metric M (`metriclearn.project`, one batched call; `compare_metrics` with
several metrics in one call), and `pick` takes the
problem at a quantile of the distance between the two solutions (the largest wrapped joint
difference, radians) among the problems where both are feasible: the median shows a typical
problem, a high quantile one where the metric's effect is plain without being the extreme case.

`visual_metric` is the metric of how far the arm's link points move, at a configuration:
J^T J summed over the points (J_k the Jacobian of point k, so dq^T M dq is the points' squared
displacement to first order), with a small ridge for the joints that move no point, scaled to
unit Frobenius norm. It is the cover figure's "visually similar" metric.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.constraints import EndEffectorPosition
>>> arm = robots.load("planar3")
>>> starts = torch.tensor([[0.3, 2.0, 3.5], [1.0, 2.5, 3.0]], dtype=torch.float64)
>>> targets = torch.tensor([[0.6, 0.9], [0.5, 1.0]], dtype=torch.float64)
>>> pair = compare_solutions(arm, torch.eye(3, dtype=torch.float64), starts, EndEffectorPosition(targets))
>>> [round(d, 6) for d in pair.distance.tolist()]
[0.0, 0.0]
>>> scaled = torch.stack([2 * torch.eye(3), torch.diag(torch.tensor([10.0, 1.0, 1.0]))]).double()
>>> [bool(p.distance.max() < 1e-6) for p in compare_metrics(arm, scaled, starts, EndEffectorPosition(targets))]
[True, False]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from metriclearn.constraints.constraint import Constraint
from metriclearn.errors import MetricLearnError
from metriclearn.projection import Projection, project
from metriclearn.robots import Robot

__all__ = ["SolutionPair", "compare_metrics", "compare_solutions", "pick", "visual_metric"]


@dataclass(frozen=True)
class SolutionPair:
    """n problems: starts, the Euclidean and the metric's solutions (n, d), the largest wrapped joint difference
    between them (n,), and whether both are feasible (n,)."""

    starts: torch.Tensor
    euclidean: torch.Tensor
    metric: torch.Tensor
    distance: torch.Tensor
    feasible: torch.Tensor


def compare_solutions(
    robot: Robot, M: torch.Tensor, starts: torch.Tensor, constraint: Constraint, **options
) -> SolutionPair:
    """The Euclidean and M's solutions of the problems (starts (n, d), a constraint batched over n, M (d, d) or one
    per problem (n, d, d)); `options` go to `project` (e.g. collision_free=True, scene=...)."""
    n = len(starts)
    metrics = torch.stack(
        [_euclidean(robot).expand(n, -1, -1), torch.as_tensor(M, dtype=torch.float64).expand(n, -1, -1)]
    )
    solved = project(robot, metrics, starts.expand(2, -1, -1), constraint, **options)
    return _pair(robot, starts, solved, 1)


def compare_metrics(
    robot: Robot, metrics: torch.Tensor, starts: torch.Tensor, constraint: Constraint, **options
) -> list[SolutionPair]:
    """`compare_solutions` of the same problems for each of k metrics (k, d, d), in one batched `project` that solves
    the Euclidean problems once: k pairs sharing their Euclidean solutions."""
    stacked = torch.cat([_euclidean(robot)[None], torch.as_tensor(metrics, dtype=torch.float64)])[:, None]
    solved = project(robot, stacked, starts, constraint, **options)  # (1 + k, n): Euclidean first
    return [_pair(robot, starts, solved, k) for k in range(1, len(stacked))]


def _euclidean(robot: Robot) -> torch.Tensor:
    return torch.eye(robot.dof, dtype=torch.float64) / math.sqrt(robot.dof)


def _pair(robot: Robot, starts: torch.Tensor, solved: Projection, k: int) -> SolutionPair:
    """The pair of the Euclidean solutions (solved's first row) and those of its row k."""
    distance = robot.wrap(solved.q[0] - solved.q[k]).abs().amax(-1)
    return SolutionPair(starts, solved.q[0], solved.q[k], distance, solved.feasible[0] & solved.feasible[k])


def pick(pair: SolutionPair, quantile: float) -> int:
    """The index of the problem at `quantile` (in [0, 1]) of `pair.distance` among the feasible problems."""
    if not 0.0 <= quantile <= 1.0:
        raise MetricLearnError(f"pick: quantile {quantile!r}; expected a number in [0, 1]")
    feasible = pair.feasible.nonzero().flatten()
    if len(feasible) == 0:
        raise MetricLearnError(f"pick: none of the {len(pair.distance)} problems has both solutions feasible")
    order = feasible[pair.distance[feasible].argsort(stable=True)]
    return int(order[round(quantile * (len(order) - 1))])


def visual_metric(robot: Robot, q: torch.Tensor, ridge: float = 1e-3) -> torch.Tensor:
    """sum_k J_k(q)^T J_k(q) + ridge * trace / d * I over the link points at q (d,), unit Frobenius norm: (d, d)."""
    q = torch.as_tensor(q, dtype=torch.float64)
    jacobian = torch.autograd.functional.jacobian(robot.points, q)  # (P, w, d)
    pullback = torch.einsum("pwi,pwj->ij", jacobian, jacobian)
    metric = pullback + ridge * pullback.trace() / robot.dof * torch.eye(robot.dof, dtype=torch.float64)
    return metric / torch.linalg.matrix_norm(metric)
