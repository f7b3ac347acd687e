"""Robots: kinematics against independent references, limits, collisions, tasks, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
from scipy.spatial.transform import Rotation

from metriclearn import MetricLearnError, robots
from metriclearn.geometry.capsules import segment_distance
from metriclearn.robots.jaco7 import JACO7_END_EFFECTOR, JACO7_JOINTS

from checks import assert_close, autograd_jacobian, finite_difference_jacobian, gen, proxy_points

PI = math.pi


def planar_closed_form(q: np.ndarray, lengths=(1.0, 0.9, 0.5)) -> np.ndarray:
    theta1 = q[..., 0]
    theta2 = theta1 + q[..., 1] - PI
    theta3 = theta2 + q[..., 2] - PI
    x = sum(length * np.cos(t) for length, t in zip(lengths, (theta1, theta2, theta3)))
    y = sum(length * np.sin(t) for length, t in zip(lengths, (theta1, theta2, theta3)))
    return np.stack([x, y], axis=-1)


def jaco_reference(q: np.ndarray) -> np.ndarray:
    """Forward kinematics from the published table with SciPy rotations and NumPy products."""

    def transform(xyz, rpy, angle=0.0):
        t = np.eye(4)
        t[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix() @ Rotation.from_euler("z", angle).as_matrix()
        t[:3, 3] = xyz
        return t

    out = []
    for row in np.atleast_2d(q):
        t = np.eye(4)
        for spec, angle in zip(JACO7_JOINTS, row):
            t = t @ transform(spec.xyz, spec.rpy, angle)
        t = t @ transform(*JACO7_END_EFFECTOR)
        out.append(t[:3, 3])
    return np.array(out)


# -- forward kinematics ---------------------------------------------------------------------
def test_planar_fk_matches_closed_form(planar3):
    q = planar3.sample(500, gen())
    assert_close(planar3.end_effector(q), torch.from_numpy(planar_closed_form(q.numpy())), atol=1e-12)


def test_planar_link_lengths_are_configurable():
    arm = robots.load("planar3", link_lengths=(2.0, 1.0, 0.25))
    q = arm.sample(50, gen(1))
    expected = planar_closed_form(q.numpy(), (2.0, 1.0, 0.25))
    assert_close(arm.end_effector(q), torch.from_numpy(expected), atol=1e-12)
    assert arm.reach == pytest.approx(3.25)


def test_planar_points_are_shoulder_elbow_wrist_tip(planar3):
    q = torch.tensor([0.0, PI / 2, PI], dtype=torch.float64)  # elbow bent 90 degrees to the right
    expected = torch.tensor([[0, 0], [1, 0], [1, -0.9], [1, -1.4]], dtype=torch.float64)
    assert_close(planar3.points(q), expected, atol=1e-12)


def test_jaco_sanity_pose_is_straight_up(jaco7):
    q = torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64)
    assert_close(jaco7.end_effector(q), torch.tensor([0.0, -0.0098, 1.2603], dtype=torch.float64), atol=1e-12)
    points = jaco7.points(q)
    assert torch.all(points[1:, 2].diff() >= -1e-12), "heights rise monotonically along a straight-up arm"


def test_jaco_fk_matches_independent_reference_to_1e9(jaco7):
    q = jaco7.sample(300, gen(2))
    assert_close(jaco7.end_effector(q), torch.from_numpy(jaco_reference(q.numpy())), atol=1e-12)


def test_jaco_fk_is_more_precise_than_plain_pytorch_kinematics(jaco7):
    """pytorch-kinematics parses origins in float32; the Robot restores float64 precision."""
    plain = pk.build_serial_chain_from_urdf(jaco7.urdf, "end_effector").to(dtype=torch.float64)
    q = jaco7.sample(300, gen(3))
    reference = torch.from_numpy(jaco_reference(q.numpy()))
    plain_error = (plain.forward_kinematics(q).get_matrix()[:, :3, 3] - reference).abs().max()
    ours = (jaco7.end_effector(q) - reference).abs().max()
    assert plain_error > 1e-9 > 1e-12 > ours


def test_jaco_invariances(jaco7):
    q = jaco7.sample(100, gen(4))
    turned = q.clone()
    turned[:, 0] = turned[:, 0] + 1.3  # joint 1 rotates about the vertical: height and radius stay
    a, b = jaco7.end_effector(q), jaco7.end_effector(turned)
    assert_close(a[:, 2], b[:, 2], atol=1e-12)
    assert_close(a[:, :2].norm(dim=-1), b[:, :2].norm(dim=-1), atol=1e-12)
    shoulder = jaco7.points(q)[:, 2]
    pitched = q.clone()
    pitched[:, 1] = jaco7.lower[1] + torch.rand(100, generator=gen(5), dtype=torch.float64) * (
        jaco7.upper[1] - jaco7.lower[1]
    )
    assert_close((jaco7.end_effector(pitched) - shoulder).norm(dim=-1), (a - shoulder).norm(dim=-1), atol=1e-12)


# -- Jacobians --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_jacobian_matches_autograd_and_finite_differences(name):
    robot = robots.load(name)
    for q in robot.sample(5, gen(6)):
        analytic = robot.jacobian(q)
        assert analytic.shape == (robot.workspace_dim, robot.dof)
        assert_close(analytic, autograd_jacobian(robot.end_effector, q), atol=1e-12)
        assert_close(analytic, finite_difference_jacobian(robot.end_effector, q), atol=1e-8)


# -- limits and continuous joints ---------------------------------------------------------------
def test_limits_and_continuous_joints(planar3, jaco7):
    assert planar3.continuous.tolist() == [True, False, False]
    assert jaco7.continuous.tolist() == [True, False, True, False, True, False, True]
    for robot in (planar3, jaco7):
        lower, upper = robot.chain.get_joint_limits()  # what pytorch-kinematics itself reads
        assert np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
        assert np.all(np.array(upper) > np.array(lower)), "a continuous joint must not read as (0, 0)"
        assert_close(
            robot.lower[robot.continuous], torch.full((int(robot.continuous.sum()),), -PI, dtype=torch.float64)
        )
    assert_close(jaco7.lower[~jaco7.continuous], torch.tensor([0.820305, 0.523599, 1.13446], dtype=torch.float64))
    assert_close(jaco7.upper[~jaco7.continuous], torch.tensor([5.46288, 5.75959, 5.14872], dtype=torch.float64))
    assert 0 < planar3.lower[1] < PI < planar3.upper[1] < 2 * PI
    assert planar3.upper[2] - planar3.lower[2] < planar3.upper[1] - planar3.lower[1]


def test_pseudo_inverse_ik_on_the_chain_stays_finite(jaco7):
    """No +-inf limits reach pytorch-kinematics' IK clamp (which would turn them into NaN)."""
    goal = pk.Transform3d(pos=jaco7.end_effector(jaco7.sample(4, gen(7))), dtype=torch.float64)
    ik = pk.PseudoInverseIK(
        jaco7.chain,
        retry_configs=jaco7.sample(3, gen(8)),
        joint_limits=torch.stack([jaco7.lower, jaco7.upper], -1),
        max_iterations=5,
    )
    assert torch.isfinite(ik.solve(goal).solutions).all()


