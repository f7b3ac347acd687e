"""The projection: the M-nearest configuration under a task constraint (the paper's eq. (1)).

    q* = argmin_q ||wrap(q_s - q)||^2_M  s.t.  c(q) = 0,  lower <= q <= upper (limited joints).

`project(robot, M, q_start, constraint, **options)` solves batches of such problems globally
and returns a `Projection` (the winner, its cost and residual, the runner-up). Inside:
`options` (`ProjectOptions`, checked), `inputs` (validation of the inputs), `problem` (the flat batch in the lifted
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

import dataclasses
from collections.abc import Sequence

import torch
from tqdm.auto import tqdm

from metriclearn.constraints.clearance import Clearance
from metriclearn.constraints.constraint import Constraint
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import robot_scene
from metriclearn.model.metrics import Metric
from metriclearn.projection.inputs import batch_shape, check_constraint, check_metric, check_start
from metriclearn.projection.methods import METHODS, choose_method
from metriclearn.projection.options import ProjectOptions
from metriclearn.projection.problem import Problem
from metriclearn.projection.result import FEASIBILITY_TOL, STATUS, Projection, Status, select
from metriclearn.projection.threads import torch_threads
from metriclearn.robots import Robot
from metriclearn.robots.mesh_clearance import mesh_clearance

__all__ = ["project", "Projection", "ProjectOptions", "METHODS", "FEASIBILITY_TOL", "STATUS", "Status", "goal_set"]


def project(
    robot: Robot,
    M: torch.Tensor | Metric,
    q_start: torch.Tensor,
    constraint: Constraint | Sequence[Constraint],
    **options,
) -> Projection:
    """The global M-nearest configurations to q_start satisfying `constraint`, batched.

    Args:
        robot: a `metriclearn.robots.Robot`.
        M: (..., d, d) symmetric positive-definite metrics, or a `metriclearn.model.metrics.Metric` module (e.g.
            `metriclearn.load_metric`'s): a conditional metric gives each problem the M at its start,
            `M.matrix(q_start)` (..., d, d); a constant one its `matrix()`.
        q_start: (..., d) start configurations.
        constraint: a `metriclearn.constraints.Constraint` whose parameters may be batched, or
            a goal set: a sequence of such constraints (alternative tasks, e.g. grasp points),
            of which each problem takes the one whose goal is M-nearest (`Projection.goal`).
        options: the fields of `ProjectOptions` (its defaults where not given); a value out of
            its range, or a name that is no option, raises MetricLearnError naming it.
    Returns:
        A `Projection` with the broadcast batch shape of M, q_start and the constraint(s).

    Collision constraints (`collision_free`, `obstacles`, `scene`) and `keep_branch` are
    constraints of the optimisation: the same multistart search, each minimum that collides
    refined again with its clearances as inequality constraints (`projection.contacts`); the
    branch is a bound of the elbow. A problem without a collision-free goal comes back with
    feasible=False and `Projection.reasons` saying so, never a colliding goal marked feasible;
    `clearance` reports each goal's distance to the nearest collision.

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

    The solve runs on `threads` torch threads (default 1, see `metriclearn.projection.threads`).
    """
    options = ProjectOptions.of(options)
    start = check_start(robot, q_start)
    metric = check_metric(robot, M, start)
    clearance = options.clearance(robot)
    if isinstance(constraint, (list, tuple)):
        result = goal_set(robot, metric, start, [check_constraint(robot, c) for c in constraint], clearance, options)
    else:
        result = _project(robot, metric, start, check_constraint(robot, constraint), clearance, options)
    return _verified(robot, result, options)


def _verified(robot: Robot, result: Projection, options: ProjectOptions) -> Projection:
    """The answers with their exact mesh clearance where options.verify asks for it."""
    if options.verify is None:
        return result
    scene = options.constrained_scene(robot) or robot_scene(robot)
    try:
        checked = mesh_clearance(robot, result.q, scene)
    except MetricLearnError as exc:
        raise MetricLearnError(f"project(): verify={options.verify!r}: {exc}") from None
    return dataclasses.replace(result, mesh_clearance=checked.distance.to(result.q.device))


def _project(
    robot: Robot,
    metric: torch.Tensor,
    start: torch.Tensor,
    constraint: Constraint,
    clearance: Clearance | None,
    options: ProjectOptions,
) -> Projection:
    shape = batch_shape(metric, start, constraint)
    if shape.numel() == 0:
        raise MetricLearnError(f"the batch shape {tuple(shape)} holds no problems; expected at least one")
    with torch_threads(options.threads):
        problem = Problem.build(robot, metric, start, constraint, shape, clearance, options.keep_branch)
        method = choose_method(options.method, problem, options.keep_branch)
        generator = torch.Generator().manual_seed(options.seed)
        size = options.chunk_size
        parts = []
        for begin in tqdm(range(0, len(problem), size), disable=not options.progress, desc="project", unit="chunk"):
            chunk = problem.take(torch.arange(begin, min(begin + size, len(problem)), device=start.device))
            found, present = method(chunk, options, generator)
            parts.append(select(chunk, found, present, options.distinct_tol))
        return Projection.cat(parts).reshape(shape)


def goal_set(
    robot: Robot,
    metric: torch.Tensor,
    start: torch.Tensor,
    constraints: list[Constraint],
    clearance: Clearance | None,
    options: ProjectOptions,
) -> Projection:
    """Each problem's M-nearest goal over alternative constraints; `goal` says which was chosen.

    Every constraint is solved as its own projection (the same options); a problem takes the
    cheapest feasible goal, or where none is feasible the first constraint's answer.
    """
    if not constraints:
        raise MetricLearnError("constraint = []; a goal set needs at least one constraint")
    sizes = {c.size(robot) for c in constraints}
    if len(sizes) > 1:
        names = [f"{c.name} ({c.size(robot)})" for c in constraints]
        raise MetricLearnError(
            f"goal set of constraints with residuals of different sizes {names}; expected one size, e.g. several EndEffectorPosition"
        )
    answers = [_project(robot, metric, start, c, clearance, options) for c in constraints]
    shape = torch.broadcast_shapes(*(a.cost.shape for a in answers))
    answers = [a.expand(shape) for a in answers]
    score = torch.stack([torch.where(a.feasible, a.cost, torch.inf) for a in answers])
    chosen = torch.where(torch.isfinite(score).any(0), score.argmin(0), 0)
    return Projection.choose(answers, chosen)
