"""Projection: global optimality, KKT conditions, limits, closed forms, batching and bad input."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch
from scipy.optimize import minimize, minimize_scalar

from metriclearn import MetricLearnError, project, robots
from metriclearn.constraints import EndEffectorHeight, EndEffectorPosition, JointValue

from checks import assert_close, gen
from checks import random_metrics as metrics

PI = math.pi


def wrapped_cost(robot, M, q_start, q):
    e = robot.wrap(q - q_start)
    return torch.einsum("...i,...ij,...j->...", e, M, e)


def planar_reference(robot, M, q_start, target, grid: int = 20000) -> torch.Tensor:
    """The global minimum by brute force: a dense grid of the hand angle through `ik_curve`,
    then SciPy's bounded Brent on the best sample's branch (exact to ~1e-12 at an interior
    minimum; at a joint limit, where the cost is cut off, only to the grid's ~1e-7)."""
    phi = torch.linspace(-PI, PI, grid + 1, dtype=torch.float64)[:-1]
    best = []
    for i in range(len(q_start)):
        q, valid = robot.ik_curve(target[i].expand(grid, 2), phi)
        cost = torch.where(valid, wrapped_cost(robot, M[i], q_start[i], q), torch.inf)
        k, branch = divmod(int(cost.argmin()), 2)

        def along(angle: float, branch=branch, i=i) -> float:
            qq, ok = robot.ik_curve(target[i], torch.tensor(angle, dtype=torch.float64))
            return float(wrapped_cost(robot, M[i], q_start[i], qq[branch])) if ok[branch] else 1e6

        step = 2 * PI / grid
        refined = minimize_scalar(
            along, bounds=(float(phi[k]) - step, float(phi[k]) + step), method="bounded", options={"xatol": 1e-13}
        )
        best.append(min(float(cost.min()), refined.fun))
    return torch.tensor(best, dtype=torch.float64)


def kkt_residual(robot, M, q_start, q, constraint):
    """Relative stationarity residual and bound multipliers' worst sign, at solutions q (B, d).

    The cost gradient 2 M wrap(q - q_s) must lie in the span of the constraint gradients and
    the gradients of the active bounds, with the bound multipliers pushing outwards. Bounds are
    the limited joints' limits and, for a continuous joint, a difference of a half-turn (where
    a correlated metric's wrapped cost jumps, a minimum can sit on that edge).
    """
    e = robot.wrap(q - q_start)
    g = 2 * (M @ e.unsqueeze(-1)).squeeze(-1)
    jac = constraint.jacobian(robot, q)
    worst_residual, worst_sign = 0.0, 0.0
    for i in range(len(q)):
        limited, periodic = ~robot.continuous, robot.continuous
        at_lower = (limited & ((q[i] - robot.lower).abs() <= 1e-9)) | (periodic & (e[i] <= -PI + 1e-9))
        at_upper = (limited & ((q[i] - robot.upper).abs() <= 1e-9)) | (periodic & (e[i] >= PI - 1e-9))
        eye = torch.eye(robot.dof, dtype=torch.float64)
        columns = [jac[i].T, -eye[:, at_lower], eye[:, at_upper]]
        basis = torch.cat(columns, dim=1)
        multipliers = torch.linalg.lstsq(basis, -g[i]).solution
        residual = (basis @ multipliers + g[i]).norm() / g[i].norm().clamp_min(1e-12)
        worst_residual = max(worst_residual, float(residual))
        bounds = multipliers[jac.shape[1] :]
        if len(bounds):
            worst_sign = min(worst_sign, float(bounds.min() / g[i].norm().clamp_min(1e-12)))
    return worst_residual, worst_sign


# -- global optimality on the planar3 arm ---------------------------------------------------------
def test_planar_solution_is_the_brute_force_global_minimum(planar3):
    n = 40
    M, q_start = metrics(n, 3, 1), planar3.sample(n, gen(2))
    target = planar3.end_effector(planar3.sample(n, gen(3)))
    result = project(planar3, M, q_start, EndEffectorPosition(target))
    reference = planar_reference(planar3, M, q_start, target)
    assert result.feasible.all()
    assert (result.cost <= reference * (1 + 1e-9) + 1e-12).all(), "never worse than brute force"
    assert (result.cost >= reference * (1 - 1e-6)).all(), "and no better than brute force can be wrong by"
    assert_close(result.cost, wrapped_cost(planar3, M, q_start, result.q), atol=1e-12, rtol=1e-12)
    assert (planar3.end_effector(result.q) - target).norm(dim=-1).max() < 1e-12
    assert planar3.within_limits(result.q).all()


def test_planar_sampling_resolution_is_fine_enough(planar3):
    """The default samples and a ten times denser curve find the same minima."""
    n = 400
    M, q_start = metrics(n, 3, 4, condition=1e3), planar3.sample(n, gen(5))
    target = planar3.end_effector(planar3.sample(n, gen(6)))
    default = project(planar3, M, q_start, EndEffectorPosition(target))
    dense = project(planar3, M, q_start, EndEffectorPosition(target), samples=320, keep=6)
    assert_close(default.cost, dense.cost, atol=1e-10, rtol=1e-9)


def test_planar_beats_or_matches_slsqp(planar3):
    n = 20
    M, q_start = metrics(n, 3, 7), planar3.sample(n, gen(8))
    target = planar3.end_effector(planar3.sample(n, gen(9)))
    result = project(planar3, M, q_start, EndEffectorPosition(target))
    compared = 0
    for i in range(n):
        m, q0, t = M[i].numpy(), q_start[i].numpy(), target[i]

        def cost(q, m=m, q0=q0):
            e = q - q0
            e[0] = (e[0] + PI) % (2 * PI) - PI
            return float(e @ m @ e)

        def residual(q, t=t):
            return (planar3.end_effector(torch.from_numpy(q)) - t).numpy()

        bounds = [(None, None)] + [(float(lo), float(hi)) for lo, hi in zip(planar3.lower[1:], planar3.upper[1:])]
        local = minimize(
            cost,
            q0,
            method="SLSQP",
            bounds=bounds,
            constraints={"type": "eq", "fun": residual},
            options={"ftol": 1e-12},
        )
        if local.success and np.abs(residual(local.x)).max() < 1e-8:
            compared += 1
            assert float(result.cost[i]) <= local.fun + 1e-8
    # SLSQP from q_start reaches a feasible point on about 60% of planar3 problems (the benchmark):
    # the comparison must have been made, not skipped for every problem.
    assert compared >= n // 3, f"SLSQP succeeded on only {compared} of {n} problems"


# -- KKT conditions and limits -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_kkt_conditions_hold_at_solutions(name):
    robot = robots.load(name)
    n = 12
    M, q_start = metrics(n, robot.dof, 10), robot.sample(n, gen(11))
    target = robot.end_effector(robot.sample(n, gen(12)))
    for constraint in (EndEffectorPosition(target), EndEffectorHeight(target[:, -1])):
        result = project(robot, M, q_start, constraint, n_starts=6)
        assert result.feasible.all() and result.converged.all()
        assert result.residual.abs().max() <= 1e-9
        assert robot.within_limits(result.q).all()
        stationarity, sign = kkt_residual(robot, M, q_start, result.q, constraint)
        assert stationarity < 1e-6 and sign > -1e-6


def test_limits_are_constraints_not_a_clamp(planar3):
    """A metric that couples elbow and wrist pushes the wrist onto its limit; the answer is the
    bound-constrained optimum of the (convex) quadratic, not the clamped unconstrained one."""
    M = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.95], [0.0, 0.95, 1.0]], dtype=torch.float64)
    q_start = torch.tensor([0.2, PI - 0.5, PI / 3 + 0.1], dtype=torch.float64)
    result = project(planar3, M, q_start, JointValue("elbow", PI + 0.5))
    m = M.numpy()
    # The reference: the same convex QP in z = q - q_start, elbow move fixed, wrist boxed.
    wrist = (float(planar3.lower[2] - q_start[2]), float(planar3.upper[2] - q_start[2]))
    reference = minimize(
        lambda z: float(z @ m @ z),
        np.zeros(3),
        jac=lambda z: 2 * m @ z,
        method="L-BFGS-B",
        bounds=[(None, None), (1.0, 1.0), wrist],
        options={"ftol": 1e-15, "gtol": 1e-12},
    )
    assert float(q_start[2]) - 0.95 * 1.0 < float(planar3.lower[2]), "the unconstrained minimiser leaves the limits"
    assert float(result.q[2]) == pytest.approx(float(planar3.lower[2]), abs=1e-12), "the wrist sits on its lower limit"
    assert_close(result.q - q_start, torch.from_numpy(reference.x), atol=1e-7)
    stationarity, sign = kkt_residual(planar3, M[None], q_start[None], result.q[None], JointValue("elbow", PI + 0.5))
    assert stationarity < 1e-9 and sign > -1e-9