def test_wrap_only_touches_continuous_joints(jaco7):
    dq = torch.full((7,), 3 * PI / 2, dtype=torch.float64)
    wrapped = jaco7.wrap(dq)
    assert_close(wrapped[jaco7.continuous], torch.full((4,), -PI / 2, dtype=torch.float64), atol=1e-15)
    assert_close(wrapped[~jaco7.continuous], dq[~jaco7.continuous])
    assert jaco7.wrap(torch.full((7,), PI, dtype=torch.float64))[0] == pytest.approx(PI), "(-pi, pi] keeps pi"
    assert jaco7.wrap(torch.full((7,), -PI, dtype=torch.float64))[0] == pytest.approx(PI)


def test_within_limits(planar3):
    assert planar3.within_limits(torch.tensor([3.0, PI, PI], dtype=torch.float64))
    assert not planar3.within_limits(torch.tensor([0.0, 0.05, PI], dtype=torch.float64))
    assert not planar3.within_limits(torch.tensor([0.0, PI, 0.5], dtype=torch.float64))
    assert planar3.within_limits(planar3.sample(100, gen(9))).all()


# -- inverse kinematics -------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_inverse_kinematics_reaches_reachable_targets(name):
    robot = robots.load(name)
    target = robot.end_effector(robot.sample(200, gen(10)))
    seeds = robot.sample(200 * 8, gen(11)).reshape(200, 8, robot.dof)
    q, converged = robot.inverse_kinematics(target[:, None], seeds)  # a local method: 8 seeds a target
    assert converged.shape == (200, 8) and converged.any(-1).all()
    assert (
        (robot.end_effector(q[converged]) - target[:, None].expand(200, 8, -1)[converged]).norm(dim=-1) <= 1e-12
    ).all()
    assert robot.within_limits(q).all()


