"""Collision geometry: link points, capsule and obstacle distances, the scene's YAML form.

Every distance is checked against an independent computation: autograd through the
pytorch-kinematics chain for the link points, finite differences for the clearances'
Jacobians, dense sampling along the segment for boxes (and, where a segment pierces a box,
sampled separating directions), closed forms for spheres.
"""

import math

import pytest
import torch

from metriclearn import MetricLearnError
from metriclearn.constraints.clearance import Clearance
from metriclearn.geometry.capsules import capsules_collide
from metriclearn.geometry.inequality import Inequality
from metriclearn.geometry.obstacle_distances import boxes_segment_clearance, pack_boxes
from metriclearn.geometry.scene import SCENES, Box, Scene, Sphere
from metriclearn.robots.link_points import link_points

from checks import assert_close, autograd_jacobian, gen, proxy_points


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
            hessian = torch.autograd.functional.hessian(lambda x, p=p: robot.points(x)[p] @ w, q[row])
            curvature = links.curvature(torch.tensor([row]), torch.tensor([p]), w[None])[0]
            assert_close(curvature, hessian, atol=1e-12)


def scene_with_everything(dim: int) -> Scene:
    if dim == 3:
        extra = (
            Sphere((0.3, 0.3, 0.5), 0.1, "ball"),
            Box.oriented((-0.3, 0.2, 0.4), (0.1, 0.2, 0.05), rpy=(0.3, -0.2, 0.9), name="tilted"),
        )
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


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_obstacle_clearance_curvature_matches_finite_differences(name, planar3, jaco7):
    """d2h/dq2 of the obstacles' and the floor's clearances (what the contacts' Newton steps use):
    the points' curvature, the normal's turning at a sphere and at a box's edge or corner, and
    the nearest point sliding along the segment, against central differences of the exact
    Jacobian, wherever h is twice differentiable (one-sided differences agree)."""
    robot = {"planar3": planar3, "jaco7": jaco7}[name]
    rule = Clearance(robot, scene_with_everything(robot.workspace_dim), self_collision=False)
    # jaco7's proxy has many more rows per configuration than planar3 (1,402 against 27): fewer
    # configurations, still over 10^5 rows
    q = robot.sample(600 if name == "planar3" else 100, gen(11))
    every = torch.arange(len(rule.contact_names)).expand(len(q), -1)  # the end rows too
    h, dh, d2h = rule.selected(q, every, second_order=True)
    eps, checked = 1e-6, 0
    for i in range(robot.dof):
        step = torch.zeros(robot.dof, dtype=torch.float64)
        step[i] = eps
        forward = (rule.selected(q + step, every)[1] - dh) / eps
        backward = (dh - rule.selected(q - step, every)[1]) / eps
        smooth = ((forward - backward).abs().amax(-1) < 1e-4) & (h > 1e-3)
        assert_close(d2h[..., i, :][smooth], ((forward + backward) / 2)[smooth], atol=2e-5)
        checked += int(smooth.sum())
    assert checked > 0.5 * robot.dof * h.numel()


