"""The collision-free refinement's moving parts: which contacts are constraints when, and what
the SQP hands its revision.

The rows are compared with `Clearance.selected` (itself checked against finite differences in
test_clearance); the refused trial points with the guard that refused them.
"""

import math

import torch

from metriclearn import project
from metriclearn.constraints import EndEffectorPosition
from metriclearn.constraints.clearance import Clearance
from metriclearn.geometry.scene import Scene, Sphere
from metriclearn.projection import line_search
from metriclearn.projection.contacts import CONTACT_MARGIN, LIFT_OFF, Contacts
from metriclearn.projection.problem import Problem
from metriclearn.projection.refinement import Revision
from metriclearn.projection.restoration import RESIDUAL_TOL, restore, retract
from metriclearn.projection.sqp import refine

from checks import assert_close, gen


def two_balls(planar3):
    """A planar3 configuration, a ball its forearm pierces and one clear of it by 2 cm; the
    clearance rule and the indices of the forearm's two clearances."""
    q = torch.tensor([[0.3, 1.9, 2.4]], dtype=torch.float64)
    a, b = planar3.points(q)[0, 1], planar3.points(q)[0, 2]
    forearm = next(c for c, (i0, i1, _) in enumerate(planar3.capsules) if (i0, i1) == (1, 2))
    radius = planar3.capsules[forearm][2]
    normal = torch.stack([-(b - a)[1], (b - a)[0]]) / (b - a).norm()
    middle = (a + b) / 2
    pierced = Sphere(tuple(middle.tolist()), 0.1, "pierced")
    apart = Sphere(tuple((middle + (0.1 + radius + 0.02) * normal).tolist()), 0.1, "apart")
    rule = Clearance(planar3, Scene(obstacles=(pierced, apart), floor=False), self_collision=False)
    return q, rule, rule.names.index(f"pierced: capsule {forearm}"), rule.names.index(f"apart: capsule {forearm}")


def test_a_push_holds_the_fresh_contact_exactly_and_the_others_one_sided(planar3):
    q, rule, inside, outside = two_balls(planar3)
    h = rule.values(q)[0]
    assert h[inside] < 0 and abs(float(h[outside]) - 0.02) < 1e-12
    task = EndEffectorPosition(planar3.end_effector(q))
    slots = torch.tensor([[inside, outside]])
    exact, rows = rule.selected(q, slots)
    r = task.size(planar3)

    def linearized(fresh, pushing):
        contacts = Contacts(task, slots, rule, torch.tensor([fresh]), pushing)
        lin = contacts.linearize(planar3, q)
        return lin.residual[0, r:], lin.jacobian[0, r:]

    # The iterations: a contact at or below its margin is an equality, one lifted off is no row.
    residual, jacobian = linearized([False, False], pushing=False)
    assert_close(residual[0], exact[0, 0] - CONTACT_MARGIN, atol=0)
    assert_close(jacobian[0], rows[0, 0], atol=0)
    assert float(residual[1]) == 0 and not jacobian[1].any() and exact[0, 1] - CONTACT_MARGIN > LIFT_OFF
    # A push: old contacts one-sided (the violated one pushed, the clear one free to stay off) ...
    residual, jacobian = linearized([False, False], pushing=True)
    assert_close(jacobian[0], rows[0, 0], atol=0)
    assert float(residual[1]) == 0 and not jacobian[1].any()
    # ... the fresh one brought onto its margin from either side.
    residual, jacobian = linearized([False, True], pushing=True)
    assert_close(residual[1], exact[0, 1] - CONTACT_MARGIN, atol=0)
    assert_close(jacobian[1], rows[0, 1], atol=0)
    # The restoration form is the pushing one of the same contacts.
    relaxed = Contacts(task, slots, rule, torch.tensor([[False, True]])).restoring()
    assert relaxed.pushing and relaxed.slots is slots


def guarded_problem(planar3):
    """24 planar3 problems, a guard that keeps each row's cost above the midpoint between its
    restored start's and its minimum's, and that floor (24,)."""
    starts = planar3.sample(24, gen(4))
    target = planar3.end_effector(planar3.sample(24, gen(5)))
    problem = Problem.build(
        planar3, torch.eye(3, dtype=torch.float64), starts, EndEffectorPosition(target), torch.Size([24])
    )
    free = refine(problem, starts, max_iter=60)
    restored = restore(problem, problem.lift(starts), weighted=True, max_iter=200, damping=1e-3, tol=RESIDUAL_TOL)[0]
    floor = free.cost + 0.5 * (problem.cost(restored) - free.cost)

    def guard(part, z):
        # part's rows are rows of `problem`, found by their start (the starts are distinct).
        row = (part.q_start.unsqueeze(1) == starts.unsqueeze(0)).all(-1).to(torch.int8).argmax(-1)
        return part.cost(z) >= floor[row]

    return problem, starts, guard, floor