# -- closed forms and invariances ----------------------------------------------------------------
def test_joint_value_with_a_diagonal_metric_moves_only_that_joint(planar3, jaco7):
    for robot, joint, value in ((planar3, "elbow", PI / 2), (jaco7, "joint_4", 2.0)):
        q_start = robot.sample(5, gen(13))
        q_start[:, robot.joint_names.index(joint)] = 3.0
        M = torch.diag_embed(torch.rand(5, robot.dof, generator=gen(14), dtype=torch.float64) + 0.1)
        result = project(robot, M, q_start, JointValue(joint, value))
        expected = q_start.clone()
        expected[:, robot.joint_names.index(joint)] = value
        assert_close(result.q, expected, atol=1e-12)


def test_height_with_a_cheap_shoulder_moves_mostly_the_shoulder(planar3):
    q_start = torch.tensor([0.3, PI - 0.4, PI + 0.2], dtype=torch.float64)
    M = torch.diag(torch.tensor([1e-4, 1.0, 1.0], dtype=torch.float64))
    radius = float(planar3.end_effector(q_start).norm())
    result = project(planar3, M, q_start, EndEffectorHeight(0.5 * radius))
    move = (result.q - q_start).abs()
    assert move[0] > 0.1 and move[1:].max() < 0.01 * move[0]