def every_row_everywhere(robot, count: int, seed: int):
    """The robot in `scene_with_everything`: the scene, its rule, `count` sampled configurations
    and every inequality's index for each (N, K)."""
    scene = scene_with_everything(robot.workspace_dim)
    rule = Clearance(robot, scene)
    q = robot.sample(count, gen(seed))
    return robot, scene, rule, q, torch.arange(len(rule)).expand(len(q), -1)


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_end_rows_are_the_capsule_ends_distances_to_each_box(name, planar3, jaco7):
    """An end row is the end's signed distance to its box (the box's own `signed_distance`) minus
    the capsule's radius, never below the capsule's row, with the finite differences' Jacobian;
    two capsules of one radius that share an end share its row."""
    robot, scene, rule, q, rows = every_row_everywhere({"planar3": planar3, "jaco7": jaco7}[name], 300, 12)
    k = len(rule)
    ends = rule._pieces.ends[rows]  # (N, K, 2): each row's two end rows, -1 where it has none
    boxes = [o for o in scene.obstacles if isinstance(o, Box)]
    is_box = [n.split(": capsule ")[0] in {b.name for b in boxes} for n in rule.names]
    assert ((ends[0] >= 0).all(-1) == torch.tensor(is_box)).all() and (ends[0] >= k).all(-1).sum() == sum(is_box)
    points = proxy_points(robot, q)
    h, dh = rule.selected(q, ends.flatten(1))
    h, dh = h.view(len(q), k, 2), dh.view(len(q), k, 2, robot.dof)
    for row in torch.tensor(is_box).nonzero().flatten().tolist():
        box = boxes[[b.name for b in boxes].index(rule.names[row].split(": capsule ")[0])]
        start, end, radius = robot.proxy.capsules[int(rule.names[row].rsplit(" ", 1)[1])]
        for e, p in enumerate((start, end)):
            assert_close(h[:, row, e], box.signed_distance(points[:, p]) - radius, atol=1e-14)
    values = rule.values(q)
    box_rows = torch.tensor(is_box)
    assert (h[:, box_rows] >= values[:, box_rows, None] - 1e-15).all()
    eps = 1e-6
    for i in range(robot.dof):
        step = torch.zeros(robot.dof, dtype=torch.float64)
        step[i] = eps
        fd = ((rule.values_of(q + step, ends.flatten(1)) - rule.values_of(q - step, ends.flatten(1))) / (2 * eps)).view(
            len(q), k, 2
        )
        smooth = (h > 1e-4)[:, box_rows]  # outside the box, where its distance is smooth
        assert_close(dh[..., i][:, box_rows][smooth], fd[:, box_rows][smooth], atol=1e-7)
    if name == "jaco7":  # the proxy's capsules each have their own two ends: no end row is shared
        shelf = [row for row, n in enumerate(rule.names) if n.startswith("shelf bottom: capsule")]
        assert len(torch.unique(ends[0, shelf])) == 2 * len(shelf)


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_edge_rows_are_the_capsules_distances_to_each_box_edge(name, planar3, jaco7):
    """An edge row is the capsule's distance to one edge of its box (a corner in 2-D) minus its
    radius: never below the capsule's row (the edge is on the box), the edges on the boxes'
    surfaces, and the Jacobian that of finite differences."""
    robot, scene, rule, q, rows = every_row_everywhere({"planar3": planar3, "jaco7": jaco7}[name], 200, 14)
    dim = robot.workspace_dim
    boxes = [o for o in scene.obstacles if isinstance(o, Box)]
    for b, box in enumerate(boxes):
        edges = rule._pieces.edges[b]  # (F, 2, k)
        assert len(edges) == (12 if dim == 3 else 4)
        assert_close(
            box.signed_distance(edges.reshape(-1, dim)), torch.zeros(2 * len(edges), dtype=torch.float64), atol=1e-12
        )
        middle = box.signed_distance(edges.mean(1))
        assert_close(middle, torch.zeros_like(middle), atol=1e-12)  # along the surface: an edge, not a diagonal
    edge_rows = torch.tensor([i for i, n in enumerate(rule.contact_names) if " edge " in n])
    owner = torch.tensor([rule.names.index(rule.contact_names[i].rsplit(" edge ", 1)[0]) for i in edge_rows.tolist()])
    index = edge_rows.expand(len(q), -1)
    h, dh = rule.selected(q, index)
    assert (h >= rule.values_of(q, owner.expand(len(q), -1)) - 1e-15).all()
    eps = 1e-6
    for i in range(robot.dof):
        step = torch.zeros(robot.dof, dtype=torch.float64)
        step[i] = eps
        fd = (rule.values_of(q + step, index) - rule.values_of(q - step, index)) / (2 * eps)
        smooth = h > 1e-4
        assert_close(dh[..., i][smooth], fd[smooth], atol=1e-7)