def test_refine_hands_revise_the_trial_point_its_guard_refused(planar3):
    problem, starts, guard, floor = guarded_problem(planar3)
    seen = []

    def revise(rows, z, converged, refused):
        seen.append((rows.clone(), z.clone(), converged.clone(), refused.clone()))
        return Revision(torch.zeros_like(converged), torch.ones_like(converged), problem)

    refine(problem, starts, max_iter=60, guard=guard, revise=revise)
    rows, z, converged, refused = (torch.cat(x) for x in zip(*seen))
    hit = torch.isfinite(refused).all(-1)
    assert hit.sum() >= 20 and (hit | converged).all()  # a row stops where refused, or at its minimum
    assert (problem.take(rows[hit]).cost(refused[hit]) < floor[rows[hit]]).all()  # what the guard refused ...
    assert (problem.take(rows).cost(z) >= floor[rows]).all()  # ... and where the rows stopped, allowed
    assert not converged[hit].any()


def counted_projection(planar3, together, monkeypatch):
    """planar3's collision-free goals around a ball by the elbow with TOGETHER = together: the
    answers and the sizes of the line search's retractions."""
    monkeypatch.setattr(line_search, "TOGETHER", together)
    calls = []

    def counted(*args, **kwargs):
        calls.append(len(args[1]))
        return retract(*args, **kwargs)

    monkeypatch.setattr(line_search, "retract", counted)
    starts = torch.tensor([[0.0, 2.0, 2.5]], dtype=torch.float64) + 0.3 * torch.rand(12, 3, generator=gen(8))
    targets = torch.tensor([[1.2, 1.2]], dtype=torch.float64) + 0.1 * torch.rand(12, 2, generator=gen(9))
    wall = Sphere((0.8, 0.9), 0.25)
    found = project(planar3, torch.eye(3, dtype=torch.float64), starts, EndEffectorPosition(targets), obstacles=[wall])
    return found, calls


def test_the_line_search_decides_as_round_by_round_when_its_rounds_are_retracted_together(planar3, monkeypatch):
    # TOGETHER = 0: every backtracking round in its own retraction (the schedule the batched
    # rounds must reproduce), against the default, where few rows' rounds share calls.
    default = line_search.TOGETHER
    alone, alone_calls = counted_projection(planar3, 0, monkeypatch)
    joint, joint_calls = counted_projection(planar3, default, monkeypatch)
    assert len(joint_calls) < len(alone_calls)  # the rounds did share retractions
    assert joint.feasible.all() and torch.equal(alone.feasible, joint.feasible)
    assert (joint.clearance >= 0).all()
    assert_close(joint.q, alone.q, atol=1e-12)
    assert_close(joint.cost, alone.cost, atol=1e-12)


def test_refine_merges_rows_of_one_problem_given_by_owners(planar3):
    # Six rows: problems 7, 3, 7, 3, 7, 9 (unsorted, unequal blocks); the rows of a problem start
    # from one configuration, so all but one of them are merged away, and lone ones never are.
    owners = torch.tensor([7, 3, 7, 3, 7, 9])
    starts = planar3.sample(3, gen(6))[torch.tensor([0, 1, 0, 1, 0, 2])]
    target = planar3.end_effector(planar3.sample(3, gen(7)))[torch.tensor([0, 1, 0, 1, 0, 2])]
    problem = Problem.build(
        planar3, torch.eye(3, dtype=torch.float64), starts, EndEffectorPosition(target), torch.Size([6])
    )
    alone = refine(problem, starts, max_iter=60)
    merged = refine(problem, starts, max_iter=60, group=owners)
    assert alone.feasible.all()
    kept = merged.feasible
    assert [int(kept[owners == o].sum()) for o in (7, 3, 9)] == [1, 1, 1]
    assert_close(merged.cost[kept], alone.cost[kept], atol=1e-12)


def test_a_push_keeps_a_periodic_joint_on_its_sheet(planar3):
    """A point on the task constraint with the shoulder (continuous) half a turn from the start,
    and a target the least move reaches by turning it on across +pi: a restoration that may wrap
    (of a sample) crosses to the cost's other sheet; a push (wrap=False, what the collision-free
    refinement's restorations onto contacts use) stays on its own, reaching the target with the
    elbow and wrist, at a fraction of the cost."""
    q_start = torch.tensor([[0.2, 1.0, 1.2]], dtype=torch.float64)
    z0 = torch.tensor([[math.pi - 1e-3, 0.5, 0.0]], dtype=torch.float64)
    target = planar3.end_effector(q_start + torch.tensor([[math.pi + 0.05, 0.5, 0.0]], dtype=torch.float64))
    # Correlated shoulder and elbow: z = (+pi, 0.5, 0) costs pi^2 - pi/2 + 1/4, its twin (-pi, 0.5, 0) pi^2 + pi/2 + 1/4.
    metric = torch.tensor([[1.0, -0.5, 0.0], [-0.5, 1.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    problem = Problem.build(planar3, metric, q_start, EndEffectorPosition(target), torch.Size([1]))
    runs = {}
    for wrap in (True, False):
        z, feasible, _ = restore(
            problem, z0.clone(), weighted=True, max_iter=60, damping=1e-3, tol=RESIDUAL_TOL, wrap=wrap
        )
        assert bool(feasible[0])
        assert_close(planar3.end_effector(problem.configuration(z)), target, atol=1e-9)
        runs[wrap] = z
    assert float(runs[True][0, 0]) < 0  # wrapped: the same shoulder angle seen from -pi
    assert float(runs[False][0, 0]) <= math.pi and float(runs[False][0, 0]) > 3.0
    assert float(problem.cost(runs[False])) < float(problem.cost(runs[True])) - 1.0