def test_scale_invariance(planar3, jaco7):
    """M and 3M: the same minima, costs to 1e-8 relative. q only to 1e-7: a run may stop with
    steps of up to 1e3 * tol = 1e-8 rad once the line search stalls at the cost's round-off, and
    q's error can be a few such steps where convergence is linear."""
    for robot in (planar3, jaco7):
        n = 6
        M, q_start = metrics(n, robot.dof, 15), robot.sample(n, gen(16))
        target = EndEffectorPosition(robot.end_effector(robot.sample(n, gen(17))))
        a = project(robot, M, q_start, target, n_starts=6)
        b = project(robot, 3 * M, q_start, target, n_starts=6)
        assert_close(a.q, b.q, atol=1e-7)
        assert_close(3 * a.cost, b.cost, atol=1e-8, rtol=1e-8)


def test_determinism(jaco7):
    M, q_start = metrics(4, 7, 18), jaco7.sample(4, gen(19))
    target = EndEffectorPosition(jaco7.end_effector(jaco7.sample(4, gen(20))))
    a = project(jaco7, M, q_start, target, n_starts=5, seed=3)
    b = project(jaco7, M, q_start, target, n_starts=5, seed=3)
    assert torch.equal(a.q, b.q) and torch.equal(a.runner_up_q, b.runner_up_q)


def test_multistart_keeps_q_starts_own_minimum(jaco7):
    """q_start's refinement, begun alone, continues among the other starts: no answer costs more
    than q_start's local minimum on its own (n_starts=1)."""
    n = 48
    M, q_start = metrics(n, 7, 40), jaco7.sample(n, gen(41))
    target = EndEffectorPosition(jaco7.end_effector(jaco7.sample(n, gen(42))))
    alone = project(jaco7, M, q_start, target, n_starts=1)
    joined = project(jaco7, M, q_start, target, n_starts=4, table_starts=1)
    assert bool(alone.feasible.all() and joined.feasible.all())
    assert bool((joined.cost <= alone.cost * (1 + 1e-9) + 1e-12).all())


# -- unreachable targets and singular starts -----------------------------------------------------
def test_unreachable_targets_are_reported_per_problem(planar3, jaco7):
    for robot, far in ((planar3, [5.0, 0.0]), (jaco7, [2.0, 0.0, 0.3])):
        target = robot.end_effector(robot.sample(3, gen(21)))
        target[1] = torch.tensor(far, dtype=torch.float64)
        result = project(
            robot,
            torch.eye(robot.dof, dtype=torch.float64),
            robot.sample(3, gen(22)),
            EndEffectorPosition(target),
            n_starts=4,
        )
        assert result.feasible.tolist() == [True, False, True]
        for value in (result.q, result.cost, result.residual, result.runner_up_q):
            assert torch.isfinite(value).all()
        assert result.residual[1].norm() > 1.0 and result.residual[[0, 2]].abs().max() < 1e-9
        assert robot.within_limits(result.q).all()


