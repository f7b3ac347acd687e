"""Faults of the projection: targets at and beyond the edge of reach, and options that break the solver.

References are independent of the solver: the straight arm toward the target in closed form
(planar3), SciPy's bounded least squares of the end-effector distance (jaco7), brute force.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize

from metriclearn import MetricLearnError, project
from metriclearn.constraints import EndEffectorPosition, JointValue
from metriclearn.projection import ProjectOptions
from metriclearn.projection.problem import Problem
from metriclearn.projection.refinement import Refinement
from metriclearn.projection.result import select

from checks import gen, random_metrics

PI = math.pi
FULL_REACH = 1.0 + 0.9 + 0.5  # planar3's link lengths, straight


def metrics(n: int, d: int, seed: int) -> torch.Tensor:
    return random_metrics(n, d, seed, condition=100.0)


def wrapped_cost(robot, M, q_start, q) -> torch.Tensor:
    e = robot.wrap(q - q_start)
    return torch.einsum("...i,...ij,...j->...", e, M, e)


def straight_toward(target: torch.Tensor) -> torch.Tensor:
    """planar3 straight (elbow and wrist at pi) with the shoulder pointing at the target."""
    heading = torch.atan2(target[:, 1], target[:, 0])
    return torch.stack([heading, torch.full_like(heading, PI), torch.full_like(heading, PI)], -1)


# -- at full reach ----------------------------------------------------------------------------
def test_targets_at_full_reach_are_solved(planar3):
    """|target| = 2.4 exactly: reachable by the straight arm alone, so it is the answer, feasible.

    Half the targets are 2.4 (cos t, sin t), half the straight arm's end effector by
    pytorch-kinematics: |target| is 2.4 to a few units of round-off either way. Such targets
    used to come back infeasible, folded at a joint limit, for ~2.5% of problems.
    """
    n = 2000
    g = gen(60)
    angle = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * PI
    target = FULL_REACH * torch.stack([torch.cos(angle), torch.sin(angle)], -1)
    half = n // 2
    target[half:] = planar3.end_effector(straight_toward(target[half:]))
    M, q_start = metrics(n, 3, 61), planar3.sample(n, gen(62))
    result = project(planar3, M, q_start, EndEffectorPosition(target))
    assert int(result.feasible.sum()) >= math.ceil(0.999 * n)
    solved = result.feasible
    assert (planar3.end_effector(result.q[solved]) - target[solved]).norm(dim=-1).max() <= 1e-9
    # The solution set is the one straight configuration: elbow and wrist at pi (to the
    # square root of the residual), cost that of the closed form.
    reference = straight_toward(target)
    assert (planar3.wrap(result.q - reference)[solved].abs().amax(-1) <= 1e-4).all()
    expected = wrapped_cost(planar3, M, q_start, reference)
    assert ((result.cost - expected).abs() <= 1e-3 * expected + 1e-9)[solved].all()


def test_jaco7_targets_of_straight_arms_are_solved(jaco7):
    """jaco7 straight (joints 2, 4, 6 at pi) in random directions: its targets are at the edge
    of the workspace, and the straight arm reaches them."""
    n = 12
    straight = torch.where(jaco7.continuous, jaco7.sample(n, gen(63)), torch.full((7,), PI, dtype=torch.float64))
    target = jaco7.end_effector(straight)
    M, q_start = metrics(n, 7, 64), jaco7.sample(n, gen(65))
    result = project(jaco7, M, q_start, EndEffectorPosition(target), n_starts=8)
    assert bool(result.feasible.all())
    assert (jaco7.end_effector(result.q) - target).norm(dim=-1).max() <= 1e-9


# -- beyond reach -------------------------------------------------------------------------------
def test_the_reach_bound_bounds_every_end_effector(planar3, jaco7):
    """`Robot.reach_bound` (what `beyond_reach` tests targets against) is never exceeded, and is
    planar3's full reach exactly."""
    assert planar3.reach_bound == planar3.reach == FULL_REACH
    for robot in (planar3, jaco7):
        q = robot.sample(20000, gen(75))
        assert float(robot.end_effector(q).norm(dim=-1).max()) <= robot.reach_bound
        assert robot.reach <= robot.reach_bound <= robot.reach * (1 + 1e-3)


def test_planar3_beyond_reach_gives_the_stretched_arm(planar3):
    """The closest configuration to a target beyond reach is the straight arm toward it: residual
    |target| - 2.4, the least possible. It used to be a folded arm for 12-19% of such targets."""
    n = 600
    g = gen(66)
    angle = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * PI
    distance = FULL_REACH + torch.cat(
        [
            torch.tensor([1e-8, 1e-6, 1e-3], dtype=torch.float64),
            2.0 * torch.rand(n - 3, generator=g, dtype=torch.float64),
        ]
    )
    target = distance[:, None] * torch.stack([torch.cos(angle), torch.sin(angle)], -1)
    M, q_start = metrics(n, 3, 67), planar3.sample(n, gen(68))
    result = project(planar3, M, q_start, EndEffectorPosition(target))
    assert not result.feasible.any()
    residual = (planar3.end_effector(result.q) - target).norm(dim=-1)
    assert (residual - (target.norm(dim=-1) - FULL_REACH)).abs().max() <= 1e-9
    assert (result.residual.norm(dim=-1) - residual).abs().max() <= 1e-12
    reference = straight_toward(target)
    assert planar3.wrap(result.q - reference).abs().max() <= 1e-12
    assert (result.cost - wrapped_cost(planar3, M, q_start, reference)).abs().max() <= 1e-12
    for value in (result.q, result.cost, result.runner_up_q):
        assert torch.isfinite(value).all()


