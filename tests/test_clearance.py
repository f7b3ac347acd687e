"""Collision geometry: link points, capsule and obstacle distances, the scene's YAML form.

Every distance is checked against an independent computation: autograd through the
pytorch-kinematics chain for the link points, finite differences for the clearances'
Jacobians, dense sampling along the segment for boxes, closed forms for spheres.
"""

import math

import pytest
import torch
from checks import assert_close, autograd_jacobian, gen

from metriclearn import MetricLearnError
from metriclearn.clearance import Clearance
from metriclearn.robots.link_points import link_points
from metriclearn.scene import SCENES, Box, Scene, Sphere, boxes_segment_clearance, pack_boxes


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_link_points_and_jacobians_match_the_chain_and_autograd(name, planar3, jaco7):
    robot = {"planar3": planar3, "jaco7": jaco7}[name]
    q = robot.sample(6, gen(1))
    links = link_points(robot, q)
    assert_close(links.points, robot.points(q), atol=1e-14)
    w = torch.randn(links.points.shape[-1], generator=gen(2), dtype=torch.float64)
    for row in range(len(q)):
        assert_close(links.jacobian[row], autograd_jacobian(robot.points, q[row]), atol=1e-13)
        for p in range(links.points.shape[-2]):
            hessian = torch.autograd.functional.hessian(lambda x: robot.points(x)[p] @ w, q[row])
            curvature = links.curvature(torch.tensor([row]), torch.tensor([p]), w[None])[0]
            assert_close(curvature, hessian, atol=1e-12)


def scene_with_everything(dim: int) -> Scene:
    if dim == 3:
        extra = (Sphere((0.3, 0.3, 0.5), 0.1, "ball"), Box.oriented((-0.3, 0.2, 0.4), (0.1, 0.2, 0.05), rpy=(0.3, -0.2, 0.9), name="tilted"))
        return Scene(SCENES["bookshelf"]().obstacles + extra, floor=True)
    return Scene((Sphere((0.5, 0.5), 0.3), Box.oriented((1.0, -0.5), (0.3, 0.1), angle=0.4)), floor=True)


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_clearance_jacobian_matches_finite_differences(name, planar3, jaco7):
    robot = {"planar3": planar3, "jaco7": jaco7}[name]
    rule = Clearance(robot, scene_with_everything(robot.workspace_dim))
    q = robot.sample(400, gen(2))
    h, dh = rule.linearize(q)
    eps = 1e-6
    for i in range(robot.dof):
        step = torch.zeros(robot.dof, dtype=torch.float64)
        step[i] = eps
        fd = (rule.values(q + step) - rule.values(q - step)) / (2 * eps)
        # Outside contact the clearances are smooth; inside, a segment crossing a thin box has
        # a kinked depth (finite differences see a plateau). NEAR-pruned pairs are bounds.
        smooth = (h > 1e-4) & (h < 0.04)
        assert smooth.sum() > 50
        assert_close(dh[..., i][smooth], fd[smooth], atol=1e-7)


def test_self_collision_and_floor_are_the_robots_rules(jaco7):
    rule = Clearance(jaco7, SCENES["table"]())
    q = jaco7.sample(3000, gen(3))
    h = rule.values(q)
    pairs = len(jaco7.collision_pairs)
    assert torch.equal((h[:, :pairs] < 0).any(-1), jaco7.self_collision(q))
    assert torch.equal((h[:, pairs:] < 0).any(-1), (jaco7.points(q)[..., 1:, 2] < 0).any(-1))
    assert 0.05 < float(rule.collides(q).double().mean()) < 0.95  # both outcomes occur


