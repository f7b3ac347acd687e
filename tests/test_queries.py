"""The question generator: every choice is feasible and passes the paper's filters."""

from __future__ import annotations

import math

import pandas as pd
import pytest
import torch

from metriclearn.constraints.clearance import DEFAULT_MARGIN
from metriclearn.data.format import question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Box, Scene
from metriclearn.questions.generator import (
    QUERY_SETTINGS,
    admissible,
    collision_rule,
    feasible_set,
    generate,
    make_question,
    spread_choices,
    target_distances,
    valid_pose,
)


@pytest.fixture(scope="module")
def planar3_questions(planar3):
    return generate(planar3, 4, 4, m=4, seed=11, progress=False)


@pytest.fixture(scope="module")
def jaco7_questions(jaco7):
    return generate(jaco7, 1, 1, m=4, seed=2, progress=False)


def check_invariants(robot, table: pd.DataFrame, m: int, tol: float) -> None:
    settings = QUERY_SETTINGS[robot.name]
    targets, starts, choices = question_tensors(table, robot.joint_names, m, robot.workspace_dim)
    # every choice satisfies the constraint
    assert ((robot.end_effector(choices) - targets[:, None]).norm(dim=-1) <= tol).all()
    # the elbow does not flip: all choices on the start's side of pi
    elbow = robot.joint_names.index({"planar3": "elbow", "jaco7": "joint_4"}[robot.name])
    assert ((choices[..., elbow] < math.pi) == (starts[:, None, elbow] < math.pi)).all()
    assert robot.within_limits(choices).all() and robot.within_limits(starts).all()
    assert not robot.self_collision(choices).any() and not robot.self_collision(starts).any()
    # sorted by the wrist and pairwise distinct
    wrist = choices[..., settings.wrist]
    assert (wrist[:, 1:] >= wrist[:, :-1]).all()
    gaps = robot.wrap(choices[:, :, None] - choices[:, None, :]).abs().amax(-1)
    assert (gaps + torch.eye(m, dtype=torch.float64) * 1e9 > 1e-3).all()
    # labels and target distances
    assert table["task"].tolist() == robot.task(starts, targets)
    r_start, r_target = robot.end_effector(starts).norm(dim=-1), targets.norm(dim=-1)
    for task, rs, rt in zip(table["task"], r_start.tolist(), r_target.tolist()):
        low, high = target_distances(settings, task, rs, robot.reach)
        assert low <= rt <= high
        assert settings.start_band[0] * robot.reach <= rs <= settings.start_band[1] * robot.reach


def test_planar3_questions_satisfy_every_rule(planar3, planar3_questions):
    assert planar3_questions["task"].tolist() == ["contraction"] * 4 + ["expansion"] * 4
    assert planar3_questions["question_id"].tolist() == list(range(8))
    check_invariants(planar3, planar3_questions, 4, 1e-12)


def test_jaco7_questions_satisfy_every_rule(jaco7, jaco7_questions):
    check_invariants(jaco7, jaco7_questions, 4, 1e-10)
    _, starts, choices = question_tensors(jaco7_questions, jaco7.joint_names, 4, 3)
    assert (jaco7.points(torch.cat([starts[:, None], choices], 1))[..., 1:, 2] >= 0).all()  # above the table
    continuous = jaco7.continuous
    assert (choices[..., continuous].abs() <= math.pi).all()  # continuous joints stored wrapped


def test_bookshelf_questions_reach_for_a_book_or_bring_one_closer(jaco7):
    shelf = SCENES["bookshelf"]()
    table = generate(jaco7, 1, 1, m=4, seed=3, progress=False, scene=shelf)
    check_invariants(jaco7, table, 4, 1e-10)
    targets, starts, choices = question_tensors(table, jaco7.joint_names, 4, 3)
    books = torch.tensor(shelf.targets, dtype=torch.float64)
    ends = jaco7.end_effector(starts)
    held, contraction_target, expansion_target, expansion_start = torch.cdist(
        torch.stack([ends[0], targets[0], targets[1], ends[1]]), books
    ).amin(-1)
    assert held <= 1e-10 and contraction_target > 0.05  # contraction: the start holds a book, the target is elsewhere
    assert expansion_target == 0 and expansion_start > 0.05  # expansion: the target is a book
    assert admissible(jaco7, starts[:, None], choices, shelf).all() and valid_pose(jaco7, starts, shelf).all()