@pytest.mark.parametrize("name", ["planar3", "jaco7"])
def test_pieces_hold_the_end_or_edge_where_the_capsules_distance_is_met(name, planar3, jaco7):
    """`pieces` replaces a capsule-box row by an end's or an edge's row only where that piece is
    where the capsule's distance is met: the same value and gradient. Where sampling along the
    segment finds the nearest point inside it (apart), never by an end's row."""
    # jaco7: 200 configurations, its 91 capsule-box rows each sampled at 2001 points along the segment (the cost); they
    # still map about 17000 rows to an end, 600 to an edge and find about 800 nearest points inside (the bounds: 100, 20, 20)
    count = 400 if name == "planar3" else 200
    robot, scene, rule, q, rows = every_row_everywhere({"planar3": planar3, "jaco7": jaco7}[name], count, 13)
    mapped = rule.pieces(q, rows)
    h, dh = rule.selected(q, rows)
    hm, dhm = rule.selected(q, mapped)
    changed = mapped != rows
    kind = rule._table[:, 0]
    assert (kind[mapped[changed]] == Inequality.BOX_END).sum() > 100 and (
        kind[mapped[changed]] == Inequality.BOX_EDGE
    ).sum() > 20
    assert_close(hm[changed], h[changed], atol=1e-12)
    assert_close(dhm[changed], dh[changed], atol=1e-9)
    boxes = {b.name: b for b in scene.obstacles if isinstance(b, Box)}
    points, grid, inside = proxy_points(robot, q), torch.linspace(0, 1, 2001, dtype=torch.float64), 0
    for row, name_ in enumerate(rule.names):
        if name_.split(": capsule ")[0] not in boxes:
            continue
        start, end, _ = robot.proxy.capsules[int(name_.rsplit(" ", 1)[1])]
        a, b = points[:, start], points[:, end]
        along = boxes[name_.split(": capsule ")[0]].signed_distance(a[:, None] + grid[None, :, None] * (b - a)[:, None])
        nearest = along.argmin(-1)
        interior = (
            (along.amin(-1) > 1e-6)
            & (nearest > 20)
            & (nearest < len(grid) - 21)
            & (along[:, [0, -1]].amin(-1) > along.amin(-1) + 1e-6)
        )
        assert (kind[mapped[interior, row]] != Inequality.BOX_END).all()
        inside += int(interior.sum())
    assert inside > 20


def test_self_collision_and_floor_are_the_robots_rules(jaco7):
    rule = Clearance(jaco7, SCENES["table"]())
    q = jaco7.sample(3000, gen(3))
    h = rule.values(q)
    proxy = jaco7.proxy
    pairs = len(proxy.pairs)
    points = proxy_points(jaco7, q)
    assert torch.equal((h[:, :pairs] < 0).any(-1), capsules_collide(points, proxy.capsules, proxy.pairs))
    # The table holds every capsule's surface above z = 0: its segment's points, each lowered by
    # the radius, sampled along it (the base link's capsule stands on the table: the mount, no rows).
    s = torch.linspace(0, 1, 41, dtype=torch.float64)
    lowest = []
    for (i, j, radius), link in zip(proxy.capsules, proxy.links):
        if link == 0:
            continue
        z = points[:, i, None, 2] + s * (points[:, j, None, 2] - points[:, i, None, 2])
        lowest.append(z.amin(-1) - radius)
    below = torch.stack(lowest, -1) < 0
    assert torch.equal((h[:, pairs:] < 0).any(-1), below.any(-1))
    # The old rule (link points above z = 0) misses capsules that dip into the table.
    assert (below.any(-1) & ~(jaco7.points(q)[..., 1:, 2] < 0).any(-1)).sum() > 50
    assert 0.05 < float(rule.collides(q).double().mean()) < 0.95  # both outcomes occur


