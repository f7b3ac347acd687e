"""The exact mesh check against FCL's own distance on constructed contacts, and the pairs it checks."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import torch

from metriclearn import MetricLearnError, robots
from metriclearn.geometry.scene import Box, Scene, Sphere
from metriclearn.robots.link_meshes import posed_vertices, robot_meshes
from metriclearn.robots.mesh_clearance import TABLE, mesh_clearance, self_collision_pairs

from checks import gen


def _fcl_mesh(vertices: np.ndarray, faces: np.ndarray):
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(vertices, faces)
    model.endModel()
    return fcl.CollisionObject(model)


@pytest.mark.parametrize("gap", [1e-3, 0.0, -1e-3])
def test_a_plate_against_the_posed_arm_touching_apart_and_in(jaco7, gap):
    """A 4 mm plate normal to a direction, its face `gap` beyond the arm's outermost vertex along it: the clearance
    is the gap and the pair that link and the plate. FCL's own distance between the link's posed mesh and the
    plate says the same where they are apart or touch; 1 mm in, FCL's signed distance is one triangle's
    penetration (GJK/EPA, a slanted triangle leaves the plate sooner along its own normal): in contact too, and
    no deeper than the true 1 mm."""
    q = jaco7.sample(1, gen(21))
    posed = {link: v[0].numpy() for link, v in posed_vertices(jaco7, q).items()}
    direction = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    link = max(posed, key=lambda name: (posed[name] @ direction).max())
    vertices = posed[link]
    outermost = vertices[(vertices @ direction).argmax()]
    x = np.cross(direction, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    rotation = np.stack([x, np.cross(direction, x), direction], axis=1)  # box frame to base frame (columns)
    center = outermost + (gap + 0.002) * direction
    plate = Box(tuple(center), (0.3, 0.3, 0.002), tuple(map(tuple, rotation)), name="plate")
    result = mesh_clearance(jaco7, q[0], Scene((plate,)))
    assert result.pairs == ((link, "plate"),)
    assert result.distance.item() == pytest.approx(gap, abs=1e-9)
    faces = next(m for m in robot_meshes(jaco7) if m.link == link).faces.numpy()
    own = fcl.DistanceResult()
    box = fcl.CollisionObject(fcl.Box(0.6, 0.6, 0.004), fcl.Transform(rotation, center))
    fcl.distance(_fcl_mesh(vertices, faces), box, fcl.DistanceRequest(enable_signed_distance=True), own)
    if gap >= 0:
        assert result.distance.item() == pytest.approx(own.min_distance, abs=1e-9)
    else:
        assert result.distance.item() - 1e-12 <= own.min_distance < 0


def test_table_depth_is_the_lowest_vertex_and_the_base_may_stand_on_it():
    arm = robots.load("jaco7", fingers="none")
    q = arm.sample(40, gen(22))
    result = mesh_clearance(arm, q, Scene((), floor=True))
    posed = posed_vertices(arm, q)
    lowest = torch.stack([v[..., 2].amin(-1) for link, v in posed.items() if link != "base_link"], -1).amin(-1)
    links = [name for name in posed if name != "base_link"]
    index = torch.stack([v[..., 2].amin(-1) for link, v in posed.items() if link != "base_link"], -1).argmin(-1)
    # 40 configurations: against the lowest vertex both above and below the table, or a self-collision nearer
    self_nearer = [other != TABLE for _, other in result.pairs]
    for row in range(len(q)):
        if not self_nearer[row]:
            assert result.distance[row].item() == pytest.approx(lowest[row].item(), abs=1e-9)
            assert result.pairs[row] == (links[index[row]], TABLE)
        else:
            assert result.distance[row] <= lowest[row] + 1e-12
    assert (lowest < 0).any() and (lowest > 0).any()


def test_sphere_and_self_collision_pairs(jaco7):
    pairs = self_collision_pairs(jaco7)
    # the proxy's rule: chain links 0..7 at least two apart, the hand (7) with its six finger links
    chain = [(i, j) for i in range(8) for j in range(i + 2, 8)]
    assert len(pairs) == len(set(pairs)) == sum(7 if j == 7 else 1 for _, j in chain)
    assert ("base_link", "joint_2_link") in pairs and ("joint_2_link", "joint_4_link") in pairs
    assert ("joint_5_link", "finger_tip_3_link") in pairs and ("joint_6_link", "finger_1_link") not in pairs
    assert ("joint_2_link", "joint_3_link") not in pairs
    q = jaco7.sample(1, gen(23))
    hand = posed_vertices(jaco7, q)["joint_7_link"][0]
    point = hand[hand[:, 0].argmax()]
    ball = Sphere(tuple((point + torch.tensor([0.05 + 1e-3, 0.0, 0.0], dtype=torch.float64)).tolist()), 0.05, "ball")
    result = mesh_clearance(jaco7, q[0], Scene((ball,)))
    assert result.pairs[0][1] == "ball" and result.distance.item() <= 1e-3 + 1e-12


def test_a_self_collision_is_found_where_fcl_says_the_meshes_collide(jaco7, planar3):
    # the hand's link 6 in the base column, found by sampling (capsule self-collisions, then the meshes)
    q = torch.tensor(
        [
            -1.037277644491954,
            1.0966555112859775,
            -0.06090380581877897,
            5.712630029888999,
            1.7217553346900765,
            4.4711519788091945,
            2.045423888212418,
        ],
        dtype=torch.float64,
    )
    result = mesh_clearance(jaco7, q, Scene())
    [(a, b)] = result.pairs
    assert result.distance.item() < 0 and (a, b) in self_collision_pairs(jaco7)
    posed, faces = posed_vertices(jaco7, q), {m.link: m.faces.numpy() for m in robot_meshes(jaco7)}
    objects = [_fcl_mesh(posed[name].numpy(), faces[name]) for name in (a, b)]
    assert fcl.collide(*objects, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    with pytest.raises(MetricLearnError, match="'planar3' has no meshes"):
        mesh_clearance(planar3, planar3.sample(2, gen(1)), Scene())
    with pytest.raises(MetricLearnError, match="2-D; expected 3-D"):
        mesh_clearance(jaco7, q, Scene((Sphere((0.0, 0.0), 0.1),)))


def test_project_reports_the_mesh_clearance_of_each_answer(jaco7):
    from metriclearn import project
    from metriclearn.constraints import EndEffectorPosition
    from metriclearn.geometry.scene import SCENES

    q_start = jaco7.sample(3, gen(24))
    target = torch.tensor([[0.45, 0.1, 0.5], [0.3, -0.3, 0.3], [0.0, 0.4, 0.6]], dtype=torch.float64)
    metric = torch.eye(7, dtype=torch.float64)
    options = dict(collision_free=True, scene="bookshelf", n_starts=4, table_starts=2)
    checked = project(jaco7, metric, q_start, EndEffectorPosition(target), verify="mesh", **options)
    expected = mesh_clearance(jaco7, checked.q, SCENES["bookshelf"]()).distance
    assert torch.equal(checked.mesh_clearance, expected)
    plain = project(jaco7, metric, q_start, EndEffectorPosition(target), **options)
    assert torch.equal(plain.q, checked.q) and plain.mesh_clearance.isnan().all()
    with pytest.raises(MetricLearnError, match=r"verify = 'meshes'; expected one of \[None, 'mesh'\]"):
        project(jaco7, metric, q_start, EndEffectorPosition(target), verify="meshes")