def test_joint_value_outside_the_limits_is_infeasible(planar3):
    result = project(
        planar3, torch.eye(3, dtype=torch.float64), torch.full((3,), PI, dtype=torch.float64), JointValue("wrist", 0.2)
    )
    assert not bool(result.feasible) and torch.isfinite(result.q).all()


def test_straight_arm_starts(planar3, jaco7):
    n = 8
    M = metrics(n, 3, 23)
    straight = torch.tensor([0.0, PI, PI], dtype=torch.float64).expand(n, 3)
    target = planar3.end_effector(planar3.sample(n, gen(24)))
    result = project(planar3, M, straight, EndEffectorPosition(target))
    reference = planar_reference(planar3, M, straight, target)
    assert (result.cost <= reference * (1 + 1e-9) + 1e-12).all() and (result.cost >= reference * (1 - 1e-6)).all()
    up = torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64).expand(4, 7)
    goal = jaco7.end_effector(jaco7.sample(4, gen(25)))
    answer = project(jaco7, metrics(4, 7, 26), up, EndEffectorPosition(goal), n_starts=6)
    assert answer.feasible.all() and (jaco7.end_effector(answer.q) - goal).norm(dim=-1).max() < 1e-10


def test_targets_at_the_edge_of_the_workspace_are_reached(jaco7):
    """Targets of all-but-straight arms are reachable: none may come back infeasible.

    Restoration from most starts stalls ~1e-5 m away at the straight-arm singularity; with 4
    starts, about a third of such problems have no start that converges, and the retry from
    uniform starts (`methods.retry_nearly_reached`) must find a feasible minimum for each.
    """
    n = 24
    M, q_start = metrics(n, 7, 46), jaco7.sample(n, gen(47))
    limited = (~jaco7.continuous) & (torch.arange(7) > 0)
    jitter = (torch.rand(n, 7, generator=gen(48), dtype=torch.float64) - 0.5) * 2e-3
    edge = torch.where(limited, PI + jitter, jaco7.sample(n, gen(49)))
    target = jaco7.end_effector(edge)
    result = project(jaco7, M, q_start, EndEffectorPosition(target), n_starts=4)
    assert bool(result.feasible.all())
    assert (jaco7.end_effector(result.q) - target).norm(dim=-1).max() < 1e-9 and jaco7.within_limits(result.q).all()
    assert bool((result.cost <= wrapped_cost(jaco7, M, q_start, edge) * (1 + 1e-9)).all())


# -- batching and the runner-up ------------------------------------------------------------------
def test_batches_of_metrics_broadcast_against_problems(planar3):
    b = 5
    M, q_start = metrics(b, 3, 27), planar3.sample(b, gen(28))
    target = planar3.end_effector(planar3.sample(b, gen(29)))
    batched = project(planar3, M, q_start, EndEffectorPosition(target))
    one_by_one = [project(planar3, M[i], q_start[i], EndEffectorPosition(target[i])) for i in range(b)]
    assert_close(batched.q, torch.stack([r.q for r in one_by_one]), atol=1e-12)
    # One metric for a (2, 5) batch of problems: the same as that metric repeated.
    grid_start = planar3.sample(10, gen(30)).reshape(2, 5, 3)
    single = project(planar3, M[0], grid_start, EndEffectorPosition(target))
    assert single.q.shape == (2, 5, 3) and single.cost.shape == (2, 5) and single.residual.shape == (2, 5, 2)
    repeated = project(planar3, M[0].expand(2, 5, 3, 3), grid_start, EndEffectorPosition(target.expand(2, 5, 2)))
    assert_close(single.q, repeated.q, atol=1e-12)


def test_runner_up_is_a_distinct_feasible_minimum(planar3):
    n = 60
    M, q_start = metrics(n, 3, 31), planar3.sample(n, gen(32))
    target = EndEffectorPosition(planar3.end_effector(planar3.sample(n, gen(33))))
    result = project(planar3, M, q_start, target)
    has = result.has_runner_up
    assert has.any()
    assert (result.runner_up_cost[has] >= result.cost[has] - 1e-12).all()
    assert (planar3.wrap(result.runner_up_q[has] - result.q[has]).abs().amax(-1) > 1e-6).all()
    assert target.residual(planar3, result.runner_up_q).abs().max() < 1e-12
    assert torch.equal(result.runner_up_q[~has], result.q[~has]) and torch.isinf(result.runner_up_cost[~has]).all()
    assert (result.n_candidates >= 1).all() and (result.n_candidates[has] >= 2).all()