def test_the_margin_is_kept_by_every_inequality(jaco7):
    """margin= lowers every h_k (the end and edge rows too) by the margin, Jacobians unchanged;
    a negative or non-finite margin is refused by name."""
    scene = scene_with_everything(3)
    plain, kept = Clearance(jaco7, scene), Clearance(jaco7, scene, margin=0.02)
    q = jaco7.sample(200, gen(5))
    index = torch.arange(len(plain.contact_names)).expand(len(q), -1)
    (h0, j0), (h1, j1) = plain.selected(q, index), kept.selected(q, index)
    torch.testing.assert_close(h1, h0 - 0.02, rtol=0, atol=1e-15)
    torch.testing.assert_close(j1, j0, rtol=0, atol=0)
    # The pruned evaluation keeps the margin too: it agrees with the exact one near contact.
    near = h1[:, : len(kept)] < 0.05
    torch.testing.assert_close(kept.values(q)[near], h1[:, : len(kept)][near], rtol=0, atol=1e-15)
    for bad in (-0.01, float("nan"), True):
        with pytest.raises(MetricLearnError, match=r"margin = .*expected a finite clearance in metres >= 0"):
            Clearance(jaco7, scene, margin=bad)


def test_exact_clearance_and_the_pruned_one_agree_near_contact(jaco7):
    rule = Clearance(jaco7, scene_with_everything(3))
    q = jaco7.sample(2000, gen(4))
    pruned = rule.values(q)
    exact = rule.selected(q, torch.arange(len(rule)).expand(len(q), -1))[0]
    near = exact < 0.05
    assert_close(pruned[near], exact[near], atol=0.0)
    assert (pruned[~near] >= 0.05).all() and (pruned <= exact + 1e-15).all()  # a lower bound where pruned
    assert_close(rule(q), exact.amin(-1), atol=0.0)