def test_planar3_just_beyond_reach_within_tolerance_is_feasible(planar3):
    """5e-10 m beyond reach, the straight arm meets the target to FEASIBILITY_TOL (1e-9): feasible."""
    target = torch.tensor([[FULL_REACH + 5e-10, 0.0], [0.0, -(FULL_REACH + 5e-10)]], dtype=torch.float64)
    result = project(
        planar3, torch.eye(3, dtype=torch.float64), planar3.sample(2, gen(69)), EndEffectorPosition(target)
    )
    assert result.feasible.all() and result.residual.norm(dim=-1).max() <= 1e-9


def test_targets_beyond_reach_skip_the_search(planar3, jaco7, monkeypatch):
    """Targets beyond reach are answered without the global search (which made a batch with 30%
    of them ~28x slower): no start is refined by the SQP for them. Counted, not timed."""
    from metriclearn.projection import methods

    refined = []
    original = methods.refine
    monkeypatch.setattr(
        methods, "refine", lambda problem, q0, **kwargs: refined.append(len(q0)) or original(problem, q0, **kwargs)
    )
    far = torch.tensor([[3.0, 1.0], [-2.5, 0.2]], dtype=torch.float64)
    project(planar3, torch.eye(3, dtype=torch.float64), planar3.sample(2, gen(70)), EndEffectorPosition(far))
    far = torch.tensor([[2.0, 0.0, 0.5], [0.0, -1.5, 1.0]], dtype=torch.float64)
    project(jaco7, torch.eye(7, dtype=torch.float64), jaco7.sample(2, gen(71)), EndEffectorPosition(far))
    assert sum(refined) == 0


def closest_reach(robot, target: np.ndarray, seeds: torch.Tensor) -> float:
    """min |end_effector(q) - target| over the limits by SciPy's L-BFGS-B from several seeds
    (positions and Jacobians of the closed-form kinematics, checked against pytorch-kinematics)."""
    bounds = [
        (None, None) if c else (float(lo), float(hi)) for c, lo, hi in zip(robot.continuous, robot.lower, robot.upper)
    ]
    goal = torch.from_numpy(target)

    def distance2(q: np.ndarray) -> tuple[float, np.ndarray]:
        state = robot.kinematics(torch.from_numpy(q))
        error = state.position - goal
        return float(error.square().sum()), (2 * state.jacobian.T @ error).numpy()

    found = [
        minimize(
            distance2,
            seed.numpy(),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 500},
        )
        for seed in seeds
    ]
    return min(math.sqrt(f.fun) for f in found)


def test_jaco7_beyond_reach_gives_the_closest_configuration(jaco7):
    """A target beyond the reach bound: feasible=False and the least residual SciPy finds from 2 seeds."""
    target = torch.tensor([[2.0, 0.0, 0.3], [0.0, -1.2, 1.5], [-0.9, 0.9, -0.8]], dtype=torch.float64)
    assert (target.norm(dim=-1) > jaco7.reach_bound).all()
    M, q_start = metrics(3, 7, 72), jaco7.sample(3, gen(73))
    result = project(jaco7, M, q_start, EndEffectorPosition(target))
    assert not result.feasible.any() and jaco7.within_limits(result.q).all()
    residual = (jaco7.end_effector(result.q) - target).norm(dim=-1)
    for i in range(len(target)):
        reference = closest_reach(jaco7, target[i].numpy(), jaco7.sample(2, gen(74 + i)))
        assert float(residual[i]) <= reference + 1e-6


def test_the_closest_then_cheapest_candidate_wins(planar3):
    """With no feasible candidate, select takes the least residual, then the least cost among
    candidates as close: a wrist value below its limit (pi/3), three candidates."""
    problem = Problem.build(
        planar3,
        torch.eye(3, dtype=torch.float64),
        torch.tensor([[0.0, PI, PI]], dtype=torch.float64),
        JointValue("wrist", 0.2),
        torch.Size([1]),
    )
    q = torch.tensor([[1.0, 2.0, PI / 3], [0.2, PI, PI / 3], [0.0, PI, PI / 3 + 0.1]], dtype=torch.float64)
    found = Refinement(
        q,
        wrapped_cost(planar3, torch.eye(3, dtype=torch.float64), problem.q_start, q),
        torch.zeros(3, dtype=torch.bool),
        torch.zeros(3, dtype=torch.bool),
    )
    result = select(problem, found, torch.ones(1, 3, dtype=torch.bool), 1e-6)
    assert not bool(result.feasible[0])
    assert torch.equal(result.q[0], q[1])  # as close as q[0] and cheaper; q[2] cheapest but farther
    answer = project(
        planar3,
        torch.eye(3, dtype=torch.float64),
        torch.tensor([0.0, PI, PI], dtype=torch.float64),
        JointValue("wrist", 0.2),
    )
    assert not bool(answer.feasible) and abs(float(answer.residual.abs().max()) - (PI / 3 - 0.2)) <= 1e-12


