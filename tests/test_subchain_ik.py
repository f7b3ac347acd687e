"""The closed-form subchain IK, checked against pytorch-kinematics' forward kinematics."""

from __future__ import annotations

import math

import pytest
import torch

from metriclearn import MetricLearnError, robots
from metriclearn.constraints import EndEffectorPosition
from metriclearn.projection.problem import Problem
from metriclearn.projection.restoration import place
from metriclearn.robots.subchain_ik import SubchainIK, subchain_iks

from checks import assert_close, gen

JACO = robots.load("jaco7")
N = 2000


def with_joints(q: torch.Tensor, joints: tuple[int, ...], values: torch.Tensor) -> torch.Tensor:
    out = q.clone()
    out[:, list(joints)] = values
    return out


def turn(x: torch.Tensor) -> torch.Tensor:
    return torch.remainder(x + math.pi, 2 * math.pi) - math.pi


def test_jaco_has_the_shoulder_and_wrist_triples_and_the_planar_arm_none():
    assert [ik.joints for ik in subchain_iks(JACO)] == [(1, 2, 3), (3, 4, 5)]
    assert subchain_iks(robots.load("planar3")) == []
    # Joint 7 does not move the end effector: no distance equation for it.
    with pytest.raises(MetricLearnError, match="does not change the end effector's distance"):
        SubchainIK(JACO, 4)


@pytest.mark.parametrize("a", [1, 3])
def test_nearest_reaches_targets_of_its_joints_from_every_branch(a):
    """Targets reachable by moving the triple alone, from configurations on all four branch combinations."""
    ik = SubchainIK(JACO, a)
    q = JACO.sample(N, gen(1))
    source = with_joints(q, ik.joints, JACO.sample(N, gen(8))[:, list(ik.joints)])
    target = JACO.end_effector(source)
    moved, found = ik.nearest(q, target)
    assert found.float().mean() > 0.5  # q's branch of the equations need not reach the target
    error = (JACO.end_effector(moved[found]) - target[found]).norm(dim=-1)
    # exact but for round-off, which grows near the branch points of the equations
    assert error.max() < 1e-10 and (error < 1e-12).float().mean() > 0.999
    others = [j for j in range(JACO.dof) if j not in ik.joints]
    assert torch.equal(moved[:, others], q[:, others])
    # From the source configuration's own branches, the source itself is found (to round-off,
    # which is amplified near a branch point).
    back, found_back = ik.nearest(source, target)
    assert found_back.all()
    gap = turn(back - source).abs().amax(-1)
    assert (gap < 1e-9).float().mean() > 0.999 and gap.max() < 1e-6


@pytest.mark.parametrize("a", [1, 3])
def test_nearest_undoes_a_small_displacement_of_its_joints(a):
    ik = SubchainIK(JACO, a)
    q = JACO.sample(N, gen(2))
    target = JACO.end_effector(q)
    shaken = with_joints(
        q, ik.joints, q[:, list(ik.joints)] + 1e-3 * torch.randn(N, 3, generator=gen(3), dtype=torch.float64)
    )
    moved, found = ik.nearest(shaken, target)
    assert found.all()
    assert_close(JACO.end_effector(moved), target, atol=1e-12)
    others = [j for j in range(JACO.dof) if j not in ik.joints]
    assert torch.equal(moved[:, others], shaken[:, others])
    # Back to the original except where q lies within a few milliradians of a branch point.
    back = (moved - q).abs().amax(-1) < 1e-9
    assert back.float().mean() > 0.99
    # Each joint moves by its shortest turn: the result is the representative nearest q.
    assert (moved - shaken).abs().max() <= math.pi


def test_unreachable_targets_are_not_found():
    ik = SubchainIK(JACO, 1)
    q = JACO.sample(100, gen(4))
    far = torch.tensor([[2.0, 0.0, 0.5]], dtype=torch.float64).expand(100, 3)  # 2 m away; the arm reaches ~1.1 m
    assert not ik.nearest(q, far)[1].any()


def test_place_puts_free_rows_on_the_constraint_and_leaves_held_rows_alone():
    q_start = JACO.sample(N, gen(5))
    target = JACO.end_effector(JACO.sample(N, gen(6)))
    problem = Problem.build(
        JACO, torch.eye(7, dtype=torch.float64), q_start, EndEffectorPosition(target), torch.Size([N])
    )
    z = problem.lift(JACO.sample(N, gen(7)))
    held = torch.zeros(N, 7, dtype=torch.bool)
    held[: N // 2, 1] = True  # joint 2 on a bound: only the wrist triple (3, 4, 5) may move
    held[: N // 4, 5] = True  # joints 2 and 6 held: neither triple may
    placed = place(problem, z, held)
    moved = (placed != z).any(-1)
    assert not moved[: N // 4].any()
    assert torch.equal(placed[held], z[held])
    residual = (JACO.end_effector(problem.configuration(placed)) - target).norm(dim=-1)
    assert residual[moved].max() < 1e-12
    assert ((placed >= problem.box.lower) & (placed <= problem.box.upper)).all()
    # With joint 2 held the shoulder triple is skipped: only joints 4-6 may have moved.
    assert torch.equal(placed[N // 4 : N // 2, :3], z[N // 4 : N // 2, :3])
    assert moved[N // 4 : N // 2].any()
    # From uniform samples and targets, 37% are placed (the rest need Levenberg-Marquardt).
    assert moved[N // 2 :].float().mean() > 0.25