# -- bad input ------------------------------------------------------------------------------------
def test_bad_input_messages(planar3):
    eye, q = torch.eye(3, dtype=torch.float64), torch.tensor([0.0, 2.0, 3.0], dtype=torch.float64)
    target = EndEffectorPosition([1.0, 0.5])
    with pytest.raises(
        MetricLearnError, match=r"M has shape \(2, 2\); expected a symmetric positive-definite \(\.\.\., 3, 3\)"
    ):
        project(planar3, torch.eye(2, dtype=torch.float64), q, target)
    asymmetric = eye.clone()
    asymmetric[0, 1] = 0.5
    with pytest.raises(MetricLearnError, match=r"M is not symmetric"):
        project(planar3, asymmetric, q, target)
    with pytest.raises(MetricLearnError, match=r"M\[1\] is not positive definite \(smallest eigenvalue -1"):
        project(planar3, torch.stack([eye, -eye]), q, target)
    with pytest.raises(MetricLearnError, match=r"q_start has shape \(7,\); expected \(\.\.\., 3\)"):
        project(planar3, eye, torch.zeros(7, dtype=torch.float64), target)
    with pytest.raises(MetricLearnError, match=r"unknown project\(\) options \['n_start'\]"):
        project(planar3, eye, q, target, n_start=3)
    with pytest.raises(MetricLearnError, match=r"unknown projection method 'newton'"):
        project(planar3, eye, q, target, method="newton")
    with pytest.raises(MetricLearnError, match="expected a metriclearn.constraints.Constraint"):
        project(planar3, eye, q, [1.0, 0.5])
    with pytest.raises(MetricLearnError, match="method 'curve' needs the planar arm and an EndEffectorPosition"):
        project(planar3, eye, q, EndEffectorHeight(0.3), method="curve")
    with pytest.raises(MetricLearnError, match=r"batch shapes do not broadcast"):
        project(planar3, eye.expand(4, 3, 3), q.expand(5, 3), target)


def test_a_start_outside_the_limits_is_refused_and_a_continuous_joint_may_turn(planar3):
    eye = torch.eye(3, dtype=torch.float64) / 3**0.5
    target = EndEffectorPosition([1.0, 0.5])
    for elbow in (64.8, 1e300, 0.1):
        with pytest.raises(
            MetricLearnError,
            match=re.escape(f"q_start[1] = {elbow:.6g} (elbow) is outside its limits [0.174533, 6.10865]"),
        ):
            project(planar3, eye, torch.tensor([0.0, elbow, 3.0], dtype=torch.float64), target)
    batch = torch.tensor([[0.0, 2.0, 3.0], [0.0, 2.0, 6.2]], dtype=torch.float64)
    with pytest.raises(MetricLearnError, match=r"q_start\[1, 2\] = 6.2 \(wrist\)"):
        project(planar3, eye, batch, target)
    # the shoulder is continuous: ten turns further is the same start, with the same answer
    start = torch.tensor([0.3, 2.0, 3.0], dtype=torch.float64)
    turned = start + torch.tensor([20 * math.pi, 0.0, 0.0], dtype=torch.float64)
    same, far = project(planar3, eye, start, target), project(planar3, eye, turned, target)
    assert torch.allclose(planar3.wrap(same.q - far.q), torch.zeros(3, dtype=torch.float64), atol=1e-9)
    assert abs(float(same.cost) - float(far.cost)) < 1e-9


def test_the_quality_matched_ratio_on_a_constructed_case():
    from metriclearn.projection.quality_matched import quality_matched_ratio, starts_to_match

    # one SLSQP start reaches the optimum half the time: 7 starts reach it 99.2% of the time (6 reach 98.4%)
    k = starts_to_match(0.5, 0.99, 10_000)
    assert k == 7 and 1 - 0.5**7 >= 0.99 > 1 - 0.5**6
    # ours: 100 problems/s; SLSQP: 1,000 starts/s. Seven starts take 7 ms against our 10 ms: 0.7x (not 1 / 70)
    assert quality_matched_ratio(k, seconds_per_problem=1 / 100, seconds_per_start=1 / 1000) == pytest.approx(0.7)
    assert math.isinf(starts_to_match(0.0, 0.9, 100)) and starts_to_match(0.95, 0.9, 100) == 1