def random_boxes_and_segments(dim: int, seed: int, count: int = 300):
    """Four oriented boxes and `count` segments, a third of them through a point of a box (pierced,
    off its centre: through the centre, pushing either way out is as short, a kink)."""
    g = gen(seed)
    boxes = [
        Box.oriented(
            torch.randn(dim, generator=g).tolist(),
            (torch.rand(dim, generator=g) * 0.5 + 0.01).tolist(),
            **({"angle": 0.3 * i} if dim == 2 else {"rpy": (0.1 * i, 0.5, -0.3)}),
        )
        for i in range(4)
    ]
    index = torch.randint(0, len(boxes), (count,), generator=g)
    a = torch.randn(count, dim, generator=g, dtype=torch.float64) * 0.8
    b = a + torch.randn(count, dim, generator=g, dtype=torch.float64) * 0.7
    through = torch.arange(count) % 3 == 0
    inner = [
        torch.tensor(boxes[i].center, dtype=torch.float64)
        + torch.tensor(boxes[i].matrix(), dtype=torch.float64)
        @ (
            torch.tensor(boxes[i].half_extents, dtype=torch.float64)
            * (torch.rand(dim, generator=g, dtype=torch.float64) - 0.5)
        )
        for i in index.tolist()
    ]
    inner = torch.stack(inner)
    a[through], b[through] = inner[through] + (a - b)[through] / 2, inner[through] + (b - a)[through] / 2
    return boxes, index, a, b


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_box_distance_is_the_least_along_a_segment_apart(dim):
    boxes, index, a, b = random_boxes_and_segments(dim, 5)
    distance, grad_a, grad_b, *_ = boxes_segment_clearance(a, b, index, *pack_boxes(boxes, a))
    normal = grad_a + grad_b
    s = grad_b.norm(dim=-1) / normal.norm(dim=-1)  # the nearest point's parameter: the gradients are (1 - s) n and s n
    grid = torch.linspace(0, 1, 4001, dtype=torch.float64)
    apart = 0
    for j, i in enumerate(index.tolist()):
        sampled = boxes[i].signed_distance(a[j] + grid[:, None] * (b[j] - a[j]))
        if sampled.min() <= 0:
            continue
        apart += 1
        assert float(distance[j]) <= float(sampled.min()) + 1e-12  # nothing along the segment is nearer
        assert float(distance[j]) >= float(sampled.min()) - 1e-3 * float((b[j] - a[j]).norm())  # within the grid's step
        assert_close(boxes[i].signed_distance(a[j] + s[j] * (b[j] - a[j])), distance[j], atol=1e-14)
    assert apart > 100
    assert_close(normal.norm(dim=-1), torch.ones(len(a), dtype=torch.float64), atol=1e-12)  # pierced ones too


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_box_penetration_is_the_shortest_separating_translation(dim):
    """Where a segment meets a box its clearance is minus the penetration depth: the translation
    along the normal by that much leaves them touching, and no direction (20,000 sampled)
    separates them with less."""
    boxes, index, a, b = random_boxes_and_segments(dim, 6)
    distance, grad_a, grad_b, *_ = boxes_segment_clearance(a, b, index, *pack_boxes(boxes, a))
    normal = grad_a + grad_b  # a translation's derivative
    grid = torch.linspace(0, 1, 4001, dtype=torch.float64)
    directions = torch.randn(20000, dim, generator=gen(7), dtype=torch.float64)
    directions = directions / directions.norm(dim=-1, keepdim=True)
    met = 0
    for j, i in enumerate(index.tolist()):
        box = boxes[i]
        if boxes[i].signed_distance(a[j] + grid[:, None] * (b[j] - a[j])).min() > 0:
            continue
        met += 1
        depth = -float(distance[j])
        assert depth >= 0
        rotation, center = (
            torch.tensor(box.matrix(), dtype=torch.float64),
            torch.tensor(box.center, dtype=torch.float64),
        )
        reach = ((directions @ rotation).abs() * torch.tensor(box.half_extents, dtype=torch.float64)).sum(-1)
        needed = (
            reach + directions @ center - torch.minimum(directions @ a[j], directions @ b[j])
        )  # to separate along each direction
        assert depth <= float(needed.min()) + 1e-12
        moved = a[j] + (depth + 1e-9) * normal[j] + grid[:, None] * (b[j] - a[j])
        assert 0 < float(box.signed_distance(moved).min()) < 1e-3 * float((b[j] - a[j]).norm()) + 1e-8
    assert met > 90


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_box_clearance_gradient_matches_finite_differences(dim):
    """d distance / da and / db, apart and pierced alike (a pierced segment's separating axis
    turning with it included), wherever the distance is differentiable (one-sided differences agree)."""
    boxes, index, a, b = random_boxes_and_segments(dim, 8)
    packed = pack_boxes(boxes, a)
    distance, grad_a, grad_b, *_ = boxes_segment_clearance(a, b, index, *packed)
    eps, checked, pierced = 1e-6, 0, 0
    for which, grad in ((0, grad_a), (1, grad_b)):
        for k in range(dim):
            step = torch.zeros(dim, dtype=torch.float64)
            step[k] = eps

            def moved(sign: float, which=which, step=step) -> torch.Tensor:
                ends = (a + sign * step, b) if which == 0 else (a, b + sign * step)
                return boxes_segment_clearance(*ends, index, *packed)[0]

            forward, backward = (moved(1.0) - distance) / eps, (distance - moved(-1.0)) / eps
            smooth = (forward - backward).abs() < 1e-5
            assert_close(grad[:, k][smooth], ((forward + backward) / 2)[smooth], atol=1e-6)
            checked += int(smooth.sum())
            pierced += int((smooth & (distance < 0)).sum())
    assert checked > 0.9 * 2 * dim * len(a) and pierced > 0.2 * 2 * dim * len(a)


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
    with pytest.raises(
        MetricLearnError, match=r"scene: unknown scene 'kitchen'; expected one of \['bookshelf', 'table'\]"
    ):
        Scene.from_dict("kitchen")
    with pytest.raises(MetricLearnError, match=r"scene.obstacles\[0\] = \{'cone': 1\}; expected \{sphere"):
        Scene.from_dict({"obstacles": [{"cone": 1}]})
    with pytest.raises(
        MetricLearnError, match=r"scene.obstacles\[0\].box.half_extents = None; expected a list of numbers"
    ):
        Scene.from_dict({"obstacles": [{"box": {"center": [0, 0, 0]}}]})
    with pytest.raises(MetricLearnError, match=r"rotation .* expected a 3x3 rotation matrix"):
        Scene.from_dict(
            {
                "obstacles": [
                    {
                        "box": {
                            "center": [0, 0, 0],
                            "half_extents": [1, 1, 1],
                            "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]],
                        }
                    }
                ]
            }
        )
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