def test_exact_clearance_and_the_pruned_one_agree_near_contact(jaco7):
    rule = Clearance(jaco7, scene_with_everything(3))
    q = jaco7.sample(2000, gen(4))
    pruned = rule.values(q)
    exact = rule.selected(q, torch.arange(len(rule)).expand(len(q), -1))[0]
    near = exact < 0.05
    assert_close(pruned[near], exact[near], atol=0.0)
    assert (pruned[~near] >= 0.05).all() and (pruned <= exact + 1e-15).all()  # a lower bound where pruned
    assert_close(rule(q), exact.amin(-1), atol=0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_box_distance_is_the_least_along_the_segment(dim):
    g = gen(5)
    boxes = [
        Box.oriented(torch.randn(dim, generator=g).tolist(), (torch.rand(dim, generator=g) * 0.5 + 0.01).tolist(),
                     **({"angle": 0.3 * i} if dim == 2 else {"rpy": (0.1 * i, 0.5, -0.3)}))
        for i in range(4)
    ]
    a = torch.randn(300, dim, generator=g, dtype=torch.float64) * 0.8
    b = a + torch.randn(300, dim, generator=g, dtype=torch.float64) * 0.7
    index = torch.randint(0, len(boxes), (300,), generator=g)
    distance, s, normal = boxes_segment_clearance(a, b, index, *pack_boxes(boxes, a))
    grid = torch.linspace(0, 1, 4001, dtype=torch.float64)
    for j, i in enumerate(index.tolist()):
        sampled = boxes[i].signed_distance(a[j] + grid[:, None] * (b[j] - a[j]))
        assert float(distance[j]) <= float(sampled.min()) + 1e-12  # nothing along the segment is nearer
        assert float(distance[j]) >= float(sampled.min()) - 1e-3 * float((b[j] - a[j]).norm())  # within the grid's step
        assert_close(boxes[i].signed_distance(a[j] + s[j] * (b[j] - a[j])), distance[j], atol=1e-14)
    assert_close(normal.norm(dim=-1), torch.ones(300, dtype=torch.float64), atol=1e-12)


def test_sphere_clearance_is_the_point_segment_distance(planar3):
    ball = Sphere((0.7, 0.4), 0.2)
    rule = Clearance(planar3, Scene((ball,)), self_collision=False)
    q = planar3.sample(50, gen(6))
    points = planar3.points(q)
    for c, (i0, i1, radius) in enumerate(planar3.capsules):
        a, b = points[:, i0], points[:, i1]
        center = torch.tensor(ball.center, dtype=torch.float64)
        t = (((center - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1)).clamp(0, 1)
        expected = (a + t[:, None] * (b - a) - center).norm(dim=-1) - ball.radius - radius
        assert_close(rule.values(q)[:, c], expected, atol=1e-14)


def test_scene_yaml_round_trip_and_errors():
    scene = scene_with_everything(3)
    assert Scene.from_dict(scene.to_dict()) == scene
    assert Scene.from_dict("bookshelf") == SCENES["bookshelf"]()
    with pytest.raises(MetricLearnError, match=r"scene: unknown scene 'kitchen'; expected one of \['bookshelf', 'table'\]"):
        Scene.from_dict("kitchen")
    with pytest.raises(MetricLearnError, match=r"scene.obstacles\[0\] = \{'cone': 1\}; expected \{sphere"):
        Scene.from_dict({"obstacles": [{"cone": 1}]})
    with pytest.raises(MetricLearnError, match=r"scene.obstacles\[0\].box.half_extents = None; expected a list of numbers"):
        Scene.from_dict({"obstacles": [{"box": {"center": [0, 0, 0]}}]})
    with pytest.raises(MetricLearnError, match=r"rotation .* expected a 3x3 rotation matrix"):
        Scene.from_dict({"obstacles": [{"box": {"center": [0, 0, 0], "half_extents": [1, 1, 1], "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}}]})
    with pytest.raises(MetricLearnError, match=r"obstacles\[0\] \('ball'\) is 3-D; expected 2-D"):
        Scene((Sphere((0.0, 0.0, 0.0), 1.0, "ball"),)).check(2)
    with pytest.raises(MetricLearnError, match=r"sizes \(-1.0,\); expected finite values, sizes > 0"):
        Scene((Sphere((0.0, 0.0), -1.0),)).check(2)


def test_bookshelf_books_lie_in_free_space_within_reach(jaco7):
    shelf = SCENES["bookshelf"]()
    books = torch.tensor(shelf.targets, dtype=torch.float64)
    for obstacle in shelf.obstacles:
        assert (obstacle.signed_distance(books) > 0.05).all()  # room for the hand
    assert (books.norm(dim=-1) < 0.8 * jaco7.reach).all() and (books[:, 2] > 0).all()
    assert math.isclose(min(o.center[0] - o.half_extents[0] for o in shelf.obstacles), 0.6)  # the open front
