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

from collections.abc import Sequence

import torch
from tqdm.auto import tqdm

from metriclearn.constraints.clearance import Clearance
from metriclearn.constraints.constraint import Constraint
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Box, Scene, Sphere, robot_scene
from metriclearn.projection.inputs import batch_shape, check_constraint, check_metric, check_options, check_start
from metriclearn.projection.methods import METHODS, choose_method
from metriclearn.projection.problem import Problem
from metriclearn.projection.result import FEASIBILITY_TOL, STATUS, Projection, select
from metriclearn.projection.threads import torch_threads
from metriclearn.robots import Robot

__all__ = ["project", "Projection", "METHODS", "DEFAULTS", "FEASIBILITY_TOL", "STATUS", "goal_set", "collision_rule"]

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
    "collision_free": False,  # no self-collision, and the robot's default scene (jaco7: above the table, z >= 0)
    "obstacles": (),  # metriclearn.geometry.scene.Sphere / Box obstacles in the base frame
    "scene": None,  # a metriclearn.geometry.scene.Scene (its base plane and obstacles), or a name in SCENES
    "keep_branch": False,  # the elbow stays on the start's side of pi (metriclearn.robots.branch)
}


def project(
    robot: Robot, M: torch.Tensor, q_start: torch.Tensor, constraint: Constraint | Sequence[Constraint], **options
) -> Projection:
    """The global M-nearest configurations to q_start satisfying `constraint`, batched.

    Args:
        robot: a `metriclearn.robots.Robot`.
        M: (..., d, d) symmetric positive-definite metrics.
        q_start: (..., d) start configurations.
        constraint: a `metriclearn.constraints.Constraint` whose parameters may be batched, or
            a goal set: a sequence of such constraints (alternative tasks, e.g. grasp points),
            of which each problem takes the one whose goal is M-nearest (`Projection.goal`).
        options: see `DEFAULTS`; a value out of its range raises MetricLearnError naming it.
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
    options = check_options(options, DEFAULTS)
    metric = check_metric(robot, M)
    start = check_start(robot, q_start)
    clearance = collision_rule(robot, options)
    if isinstance(constraint, (list, tuple)):
        return goal_set(robot, metric, start, [check_constraint(robot, c) for c in constraint], clearance, options)
    constraint = check_constraint(robot, constraint)
    return _project(robot, metric, start, constraint, clearance, options)


def _project(
    robot: Robot, metric: torch.Tensor, start: torch.Tensor, constraint: Constraint, clearance, options: dict
) -> Projection:
    shape = batch_shape(metric, start, constraint)
    if shape.numel() == 0:
        raise MetricLearnError(f"the batch shape {tuple(shape)} holds no problems; expected at least one")
    with torch_threads(options["threads"]):
        problem = Problem.build(robot, metric, start, constraint, shape, clearance, options["keep_branch"])
        method = choose_method(options["method"], problem, options["keep_branch"])
        generator = torch.Generator().manual_seed(options["seed"])
        size = options["chunk_size"]
        parts = []
        for begin in tqdm(range(0, len(problem), size), disable=not options["progress"], desc="project", unit="chunk"):
            chunk = problem.take(torch.arange(begin, min(begin + size, len(problem)), device=start.device))
            found, present = method(chunk, options, generator)
            parts.append(select(chunk, found, present, options["distinct_tol"]))
        return Projection.cat(parts).reshape(shape)


def goal_set(
    robot: Robot, metric: torch.Tensor, start: torch.Tensor, constraints: list[Constraint], clearance, options: dict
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
    fields = {}
    for name in answers[0].__dict__:
        stacked = torch.stack([getattr(a, name) for a in answers])
        index = chosen.reshape(1, *shape, *([1] * (stacked.ndim - 1 - len(shape)))).expand(1, *stacked.shape[1:])
        fields[name] = stacked.gather(0, index).squeeze(0)
    fields["goal"] = chosen
    return Projection(**fields)


def collision_rule(robot: Robot, options: dict) -> Clearance | None:
    """The collision constraints the options ask for (None: none).

    collision_free: the robot's own capsules and its default scene (`scene.ROBOT_SCENES`: jaco7
    above its table); `scene` and `obstacles` add their base plane and obstacles.
    """
    scene = options["scene"]
    if isinstance(scene, str) or isinstance(scene, dict):
        scene = Scene.from_dict(scene, "project(): scene")
    if scene is not None and not isinstance(scene, Scene):
        raise MetricLearnError(
            f"project(): scene = {scene!r}; expected a metriclearn.geometry.scene.Scene, a name in {sorted(SCENES)} or None"
        )
    obstacles = tuple(options["obstacles"])
    for i, o in enumerate(obstacles):
        if not isinstance(o, (Sphere, Box)):
            raise MetricLearnError(
                f"project(): obstacles[{i}] = {o!r}; expected a metriclearn.geometry.scene.Sphere or Box"
            )
    if not options["collision_free"] and scene is None and not obstacles:
        return None
    default = robot_scene(robot) if options["collision_free"] else Scene()
    floor = default.floor or (scene is not None and scene.floor)
    combined = Scene(default.obstacles + (scene.obstacles if scene else ()) + obstacles, floor)
    try:
        return Clearance(robot, combined, self_collision=options["collision_free"])
    except MetricLearnError as exc:
        raise MetricLearnError(f"project(): {exc}") from None