# -- options that break the solver ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("keep", 0, r"keep = 0; expected an integer >= 1"),
        ("keep", -2, r"keep = -2; expected an integer >= 1"),
        ("keep", 2.5, r"keep = 2\.5; expected an integer >= 1"),
        ("samples", 2, r"samples = 2; expected an integer >= 3"),
        ("n_starts", 0, r"n_starts = 0; expected an integer >= 1"),
        ("n_starts", -1, r"n_starts = -1; expected an integer >= 1"),
        ("table_starts", -1, r"table_starts = -1; expected an integer >= 0"),
        ("max_iter", 0, r"max_iter = 0; expected an integer >= 1"),
        ("chunk_size", 0, r"chunk_size = 0; expected an integer >= 1"),
        ("seed", -1, r"seed = -1; expected an integer in \[0, 18446744073709551615\]"),
        ("seed", True, r"seed = True; expected an integer"),
        ("tol", math.nan, r"tol = nan; expected a finite number > 0"),
        ("tol", math.inf, r"tol = inf; expected a finite number > 0"),
        ("tol", 0.0, r"tol = 0\.0; expected a finite number > 0"),
        ("tol", -1e-9, r"tol = -1e-09; expected a finite number > 0"),
        ("tol", "1e-9", r"tol = '1e-9'; expected a finite number > 0"),
        ("distinct_tol", math.nan, r"distinct_tol = nan; expected a finite number > 0"),
        ("distinct_tol", 0, r"distinct_tol = 0; expected a finite number > 0"),
        ("progress", "yes", r"progress = 'yes'; expected True or False"),
        ("threads", 0, r"threads = 0; expected None \(leave torch's setting\) or an integer >= 1"),
        ("threads", 1.5, r"threads = 1\.5; expected None"),
        ("margin", -0.01, r"margin = -0\.01; expected a finite clearance in metres >= 0"),
        ("margin", math.inf, r"margin = inf; expected a finite clearance in metres >= 0"),
    ],
)
def test_options_that_break_the_solver_are_refused(planar3, option, value, expected):
    eye, q = torch.eye(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64)
    with pytest.raises(MetricLearnError, match=r"project\(\): " + expected):
        project(planar3, eye, q, EndEffectorPosition([1.0, 0.5]), **{option: value})


def test_every_numeric_option_is_checked():
    """Each numeric default has a range check (a new option without one would pass anything)."""
    from metriclearn.projection.options import FLAG_OPTIONS, INTEGER_OPTIONS, POSITIVE_OPTIONS

    defaults = {field.name: field.default for field in dataclasses.fields(ProjectOptions)}
    numeric = {
        name for name, value in defaults.items() if isinstance(value, (int, float)) and not isinstance(value, bool)
    }
    assert numeric == set(INTEGER_OPTIONS) | set(POSITIVE_OPTIONS) | {"threads", "margin"}
    assert {name for name, value in defaults.items() if isinstance(value, bool)} == set(FLAG_OPTIONS)


def test_options_are_frozen_and_keep_their_checked_values():
    """A NumPy integer becomes an int, a real tolerance a float, obstacles a tuple, a scene's name
    its Scene; the options cannot be changed in place, and a `replace` is checked again."""
    from metriclearn.geometry.scene import SCENES, Sphere

    options = ProjectOptions(keep=np.int64(4), tol=1, obstacles=[Sphere((0.0, 1.0), 0.1)], scene="bookshelf")
    assert type(options.keep) is int and options.keep == 4 and type(options.tol) is float and options.tol == 1.0
    assert options.obstacles == (Sphere((0.0, 1.0), 0.1),) and options.scene == SCENES["bookshelf"]()
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.keep = 5
    with pytest.raises(MetricLearnError, match=r"project\(\): keep = 0; expected an integer >= 1"):
        options.replace(keep=0)


def test_threads_apply_during_the_call_and_are_restored(planar3, monkeypatch):
    """threads=1 (the default) holds inside the call, None leaves torch's count, and the count
    is restored after the call, also when it raises."""
    seen = []
    original = Problem.build
    monkeypatch.setattr(
        Problem, "build", staticmethod(lambda *args: seen.append(torch.get_num_threads()) or original(*args))
    )
    eye, q = torch.eye(3, dtype=torch.float64), torch.tensor([0.0, 2.0, 3.0], dtype=torch.float64)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        project(planar3, eye, q, EndEffectorPosition([1.0, 0.5]))
        project(planar3, eye, q, EndEffectorPosition([1.0, 0.5]), threads=None)
        with pytest.raises(MetricLearnError, match="method 'curve' needs"):  # raised inside the call
            project(planar3, eye, q, JointValue(0, 1.0), method="curve", threads=1)
        assert seen == [1, 2, 1] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
