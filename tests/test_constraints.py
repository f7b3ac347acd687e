"""Constraints: residuals, Jacobians and curvature against autograd, finite differences and FK."""

from __future__ import annotations

import math

import pytest
import torch

from metriclearn import MetricLearnError, constraints, robots
from metriclearn.constraints import EndEffectorHeight, EndEffectorPosition, JointValue
from metriclearn.robots.kinematics import kinematics
from metriclearn.robots.link_points import link_points

from checks import assert_close, autograd_jacobian, finite_difference_jacobian, gen

PI = math.pi


@pytest.fixture(scope="module", params=["planar3", "jaco7"])
def robot(request):
    return robots.load(request.param)


def examples(robot):
    """One constraint of each kind for `robot`, with unbatched parameters."""
    target = robot.end_effector(robot.sample(1, gen(1)))[0]
    continuous = int(robot.continuous.nonzero()[0])
    limited = int((~robot.continuous).nonzero()[0])
    return [
        EndEffectorPosition(target),
        EndEffectorHeight(float(target[-1])),
        JointValue(robot.joint_names[limited], 2.0),
        JointValue(continuous, 3.0),
    ]


def test_registry_names_the_three_constraints():
    assert constraints.CONSTRAINTS == {
        "end_effector_position": EndEffectorPosition,
        "end_effector_height": EndEffectorHeight,
        "joint_value": JointValue,
    }


def test_closed_form_kinematics_match_pytorch_kinematics(robot):
    q = robot.sample(300, gen(2))
    state = kinematics(robot)(q, second_order=True)
    assert_close(state.position, robot.end_effector(q), atol=1e-12)
    assert_close(state.jacobian, robot.jacobian(q), atol=1e-12)
    assert_close(kinematics(robot).position(q), robot.end_effector(q), atol=1e-12)
    assert kinematics(robot).position(q[0]).shape == (robot.workspace_dim,)  # one configuration: no batch


def test_residuals_are_what_they_say(robot):
    q = robot.sample(50, gen(3))
    position, height, limited, continuous = examples(robot)
    ee = robot.end_effector(q)
    assert_close(position.residual(robot, q), ee - position.target, atol=1e-12)
    assert_close(height.residual(robot, q)[:, 0], ee[:, -1] - height.height, atol=1e-12)
    j = robot.joint_names.index(limited.joint)
    assert_close(limited.residual(robot, q)[:, 0], q[:, j] - 2.0)
    # A continuous joint's residual is the wrapped difference: a full turn away is on target.
    turned = q.clone()
    turned[:, continuous.joint] = 3.0 - 2 * PI
    assert_close(continuous.residual(robot, turned), torch.zeros(50, 1, dtype=torch.float64), atol=1e-12)


def test_height_is_z_for_jaco_and_y_for_the_planar_arm():
    for name, axis in (("planar3", 1), ("jaco7", 2)):
        robot = robots.load(name)
        q = robot.sample(5, gen(4))
        assert_close(
            EndEffectorHeight(0.25).residual(robot, q)[:, 0], robot.end_effector(q)[:, axis] - 0.25, atol=1e-12
        )


def test_jacobians_match_autograd_and_finite_differences(robot):
    for c in examples(robot):
        for q in robot.sample(3, gen(5)):
            analytic = c.jacobian(robot, q)
            assert analytic.shape == (c.size(robot), robot.dof)
            reference = autograd_jacobian(lambda x: c.residual(robot, x), q)  # noqa: B023
            assert_close(analytic, reference, atol=1e-12)
            assert_close(analytic, finite_difference_jacobian(lambda x: c.residual(robot, x), q), atol=1e-8)  # noqa: B023


def test_curvature_matches_autograd_hessian(robot):
    for c in examples(robot)[:2]:
        for q in robot.sample(3, gen(6)):
            weights = torch.randn(c.size(robot), generator=gen(7), dtype=torch.float64)
            lin = c.linearize(robot, q[None], second_order=True)
            hessian = lin.hessian(weights[None])[0]
            reference = torch.autograd.functional.hessian(lambda x: (c.residual(robot, x) * weights).sum(), q)  # noqa: B023
            assert_close(hessian, reference, atol=1e-12)
    assert (
        examples(robot)[2].linearize(robot, robot.sample(2, gen(8)), second_order=True).hessian(torch.ones(2, 1))
        is None
    )


def test_end_effector_state_from_the_link_points_gives_the_same_linearization(robot):
    """The collision-free contacts hand the task the end effector's state from the clearances'
    link points: residual, Jacobian and curvature as the task's own kinematics give them."""
    q = robot.sample(4, gen(9))
    state = link_points(robot, q).state(robot.end_effector_point)
    for c in examples(robot):
        for second_order in (False, True):
            own, given = c.linearize(robot, q, second_order), c.linearize(robot, q, second_order, kinematics=state)
            assert_close(given.residual, own.residual, atol=1e-14)
            assert_close(given.jacobian, own.jacobian, atol=1e-14)
            if second_order and own.state is not None:
                weights = torch.randn(4, c.size(robot), generator=gen(10), dtype=torch.float64)
                assert_close(given.hessian(weights), own.hessian(weights), atol=1e-13)


def test_batched_targets_broadcast_against_configurations(robot):
    targets = robot.end_effector(robot.sample(4, gen(9)))
    c = EndEffectorPosition(targets)
    assert c.batch_shape == (4,)
    q = robot.sample(12, gen(10)).reshape(3, 4, robot.dof)
    residual = c.residual(robot, q)
    assert residual.shape == (3, 4, robot.workspace_dim)
    assert_close(residual, robot.end_effector(q) - targets, atol=1e-12)
    assert c.jacobian(robot, q).shape == (3, 4, robot.workspace_dim, robot.dof)
    assert EndEffectorHeight(torch.zeros(5, dtype=torch.float64)).batch_shape == (5,)


def test_bad_input_names_the_expected_form():
    planar, jaco = robots.load("planar3"), robots.load("jaco7")
    q = torch.zeros(3, dtype=torch.float64)
    with pytest.raises(
        MetricLearnError, match=r"target has shape \(3,\); expected \(\.\.\., 2\) for planar3's \(x, y\) workspace"
    ):
        EndEffectorPosition([1.0, 0.0, 0.0]).residual(planar, q)
    with pytest.raises(MetricLearnError, match=r"expected \(\.\.\., 3\) for jaco7's \(x, y, z\) workspace"):
        EndEffectorPosition([1.0, 0.0]).jacobian(jaco, torch.zeros(7, dtype=torch.float64))
    with pytest.raises(
        MetricLearnError, match=r"unknown joint 'knee' for planar3; expected one of \['shoulder', 'elbow', 'wrist'\]"
    ):
        JointValue("knee", 1.0).residual(planar, q)
    with pytest.raises(MetricLearnError, match=r"joint index 3 out of range for planar3; expected 0\.\.2"):
        JointValue(3, 1.0).residual(planar, q)
    with pytest.raises(MetricLearnError, match="expected a joint index"):
        JointValue(1.5, 1.0)
    with pytest.raises(MetricLearnError, match="torch.float32; expected torch.float64"):
        EndEffectorPosition(torch.zeros(2))
    with pytest.raises(MetricLearnError, match="is not numeric"):
        EndEffectorHeight("high")
    with pytest.raises(MetricLearnError, match="non-finite"):
        EndEffectorHeight(float("nan"))
    with pytest.raises(MetricLearnError, match=r"q is \(4,\); expected a float64 tensor \(\.\.\., 3\)"):
        EndEffectorHeight(0.2).residual(planar, torch.zeros(4, dtype=torch.float64))
