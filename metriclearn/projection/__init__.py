"""The projection: the M-nearest configuration under a task constraint (the paper's eq. (1)).

    q* = argmin_q ||wrap(q_s - q)||^2_M  s.t.  c(q) = 0,  lower <= q <= upper (limited joints).

`project(robot, M, q_start, constraint, **options)` solves batches of such problems globally
and returns a `Projection` (the winner, its cost and residual, the runner-up). Inside:
`inputs` (validation of the inputs and options), `problem` (the flat batch in the lifted
difference z = q - q_start) and `box` (its bounds); `methods` (the global strategies: `curve` for planar3 position targets,
`planar_curve`; `multistart` elsewhere, with starts from `seeds` and the `reach_table`); `sqp`
(the local active-set SQP, its Newton step in `kkt`), `restoration` (onto c = 0) and `result`
(winner and runner-up). See docs/projection.md.

>>> import torch, metriclearn
>>> arm = metriclearn.robots.load("planar3")
>>> q_start = torch.tensor([0.3, 2.0, 3.5], dtype=torch.float64)
>>> target = torch.tensor([1.0, 0.8], dtype=torch.float64)
>>> result = metriclearn.project(arm, torch.eye(3, dtype=torch.float64), q_start,
...                              metriclearn.constraints.EndEffectorPosition(target))
>>> bool(result.feasible), float((arm.end_effector(result.q) - target).norm()) < 1e-12
(True, True)
"""

from __future__ import annotations

import torch
from tqdm.auto import tqdm

from metriclearn.constraints.base import Constraint
from metriclearn.errors import MetricLearnError
from metriclearn.projection.inputs import batch_shape, check_constraint, check_metric, check_options, check_start
from metriclearn.projection.methods import METHODS, choose_method
from metriclearn.projection.problem import Problem
from metriclearn.projection.result import FEASIBILITY_TOL, Projection, select
from metriclearn.robots import Robot
from metriclearn.threads import torch_threads

__all__ = ["project", "Projection", "METHODS", "DEFAULTS", "FEASIBILITY_TOL"]

#: project()'s options and their defaults (checked by `inputs.check_options`).
DEFAULTS = {
    "method": "auto",  # "curve" (planar3 + EndEffectorPosition), "multistart", or "auto"
    "samples": 32,  # curve: points per arc (four arcs per problem), at least 3
    "keep": 3,  # curve: sampled local minima refined per problem, at least 1
    "n_starts": 24,  # multistart: starts per problem (q_start, reach table, its metric ellipsoid, uniform), at least 1
    "table_starts": 8,  # multistart, position tasks: of those, from the reach table near the target
    "max_iter": 25,  # SQP iterations per start, at least 1
    "tol": 1e-11,  # SQP: stop when the step's largest entry is below this (radians), > 0
    "distinct_tol": 1e-6,  # minima closer than this (max wrapped joint difference) are one, > 0
    "seed": 0,  # random starts are drawn from torch.Generator().manual_seed(seed)
    "chunk_size": 4096,  # problems solved together (memory ~ chunk_size * starts)
    "progress": False,  # a tqdm bar over chunks
    "threads": 1,  # torch intra-op threads during the call (restored after); None: torch's own setting
}


def project(robot: Robot, M: torch.Tensor, q_start: torch.Tensor, constraint: Constraint, **options) -> Projection:
    """The global M-nearest configurations to q_start satisfying `constraint`, batched.

    Args:
        robot: a `metriclearn.robots.Robot`.
        M: (..., d, d) symmetric positive-definite metrics.
        q_start: (..., d) start configurations.
        constraint: a `metriclearn.constraints.Constraint` whose parameters may be batched.
        options: see `DEFAULTS`; a value out of its range raises MetricLearnError naming it.
    Returns:
        A `Projection` with the broadcast batch shape of M, q_start and the constraint.

    The global minimum is the best of several refined local minima: on the planar arm's
    position task, the lowest sampled minima of its analytic solution curve refined along it
    (`planar_curve`); elsewhere q_start and starts in its metric ellipsoid and within the
    limits, refined by a batched active-set SQP (`sqp`). See docs/projection.md.

    A problem that no configuration within the limits solves (a target out of reach, a joint
    value beyond its limits) comes back with feasible=False and the configuration that comes
    closest to the constraint: the least residual |c(q)|_2, then, among configurations as
    close, the least cost. A position target beyond the robot's reach is recognised before any
    search (`methods.beyond_reach`) and costs no more than a reachable one; on the planar arm
    its answer is the arm stretched toward it, exact.

    The solve runs on `threads` torch threads (default 1, see `metriclearn.threads`).
    """
    options = check_options(options, DEFAULTS)
    metric = check_metric(robot, M)
    start = check_start(robot, q_start)
    constraint = check_constraint(robot, constraint)
    shape = batch_shape(metric, start, constraint)
    if shape.numel() == 0:
        raise MetricLearnError(f"the batch shape {tuple(shape)} holds no problems; expected at least one")
    with torch_threads(options["threads"]):
        problem = Problem.build(robot, metric, start, constraint, shape)
        method = METHODS[choose_method(options["method"], problem)]
        generator = torch.Generator().manual_seed(options["seed"])
        size = options["chunk_size"]
        parts = []
        for begin in tqdm(range(0, len(problem), size), disable=not options["progress"], desc="project", unit="chunk"):
            chunk = problem.take(torch.arange(begin, min(begin + size, len(problem)), device=start.device))
            found, present = method(chunk, options, generator)
            parts.append(select(chunk, found, present, options["distinct_tol"]))
        return Projection.cat(parts).reshape(shape)