def test_inverse_kinematics_reports_unreachable_targets(planar3):
    target = torch.tensor([[5.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    q, converged = planar3.inverse_kinematics(target, planar3.sample(2, gen(12)))
    assert converged.tolist() == [False, True]
    assert torch.isfinite(q).all()


def test_planar_ik_curve_solves_the_constraint_on_both_branches(planar3):
    target = planar3.end_effector(planar3.sample(30, gen(13)))
    phi = torch.linspace(-PI, PI, 721, dtype=torch.float64)
    q, valid = planar3.ik_curve(target[:, None], phi)
    assert q.shape == (30, 721, 2, 3) and valid.shape == (30, 721, 2)
    error = (planar3.end_effector(q) - target[:, None, None]).norm(dim=-1)
    assert error[valid].max() < 1e-12
    assert (q[..., 0, 1] <= PI).all() and (q[..., 1, 1] >= PI).all()
    assert valid.any(-1).any(-1).all(), "every reachable target has a solution curve"
    assert planar3.within_limits(q[valid]).all()


def test_planar_hand_angle_arcs_are_where_the_ik_curve_reaches_with_the_elbow_in_limits(planar3):
    """psi in [psi_lo, psi_hi] exactly where the two-link wrist IK has a solution with the elbow within its limits."""
    g = gen(20)
    target = planar3.end_effector(planar3.sample(40, g))
    target = torch.cat([target, torch.tensor([[2.4, 0.0], [5.0, 0.0]], dtype=torch.float64)])  # full reach, beyond it
    psi_lo, psi_hi, reachable, _, _ = planar3.hand_angle_arcs(target)
    phi = torch.linspace(-PI, PI, 20001, dtype=torch.float64)
    heading = torch.atan2(target[:, 1], target[:, 0])
    psi = robots.wrap_angle(phi - heading[:, None]).abs()
    q, _ = planar3.ik_curve(target[:, None], phi)
    l1, l2, l3 = planar3.link_lengths
    wrist = target[:, None] - l3 * torch.stack([torch.cos(phi), torch.sin(phi)], -1)
    cos_bend = ((wrist * wrist).sum(-1) - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    elbow_ok = (cos_bend.abs() <= 1) & ((q[..., 0, 1] >= planar3.lower[1]) | (q[..., 1, 1] <= planar3.upper[1]))
    inside = reachable[:, None] & (psi >= psi_lo[:, None]) & (psi <= psi_hi[:, None])
    margin = 1e-9  # grid points within round-off of an arc end may fall either way
    near_end = ((psi - psi_lo[:, None]).abs() < margin) | ((psi - psi_hi[:, None]).abs() < margin)
    assert torch.equal(inside[~near_end], elbow_ok[~near_end])
    assert reachable[:-1].all() and not reachable[-1]


# -- collisions ---------------------------------------------------------------------------------
def test_segment_distance_matches_dense_sampling():
    g = gen(14)
    a0, a1, b0, b1 = (torch.rand(200, 3, generator=g, dtype=torch.float64) for _ in range(4))
    s = torch.linspace(0, 1, 401, dtype=torch.float64)[:, None]
    dense = []
    for i in range(200):
        pa = a0[i] + s * (a1[i] - a0[i])
        pb = b0[i] + s * (b1[i] - b0[i])
        dense.append(torch.cdist(pa, pb).min())
    # Dense sampling over-estimates by at most half a sampling step of each segment.
    diff = torch.stack(dense) - segment_distance(a0, a1, b0, b1)
    assert (diff >= -1e-12).all() and (diff < 5e-3).all()
    parallel = segment_distance(
        *(torch.tensor(p, dtype=torch.float64) for p in ([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0]))
    )
    assert float(parallel) == pytest.approx(math.sqrt(2))


def test_planar_self_collision(planar3):
    crossing = torch.tensor([0.0, 0.4, 1.17], dtype=torch.float64)  # the hand folds back across the upper arm
    straight = torch.tensor([0.0, PI, PI], dtype=torch.float64)
    bent = torch.tensor([0.0, PI / 2, PI], dtype=torch.float64)
    assert planar3.self_collision(torch.stack([crossing, straight, bent])).tolist() == [True, False, False]


def test_planar_self_collision_honours_the_clearance(planar3):
    """The hand's tip stops `gap` below the upper arm (a geometric query: limits do not matter)."""
    l1, l2, l3 = planar3.link_lengths
    theta2 = 0.5 - PI  # elbow at 0.5 rad: the forearm points back and down

    def configuration(gap: float) -> torch.Tensor:
        wrist_y = l2 * math.sin(theta2)
        theta3 = math.asin((-gap - wrist_y) / l3)
        return torch.tensor([0.0, PI + theta2, PI + math.remainder(theta3 - theta2, 2 * PI)], dtype=torch.float64)

    for gap, collides in [(0.03, True), (0.2, False)]:
        q = configuration(gap)
        tip = planar3.end_effector(q)
        assert float(tip[1]) == pytest.approx(-gap) and 0 < float(tip[0]) < l1
        assert bool(planar3.self_collision(q)) is collides


def test_jaco_self_collision(jaco7):
    straight = torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64)
    # Shoulder pitched forward, elbow folded back, wrist folded: the hand reaches the base column.
    folded = torch.tensor(
        [
            0.8216709600999597,
            2.1259620263297916,
            -0.03374582290689743,
            0.9565850236963995,
            3.0845836707099386,
            1.4397911591949182,
            2.6518618018189715,
        ],
        dtype=torch.float64,
    )
    assert jaco7.self_collision(torch.stack([straight, folded])).tolist() == [False, True]


def test_jaco_collision_matches_dense_capsule_reference(jaco7):
    q = jaco7.sample(150, gen(15))
    points = proxy_points(jaco7, q)
    s = torch.linspace(0, 1, 201, dtype=torch.float64)[:, None]
    expected = []
    for p in points:
        hit = False
        for i, j in jaco7.proxy.pairs:
            (a0, a1, ra), (b0, b1, rb) = jaco7.proxy.capsules[i], jaco7.proxy.capsules[j]
            pa = p[a0] + s * (p[a1] - p[a0])
            pb = p[b0] + s * (p[b1] - p[b0])
            hit |= bool(torch.cdist(pa, pb).min() < ra + rb - 3e-3)  # margin for the sampling error
        expected.append(hit)
    got = jaco7.self_collision(q)
    assert sum(expected) >= 5 and got[torch.tensor(expected)].all(), "every dense-sampled overlap is reported"
    assert 0 < got.float().mean() < 0.2


# -- tasks and shapes ---------------------------------------------------------------------------
def test_contraction_and_expansion(planar3, jaco7):
    straight = torch.tensor([0.0, PI, PI], dtype=torch.float64)
    near, far = torch.tensor([1.0, 0.0], dtype=torch.float64), torch.tensor([0.0, 2.5], dtype=torch.float64)
    assert planar3.task(straight, near) == "contraction"
    folded = torch.tensor([0.0, 0.5, PI], dtype=torch.float64)
    assert planar3.task(folded, torch.tensor([2.0, 0.0], dtype=torch.float64)) == "expansion"
    assert planar3.task(torch.stack([straight, straight]), torch.stack([near, far])) == ["contraction", "expansion"]
    up = torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64)
    assert jaco7.task(up, torch.tensor([0.3, 0.0, 0.5], dtype=torch.float64)) == "contraction"


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_batch_shapes(name):
    robot = robots.load(name)
    q = robot.sample(24, gen(16)).reshape(2, 3, 4, robot.dof)
    k = robot.workspace_dim
    assert robot.end_effector(q).shape == (2, 3, 4, k)
    assert robot.points(q).shape[:3] == (2, 3, 4) and robot.points(q).shape[-1] == k
    assert robot.jacobian(q).shape == (2, 3, 4, k, robot.dof)
    assert robot.self_collision(q).shape == (2, 3, 4)
    assert robot.wrap(q).shape == q.shape
    assert_close(robot.end_effector(q).reshape(24, k), robot.end_effector(q.reshape(24, robot.dof)))


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_empty_batches(name):
    robot = robots.load(name)
    q = torch.zeros(0, robot.dof, dtype=torch.float64)
    k = robot.workspace_dim
    assert robot.end_effector(q).shape == (0, k)
    assert robot.points(q).shape == (0, len(robot.point_frames), k)
    assert robot.jacobian(q).shape == (0, k, robot.dof)
    assert robot.self_collision(q).shape == (0,) and robot.within_limits(q).shape == (0,)


def test_shipped_urdfs_match_the_joint_tables():
    urdf_dir = Path(robots.__file__).parent / "urdf"
    for name in robots.ROBOTS:
        assert (urdf_dir / f"{name}.urdf").read_text() == robots.load(name).urdf


# -- bad input ----------------------------------------------------------------------------------
def test_unknown_robot_lists_known_names():
    with pytest.raises(MetricLearnError, match=r"unknown robot 'ur5'.*\['jaco7', 'planar3'\]"):
        robots.load("ur5")


def test_wrong_dof_and_dtype(planar3):
    with pytest.raises(MetricLearnError, match=r"shape \(4,\); expected \(\.\.\., 3\)"):
        planar3.end_effector(torch.zeros(4, dtype=torch.float64))
    with pytest.raises(MetricLearnError, match="torch.float32; expected torch.float64"):
        planar3.end_effector(torch.zeros(3))
    with pytest.raises(MetricLearnError, match=r"target has shape \(3,\); expected \(\.\.\., 2\)"):
        planar3.task(torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64))
    with pytest.raises(MetricLearnError, match="link_lengths"):
        robots.load("planar3", link_lengths=(1.0, -1.0, 1.0))
    with pytest.raises(
        MetricLearnError,
        match=r"^link_lengths=\(1\.0, 1\.0, 1\.0\): robot 'jaco7' has no option 'link_lengths'; "
        "expected one of fingers$",
    ):
        robots.load("jaco7", link_lengths=(1.0, 1.0, 1.0))


def test_equal_robots_share_their_closed_form_kinematics_and_subchain_iks():
    from metriclearn.robots.subchain_ik import subchain_iks

    first, second = robots.load("jaco7"), robots.load("jaco7")
    assert first is not second and first.key == second.key
    assert first.kinematics is second.kinematics
    assert subchain_iks(first) is subchain_iks(second)
    longer = robots.load("planar3", link_lengths=(1.0, 0.9, 0.6))
    assert longer.key != robots.load("planar3").key and longer.kinematics is not robots.load("planar3").kinematics


SHOULDER_LIMITS = (-PI / 3, PI / 3)


def test_planar_shoulder_limits_make_a_limited_joint_with_its_own_caches(planar3):
    limited = robots.load("planar3", shoulder_limits=SHOULDER_LIMITS)
    assert not bool(limited.continuous[0]) and bool(planar3.continuous[0])
    assert (limited.lower[0].item(), limited.upper[0].item()) == SHOULDER_LIMITS
    assert limited.key != planar3.key  # the projection's caches tell them apart
    q = limited.sample(500, gen(3))
    assert limited.within_limits(q).all()
    np.testing.assert_allclose(limited.end_effector(q).numpy(), planar_closed_form(q.numpy()), atol=1e-12)
    for bad in [(1.0, -1.0), (-4.0, 1.0), (0.0,), "wide"]:
        with pytest.raises(
            MetricLearnError, match=r"shoulder_limits=.*expected \[lower, upper\] with -pi <= lower < upper <= pi"
        ):
            robots.load("planar3", shoulder_limits=bad)


def test_projection_on_the_shoulder_limited_arm_matches_a_dense_curve_reference():
    """The global solver against 2e5 points of the analytic solution curve, limits included."""
    from metriclearn import project
    from metriclearn.constraints import EndEffectorPosition
    from metriclearn.model.choice_model import squared_distance

    arm = robots.load("planar3", shoulder_limits=SHOULDER_LIMITS)
    g = gen(11)
    start, targets = arm.sample(60, g), arm.end_effector(arm.sample(60, g))
    M = torch.tensor([[1.0, 0.2, 0.1], [0.2, 2.0, 0.3], [0.1, 0.3, 0.5]], dtype=torch.float64)
    result = project(arm, M, start, EndEffectorPosition(targets))
    assert result.feasible.all() and arm.within_limits(result.q).all()
    phi = torch.linspace(-PI, PI, 200_001, dtype=torch.float64)
    for i in range(len(start)):
        q, valid = arm.ik_curve(targets[i], phi)
        cost = torch.where(valid, squared_distance(start[i], q, M, arm.continuous), torch.inf)
        assert result.cost[i] <= cost.min() + 1e-12  # never worse; it cannot be better than the feasible optimum
    # a target the shoulder cannot turn to: behind the base, within reach of the free arm
    behind = torch.tensor([-2.2, 0.0], dtype=torch.float64)
    free = project(robots.load("planar3"), M, start[0], EndEffectorPosition(behind))
    blocked = project(arm, M, start[0], EndEffectorPosition(behind))
    assert bool(free.feasible) and not bool(blocked.feasible) and arm.within_limits(blocked.q)


def test_forward_kinematics_in_chunks_gives_the_chain_answer_and_its_gradient(monkeypatch):
    import metriclearn.robots.robot as robot_module

    robot = robots.load("jaco7")
    q = torch.rand(4, 5, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(3), requires_grad=True)
    whole = robot.chain.forward_kinematics_tensor(q.reshape(-1, 7), analytical_grad=False)[-1, :, :3, 3].reshape(
        4, 5, 3
    )
    monkeypatch.setattr(robot_module, "FK_CHUNK", 3)  # 20 configurations in 7 calls
    chunked = robot.end_effector(q)
    torch.testing.assert_close(chunked, whole, rtol=0, atol=0)
    (grad_whole,) = torch.autograd.grad(whole.sum(), q)
    (grad_chunked,) = torch.autograd.grad(chunked.sum(), q)
    torch.testing.assert_close(grad_chunked, grad_whole, rtol=0, atol=0)
    assert robot.points(q).shape == (4, 5, len(robot.point_frames), 3)