def test_choices_are_evenly_spaced_ranks_of_the_admissible_set(planar3, planar3_questions):
    targets, starts, choices = question_tensors(planar3_questions, planar3.joint_names, 4, 2)
    candidates = feasible_set(planar3, targets[0])
    candidates = candidates[admissible(planar3, starts[0], candidates)]
    wrist = candidates[:, 2].sort().values
    n = len(wrist)
    expected = wrist[[0, round((n - 1) / 3), round(2 * (n - 1) / 3), n - 1]]
    torch.testing.assert_close(choices[0, :, 2], expected, atol=0, rtol=0)


def test_planar3_feasible_set_is_the_analytic_curve(planar3):
    target = torch.tensor([0.7, -0.9], dtype=torch.float64)
    q = feasible_set(planar3, target)
    assert len(q) > 1000  # a dense sampling of the 1-D set
    torch.testing.assert_close(planar3.end_effector(q), target.expand_as(q[:, :2]), atol=1e-12, rtol=0)
    assert planar3.within_limits(q).all()


def test_jaco7_feasible_set_is_deduplicated(jaco7):
    target = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)
    q = feasible_set(jaco7, target, torch.Generator().manual_seed(0))
    assert len(q) > 50
    torch.testing.assert_close(jaco7.end_effector(q), target.expand(len(q), 3), atol=1e-11, rtol=0)
    gaps = jaco7.wrap(q[:, None] - q[None]).abs().amax(-1) + torch.eye(len(q), dtype=torch.float64)
    assert (gaps >= QUERY_SETTINGS["jaco7"].duplicate_tol).all()


def test_spread_choices_on_a_known_set():
    candidates = torch.tensor([[0.0, 0.0, w] for w in [5.0, 1.0, 4.0, 2.0, 3.0, 0.5, 6.0]], dtype=torch.float64)
    picked = spread_choices(candidates, 3, wrist=2)
    assert picked[:, 2].tolist() == [0.5, 3.0, 6.0]


def test_same_seed_same_questions_other_seed_other_questions(planar3, planar3_questions):
    pd.testing.assert_frame_equal(generate(planar3, 4, 4, m=4, seed=11, progress=False), planar3_questions)
    assert not generate(planar3, 4, 4, m=4, seed=12, progress=False).equals(planar3_questions)


def test_explicit_target_with_too_few_choices_raises(planar3):
    start = torch.tensor([0.3, 2.0, 3.0], dtype=torch.float64)
    with pytest.raises(MetricLearnError, match=r"leaves 0 admissible configurations.*m=4 are needed"):
        make_question(planar3, start, torch.tensor([3.0, 0.0], dtype=torch.float64))  # beyond the reach of 2.4
    target = torch.tensor([1.2, 0.4], dtype=torch.float64)
    with pytest.raises(MetricLearnError, match=r"m=100000 are needed"):
        make_question(planar3, start, target, m=100_000)
    question = make_question(planar3, start, target, m=4)
    assert question.choices.shape == (4, 3) and question.task == planar3.task(start, target)


@pytest.mark.parametrize("args, message", [((0, 0), "at least one question"), ((-1, 2), "counts >= 0")])
def test_generate_rejects_bad_counts(planar3, args, message):
    with pytest.raises(MetricLearnError, match=message):
        generate(planar3, *args, progress=False)


def test_one_collision_rule_per_robot_scene_and_margin_and_an_unhashable_scene_still_checked(jaco7):
    """The generator's checks share a rule per (robot object, scene, margin); a scene written with lists is checked
    as the same scene with tuples is."""
    shelf = SCENES["bookshelf"]()
    assert collision_rule(jaco7, shelf) is collision_rule(jaco7, SCENES["bookshelf"]())
    assert collision_rule(jaco7, shelf, margin=0.01) is not collision_rule(jaco7, shelf)
    assert collision_rule(jaco7, shelf).margin == DEFAULT_MARGIN and collision_rule(jaco7, shelf, 0.01).margin == 0.01
    listed = Scene([Box(list(box.center), list(box.half_extents), name=box.name) for box in shelf.obstacles], True)
    q = jaco7.sample(64, torch.Generator().manual_seed(5))
    assert collision_rule(jaco7, listed) is not collision_rule(jaco7, listed)
    expected = collision_rule(jaco7, Scene(shelf.obstacles, True)).collides(q)
    assert expected.any() and not expected.all()
    assert torch.equal(collision_rule(jaco7, listed).collides(q), expected)
