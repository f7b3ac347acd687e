"""Goals a robot can use: collision-free and branch-keeping projections, goal sets, scenes.

References are independent of the solver: planar3's analytic solution curve sampled densely
(with the obstacle's distance computed here), the KKT conditions with finite-difference
gradients, SciPy's SLSQP started at the answer, and the question generator's own filters.
"""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from scipy.optimize import minimize

import metriclearn
from metriclearn import MetricLearnError, questions
from metriclearn.constraints import EndEffectorPosition
from metriclearn.data import load_dataset
from metriclearn.geometry.scene import SCENES, Box, Scene, Sphere, dataset_scene
from metriclearn.projection import ProjectOptions, methods
from metriclearn.projection.contacts import CONTACT_MARGIN
from metriclearn.projection.problem import Problem
from metriclearn.projection.result import Status
from metriclearn.robots.branch import BRANCH_GAP, elbow_index, same_branch
from metriclearn.robots.jaco7 import JACO7_END_EFFECTOR, JACO7_JOINTS

from checks import gen, proxy_points, random_metrics

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def wrapped_cost(robot, M, q_start, q):
    z = robot.wrap(q - q_start)
    return (z @ M * z).sum(-1)


def curve_reference(
    robot,
    M,
    q_start,
    target,
    keep=lambda q: torch.ones(q.shape[:-1], dtype=torch.bool),
    samples=400_000,
    costly_keep=False,
):
    """The least cost over planar3's solution curve sampled at `samples` hand angles, then again at
    `samples` angles within three steps of the best one (a minimum at the straight elbow, where
    q(hand angle) has a square-root singularity, needs the finer step), of the points `keep` accepts.
    A `costly_keep` (a clearance) is asked of the points in order of cost, a chunk at a time, until one passes."""

    def best(phi):
        q, valid = robot.ik_curve(target, phi)
        q, valid = q.reshape(-1, 3), valid.reshape(-1)
        cost = torch.where(valid, wrapped_cost(robot, M, q_start, q), torch.inf)
        if not costly_keep:
            cost = torch.where(keep(q), cost, torch.inf)
            i = int(cost.argmin())
            return float(cost[i]), q[i], float(phi[i // 2])
        order = cost.argsort()
        for chunk in order[torch.isfinite(cost[order])].split(4096):
            kept = chunk[keep(q[chunk])]
            if len(kept):
                i = int(kept[0])
                return float(cost[i]), q[i], float(phi[i // 2])
        return math.inf, q[0], float(phi[0])

    step = 2 * math.pi / samples
    cost, q, phi = best(torch.linspace(-math.pi, math.pi, samples, dtype=torch.float64))
    if math.isfinite(cost):
        finer = best(torch.linspace(phi - 3 * step, phi + 3 * step, samples, dtype=torch.float64))
        if finer[0] < cost:
            cost, q = finer[0], finer[1]
    # The straight elbow in closed form (sampling cannot resolve a square root): a two-link arm
    # of lengths l1 + l2 and l3, elbow at pi (the upper branch) or a hair below (the lower one).
    (l1, l2, l3), r = robot.link_lengths, float(target.norm())
    bend = (r * r - (l1 + l2) ** 2 - l3 * l3) / (2 * (l1 + l2) * l3)
    if abs(bend) <= 1:
        for w in (math.acos(bend), -math.acos(bend)):
            shoulder = math.atan2(float(target[1]), float(target[0])) - math.atan2(
                l3 * math.sin(w), l1 + l2 + l3 * math.cos(w)
            )
            for elbow in (math.pi, math.pi - BRANCH_GAP):
                straight = torch.tensor([shoulder, elbow, math.pi + w], dtype=torch.float64)
                straight[0] = robot.wrap(straight)[0]
                if robot.within_limits(straight) and keep(straight[None])[0]:
                    c = float(wrapped_cost(robot, M, q_start, straight))
                    if c < cost:
                        cost, q = c, straight
    return cost, q


def sphere_clearance(robot, q, center, radius):
    """Each configuration's least capsule-to-sphere clearance, by the point-segment formula."""
    points, best = robot.points(q), None
    c = torch.tensor(center, dtype=torch.float64)
    for i0, i1, r in robot.capsules:
        a, b = points[..., i0, :], points[..., i1, :]
        t = (((c - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1)).clamp(0, 1)
        h = (a + t[..., None] * (b - a) - c).norm(dim=-1) - radius - r
        best = h if best is None else torch.minimum(best, h)
    return best


def kkt_residual(robot, M, q_start, q, target, rule, active_tol=1e-6):
    """min over multipliers (lambda free, mu >= 0 checked after) of |2Mz + A^T lambda - G^T mu| / |2Mz|, and mu.

    G: the active clearances' gradients, then the joint limits q reaches (q - lower >= 0, upper - q >= 0)."""
    z = robot.wrap(q - q_start)
    gradient = 2 * M @ z
    A = torch.autograd.functional.jacobian(robot.end_effector, q)
    h = rule.values(q)
    active = (h < active_tol).nonzero().squeeze(-1)
    eps = 1e-7
    G = torch.stack(
        [
            (rule.values(q + eps * e) - rule.values(q - eps * e)) / (2 * eps)
            for e in torch.eye(robot.dof, dtype=torch.float64)
        ],
        -1,
    )[active]
    eye = torch.eye(robot.dof, dtype=torch.float64)
    limited = ~robot.continuous
    at_lower, at_upper = limited & (q - robot.lower < active_tol), limited & (robot.upper - q < active_tol)
    G = torch.cat([G, eye[at_lower], -eye[at_upper]])
    basis = torch.cat([A.T, -G.T], 1)
    # Minimum-norm multipliers: two capsules touching an obstacle at their shared end are one contact
    # twice (equal gradients), and only the sum of their multipliers is determined.
    coef = torch.linalg.lstsq(basis, -gradient.unsqueeze(-1), rcond=1e-9, driver="gelsd").solution.squeeze(-1)
    residual = (gradient + basis @ coef).norm() / gradient.norm()
    return float(residual), coef[A.shape[0] :], len(active)


@pytest.fixture(scope="module")
def blocked(planar3):
    """A planar3 problem whose unconstrained optimum runs its forearm through a ball placed there."""
    M = torch.eye(3, dtype=torch.float64)
    start = torch.tensor([0.4, 2.2, 2.6], dtype=torch.float64)
    target = torch.tensor([1.1, 1.3], dtype=torch.float64)
    free = metriclearn.project(planar3, M, start, EndEffectorPosition(target))
    points = planar3.points(free.q)
    center = tuple(((points[1] + points[2]) / 2).tolist())
    return M, start, target, free, Sphere(center, 0.12, "ball")


def test_unconstrained_optimum_collides_and_the_goal_is_a_kkt_point(planar3, blocked):
    M, start, target, free, ball = blocked
    assert float(sphere_clearance(planar3, free.q, ball.center, ball.radius)) < -0.1
    goal = metriclearn.project(planar3, M, start, EndEffectorPosition(target), obstacles=[ball])
    assert bool(goal.feasible) and int(goal.status) == Status.FEASIBLE and goal.reasons == "feasible"
    assert float((planar3.end_effector(goal.q) - target).norm()) < 1e-9
    exact = float(sphere_clearance(planar3, goal.q, ball.center, ball.radius))
    assert 0 <= exact < 1e-6 and abs(float(goal.clearance) - exact) < 1e-12  # on the ball, outside it
    assert float(goal.cost) > float(free.cost)
    rule = ProjectOptions(obstacles=[ball]).clearance(planar3)
    residual, mu, n_active = kkt_residual(planar3, M, start, goal.q, target, rule)
    assert n_active == 1 and residual < 1e-6 and float(mu.min()) > 0  # stationary, the contact pushes back
    # The global collision-free optimum: the dense curve, the ball's distance computed here (with the
    # goal's contact margin, so that the costs compare).
    reference, _ = curve_reference(
        planar3,
        M,
        start,
        target,
        keep=lambda q: sphere_clearance(planar3, q, ball.center, ball.radius) >= CONTACT_MARGIN,
        costly_keep=True,
    )
    assert float(goal.cost) <= reference + 1e-9 and reference - float(goal.cost) < 1e-4


def capsules_lowest(robot, q):
    """The lowest point of every moving capsule of the collision proxy (the base link's stands on
    the table): its segment sampled at 41 points, each lowered by the radius, least over the capsules: (...)."""
    points, s = proxy_points(robot, q), torch.linspace(0, 1, 41, dtype=torch.float64)
    heights = [
        points[..., i, None, 2] + s * (points[..., j, None, 2] - points[..., i, None, 2]) - radius
        for (i, j, radius), link in zip(robot.proxy.capsules, robot.proxy.links)
        if link > 0
    ]
    return torch.cat(heights, -1).amin(-1)


def test_a_goal_whose_link_points_rule_answer_dips_a_capsule_into_the_table_gets_a_clear_kkt_goal(jaco7):
    """The table rule holds the capsules' surfaces above z = 0, not the link points: the old rule's
    answer (a jaco7 whose capsules are bare segments) holds the elbow on the table with the upper
    arm's capsule 45 mm into it; the new goal is clear of it, a KKT point, and costs more."""
    generator = gen(1)
    start = jaco7.sample(40, generator)[14]
    t = torch.rand(40, 3, generator=generator, dtype=torch.float64)[14]
    target = torch.stack([0.3 + 0.4 * t[0], -0.3 + 0.6 * t[1], 0.1 + 0.15 * t[2]])
    points_only = metriclearn.robots.Robot(
        "jaco7", JACO7_JOINTS, JACO7_END_EFFECTOR, 3, [(i, j, 0.0) for i, j, _ in jaco7.capsules], (), range(9)
    )
    M = torch.eye(7, dtype=torch.float64)
    old = metriclearn.project(points_only, M, start, EndEffectorPosition(target), scene="table")
    assert bool(old.feasible) and float(jaco7.points(old.q)[1:, 2].amin()) < 1e-6  # a link point on the table
    assert float(capsules_lowest(jaco7, old.q)) < -0.04  # and a capsule below it
    goal = metriclearn.project(jaco7, M, start, EndEffectorPosition(target), scene="table")
    assert bool(goal.feasible) and bool(goal.converged)
    assert float((jaco7.end_effector(goal.q) - target).norm()) < 1e-9
    assert 0 <= float(capsules_lowest(jaco7, goal.q)) < 1e-6  # resting on the table, not in it
    assert float(goal.cost) > float(old.cost)
    rule = ProjectOptions(scene="table").clearance(jaco7)
    residual, mu, n_active = kkt_residual(jaco7, M, start, goal.q, target, rule)
    assert n_active >= 1 and residual < 1e-6 and float(mu.min()) > 0  # the table pushes back


def test_a_margin_is_kept_by_the_held_contact(planar3, blocked):
    """margin=: the goal rests `margin` off the ball (its clearance, computed here, is the margin), a
    KKT point of the rule with the margin; the question filters refuse what is nearer than it."""
    M, start, target, _, ball = blocked
    goal = metriclearn.project(planar3, M, start, EndEffectorPosition(target), obstacles=[ball], margin=0.05)
    assert bool(goal.feasible) and float(goal.clearance) >= 0
    exact = float(sphere_clearance(planar3, goal.q, ball.center, ball.radius))
    assert 0.05 <= exact < 0.05 + 1e-6
    rule = ProjectOptions(obstacles=[ball], margin=0.05).clearance(planar3)
    residual, mu, n_active = kkt_residual(planar3, M, start, goal.q, target, rule)
    assert n_active == 1 and residual < 1e-6 and float(mu.min()) > 0
    scene = Scene((ball,))
    assert bool(questions.valid_pose(planar3, goal.q, scene, margin=0.05))
    assert not bool(questions.valid_pose(planar3, goal.q, scene, margin=0.06))
    with pytest.raises(MetricLearnError, match=r"project\(\): margin = -0.1; expected a finite clearance"):
        metriclearn.project(planar3, M, start, EndEffectorPosition(target), obstacles=[ball], margin=-0.1)


def bookshelf_problems(jaco7, count: int, seed: int):
    """The bookshelf, its collision rule (collision_free=True), up to `count` starts clear of it
    (of 400 sampled) and a book for each to reach."""
    shelf = SCENES["bookshelf"]()
    rule = ProjectOptions(collision_free=True, scene=shelf).clearance(jaco7)
    starts = jaco7.sample(400, gen(seed))
    starts = starts[~rule.collides(starts)][:count]
    books = torch.tensor(shelf.targets, dtype=torch.float64)
    return shelf, rule, starts, books[torch.arange(len(starts)) % len(books)]


def test_jaco7_goal_in_the_bookshelf_is_a_kkt_point_that_slsqp_cannot_improve(jaco7):
    shelf, rule, starts, target = bookshelf_problems(jaco7, 24, 7)
    M = random_metrics(len(starts), 7, seed=8)
    free = metriclearn.project(jaco7, M, starts, EndEffectorPosition(target))
    goal = metriclearn.project(jaco7, M, starts, EndEffectorPosition(target), collision_free=True, scene=shelf)
    assert goal.feasible.all() and (goal.clearance >= CONTACT_MARGIN / 2).all() and not rule.collides(goal.q).any()
    hit = rule.collides(free.q)
    assert hit.any()  # some unconstrained optima run into the shelf or the table
    assert (goal.cost[~hit] - free.cost[~hit]).abs().max() < 1e-9  # where they do not, nothing changes
    for i in hit.nonzero().squeeze(-1)[:4].tolist():
        residual, mu, _ = kkt_residual(jaco7, M[i], starts[i], goal.q[i], target[i], rule)
        assert residual < 1e-5 and (mu > -1e-8).all()  # stationary, no contact pulling the arm in
        # SLSQP from the answer, with the same constraints, finds nothing cheaper nearby.
        q0, Mi, si, ti = (x.numpy() for x in (goal.q[i], M[i], starts[i], target[i]))

        def cost(x, Mi=Mi, si=si):
            z = jaco7.wrap(torch.from_numpy(x - si)).numpy()
            return float(z @ Mi @ z)

        constraints = [
            {
                "type": "eq",
                "fun": lambda x, ti=ti: (jaco7.end_effector(torch.from_numpy(x)) - torch.from_numpy(ti)).numpy(),
            },
            # The same margin as the goal's contacts (CONTACT_MARGIN), so that costs compare.
            {
                "type": "ineq",
                "fun": lambda x: (
                    rule.selected(torch.from_numpy(x)[None], torch.arange(len(rule))[None])[0][0].numpy()
                    - CONTACT_MARGIN
                ),
            },
        ]
        bounds = [
            (lo, hi) if not c else (None, None)
            for lo, hi, c in zip(jaco7.lower.tolist(), jaco7.upper.tolist(), jaco7.continuous.tolist())
        ]
        better = minimize(
            cost, q0, method="SLSQP", bounds=bounds, constraints=constraints, options={"ftol": 1e-12, "maxiter": 200}
        )
        feasible = (
            np.abs(constraints[0]["fun"](better.x)).max() < 1e-8 and constraints[1]["fun"](better.x).min() >= -1e-12
        )
        assert not feasible or better.fun >= float(goal.cost[i]) - 1e-7


def test_keep_branch_never_flips_the_elbow_and_finds_the_branch_optimum(planar3, jaco7):
    # An expensive shoulder flips the elbow of many planar3 goals (docs/analysis.md).
    M = torch.diag(torch.tensor([30.0, 1.0, 1.0], dtype=torch.float64))
    starts = planar3.sample(300, gen(9))
    targets = planar3.end_effector(planar3.sample(300, gen(10)))
    free = metriclearn.project(planar3, M, starts, EndEffectorPosition(targets))
    kept = metriclearn.project(planar3, M, starts, EndEffectorPosition(targets), keep_branch=True)
    flipped = ~same_branch(planar3, starts, free.q)
    assert flipped.float().mean() > 0.1
    assert same_branch(planar3, starts, kept.q)[kept.feasible].all()
    assert (kept.cost[~flipped & kept.feasible] - free.cost[~flipped & kept.feasible]).abs().max() < 1e-9
    for i in flipped.nonzero().squeeze(-1)[:8].tolist():
        reference, _ = curve_reference(
            planar3, M, starts[i], targets[i], keep=lambda q, s=starts[i]: same_branch(planar3, s, q)
        )
        assert bool(kept.feasible[i]) == math.isfinite(reference)
        if math.isfinite(reference):
            assert abs(float(kept.cost[i]) - reference) <= 1e-8 * max(
                1.0, reference
            )  # the bound lies 1e-9 rad inside pi
    starts7 = jaco7.sample(60, gen(11))
    targets7 = jaco7.end_effector(jaco7.sample(60, gen(12)))
    kept7 = metriclearn.project(
        jaco7, random_metrics(60, 7, seed=13), starts7, EndEffectorPosition(targets7), keep_branch=True
    )
    assert kept7.feasible.float().mean() > 0.9
    assert same_branch(jaco7, starts7, kept7.q)[kept7.feasible].all()
    assert elbow_index(jaco7) == 3 and elbow_index(planar3) == 1


def test_a_goal_set_takes_the_cheaper_constraint(planar3):
    M = random_metrics(40, 3, seed=14)
    starts = planar3.sample(40, gen(15))
    a, b = (planar3.end_effector(planar3.sample(40, gen(s))) for s in (16, 17))
    first = metriclearn.project(planar3, M, starts, EndEffectorPosition(a))
    second = metriclearn.project(planar3, M, starts, EndEffectorPosition(b))
    both = metriclearn.project(planar3, M, starts, [EndEffectorPosition(a), EndEffectorPosition(b)])
    expected = torch.where(second.cost < first.cost, 1, 0)
    assert torch.equal(both.goal, expected) and 0 < int(expected.sum()) < 40
    assert torch.equal(both.cost, torch.minimum(first.cost, second.cost))
    assert torch.equal(both.q, torch.where(expected.bool()[:, None], second.q, first.q))
    one = metriclearn.project(
        planar3, M[0], starts[0], [EndEffectorPosition(a[0]), EndEffectorPosition(b[0])]
    )  # unbatched
    assert one.goal.shape == () and int(one.goal) == int(expected[0]) and torch.equal(one.q, both.q[0])
    with pytest.raises(MetricLearnError, match=r"a goal set needs at least one constraint"):
        metriclearn.project(planar3, M, starts, [])


def test_an_obstacle_enclosing_the_workspace_gives_infeasible_goals(planar3, jaco7):
    for robot, cage in (
        (planar3, Sphere((0.0, 0.0), 5.0, "cage")),
        (jaco7, Box((0.0, 0.0, 0.5), (3.0, 3.0, 3.0), name="cage")),
    ):
        starts = robot.sample(5, gen(18))
        targets = robot.end_effector(robot.sample(5, gen(19)))
        goal = metriclearn.project(
            robot, torch.eye(robot.dof, dtype=torch.float64), starts, EndEffectorPosition(targets), obstacles=[cage]
        )
        assert not goal.feasible.any() and (goal.status == Status.COLLIDING).all()
        assert (goal.clearance < 0).all() and all("collides" in text for text in goal.reasons)


def test_project_rejects_bad_collision_options(planar3):
    args = (
        planar3,
        torch.eye(3, dtype=torch.float64),
        torch.tensor([0.0, 2.0, 3.0], dtype=torch.float64),
        EndEffectorPosition([1.0, 0.5]),
    )
    with pytest.raises(MetricLearnError, match=r"project\(\): collision_free = 'yes'; expected True or False"):
        metriclearn.project(*args, collision_free="yes")
    with pytest.raises(
        MetricLearnError, match=r"project\(\): obstacles\[0\] = 1; expected a metriclearn.geometry.scene.Sphere or Box"
    ):
        metriclearn.project(*args, obstacles=[1])
    with pytest.raises(MetricLearnError, match=r"unknown scene 'kitchen'"):
        metriclearn.project(*args, scene="kitchen")
    with pytest.raises(MetricLearnError, match=r"obstacles\[0\] \('ball'\) is 3-D; expected 2-D"):
        metriclearn.project(*args, obstacles=[Sphere((0.0, 0.0, 0.0), 1.0, "ball")])
    with pytest.raises(MetricLearnError, match=r"method 'curve' takes no collision constraints or keep_branch"):
        metriclearn.project(*args, keep_branch=True, method="curve")


@pytest.mark.parametrize("name", ["planar3_sim", "jaco7_sim"])
def test_queries_and_projection_agree_on_every_shipped_choice(name):
    data = load_dataset(DATASETS / name)
    robot = metriclearn.robots.load(data.robot)
    scene = dataset_scene(data.metadata, robot)
    starts = torch.tensor(data.questions[[f"start_{j}" for j in robot.joint_names]].to_numpy())
    choices = torch.stack(
        [torch.tensor(data.questions[[f"choice{c}_{j}" for j in robot.joint_names]].to_numpy()) for c in range(data.m)],
        1,
    )
    by_queries = ~questions.admissible(robot, starts[:, None], choices, scene)
    by_projection = ProjectOptions(collision_free=True, scene=scene).clearance(robot).collides(choices)
    assert torch.equal(by_projection, ~questions.valid_pose(robot, choices, scene))
    assert not by_queries.any() and not by_projection.any()  # every shipped choice passed the filters
    targets = torch.tensor(
        data.questions[[c for c in ("target_x", "target_y", "target_z")[: robot.workspace_dim]]].to_numpy()
    )
    goal = metriclearn.project(
        robot,
        torch.eye(robot.dof, dtype=torch.float64),
        starts,
        EndEffectorPosition(targets),
        collision_free=True,
        scene=scene,
        keep_branch=True,
    )
    assert goal.feasible.all()
    assert questions.admissible(robot, starts, goal.q, scene).all()  # the goal would be an admissible choice


def test_a_dataset_stores_its_scene(tmp_path, planar3, planar3_dataset):
    folder = tmp_path / "with_scene"
    folder.mkdir()
    for file in ("questions.csv", "responses.csv"):
        (folder / file).write_bytes((planar3_dataset / file).read_bytes())
    metadata = yaml.safe_load((planar3_dataset / "metadata.yaml").read_text())
    ball = Scene((Sphere((2.0, 2.0), 0.1, "lamp"),))
    metadata["scene"] = ball.to_dict()
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    data = load_dataset(folder)
    assert dataset_scene(data.metadata, planar3) == ball
    metadata["scene"] = {"obstacles": [{"sphere": {"center": [0.0, 0.0, 0.0], "radius": 1.0}}]}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    with pytest.raises(MetricLearnError, match=r"metadata.yaml.*'scene'.*is 3-D; expected 2-D"):
        load_dataset(folder)


def test_problems_whose_cheapest_minimum_collides_get_more_starts(jaco7):
    """The collision-free search's extra starts (`methods._search_touched`): TOUCHED_STARTS more
    places for exactly the problems whose cheapest minimum collides, refined onto the target."""
    shelf, rule, starts, target = bookshelf_problems(jaco7, 12, 31)
    problem = Problem.build(
        jaco7, random_metrics(len(starts), 7, 32), starts, EndEffectorPosition(target), torch.Size([len(starts)]), rule
    )
    options = ProjectOptions()
    found, present = methods.multistart(problem, options, gen(33))
    n, k = present.shape
    cost = torch.where(found.feasible, found.cost, torch.inf).view(n, k)
    cheapest = found.q.view(n, k, -1)[torch.arange(n), cost.argmin(-1)]
    touched = torch.isfinite(cost.amin(-1)) & rule.collides(cheapest)
    assert 0 < int(touched.sum()) < n
    more, wider = methods._search_touched(problem, found, present, options, gen(34))
    assert wider.shape == (n, k + methods.TOUCHED_STARTS)
    assert (
        torch.equal(wider[:, :k], present) and torch.equal(wider[:, k:].any(-1), touched) and wider[touched, k:].all()
    )
    extra = torch.where(more.feasible, more.cost, torch.inf).view(n, -1)[:, k:]
    assert torch.isfinite(extra[touched]).any(-1).all() and torch.isinf(extra[~touched]).all()
    reached = (jaco7.end_effector(more.q.view(n, -1, 7)[:, k:]) - target[:, None]).norm(dim=-1)
    assert (reached[torch.isfinite(extra)] < 1e-9).all()
    assert torch.equal(more.q.view(n, -1, 7)[:, :k], found.q.view(n, k, 7))
