"""Collision-free goals: local minima of z^T M z on c(q) = 0 with every clearance h_k(q) >= 0.

An active-set method around the equality SQP (`sqp.refine`). The contacts held active are
appended to the task constraint as equalities h_k(q) = CONTACT_MARGIN (`Contacts`, a
`Constraint`: the SQP's restoration, retraction and Newton steps then keep them, as they keep
c = 0). Each round refines every row on its current contacts, then

- where the path met an obstacle (every SQP trial point must stay clear: the refinement's
  `guard`), holds that contact, the nearest clearance;
- adds the most violated inactive clearance where the point found collides (a restoration
  or a half-turn flip landed in an obstacle: the next round pushes the arm out to contact);
- releases the contact whose multiplier has the wrong sign (the obstacle holds the arm back
  from no descent: the minimum lies off it);

and stops a row when neither applies: a KKT point of the constrained problem (first order:
stationarity with the contacts' multipliers of the right sign, c = 0, every h_k >= 0). At most
dof - r contacts are held at once (the feasible manifold's dimension). A row that still
collides after ROUNDS rounds, or whose restoration fails, is reported infeasible.

>>> import torch, metriclearn
>>> from metriclearn.constraints import EndEffectorPosition
>>> from metriclearn.scene import Scene, Sphere
>>> arm = metriclearn.robots.load("planar3")
>>> start = torch.tensor([0.0, 2.0, 2.5], dtype=torch.float64)
>>> wall = Sphere((0.8, 0.9), 0.25)                                 # in the way of the elbow
>>> free = metriclearn.project(arm, torch.eye(3, dtype=torch.float64), start, EndEffectorPosition([1.2, 1.2]))
>>> goal = metriclearn.project(arm, torch.eye(3, dtype=torch.float64), start, EndEffectorPosition([1.2, 1.2]), obstacles=[wall])
>>> float(free.clearance) < 0 or bool(goal.feasible), bool(goal.clearance >= 0), bool(goal.cost >= free.cost)
(True, True, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from metriclearn.clearance import Clearance
from metriclearn.constraints.base import Constraint, Linearization, Placement
from metriclearn.projection.problem import Problem
from metriclearn.projection.sqp import Refinement, refine
from metriclearn.robots import Robot

__all__ = ["Contacts", "ContactLinearization", "refine_clear", "CONTACT_MARGIN", "ROUNDS", "slots"]

#: Active contacts are held at this clearance (metres): a goal's clearance is then positive
#: beyond the restoration's 1e-10, never a round-off collision.
CONTACT_MARGIN = 1e-7
#: Active-set rounds (each one SQP refinement) before a row still in collision is given up.
ROUNDS = 6
#: LM iterations that push a start onto its contacts (from a point on the task constraint, a
#: push that needs more does not succeed).
PUSH_ITER = 30
#: A multiplier of an active contact above this (relative to the gradient) has the wrong sign.
RELEASE_TOL = 1e-9


def slots(robot: Robot, constraint: Constraint) -> int:
    """How many contacts can be held at once: the feasible manifold's dimension (at least 1)."""
    return max(1, robot.dof - constraint.size(robot))


@dataclass(frozen=True, eq=False)
class Contacts(Constraint):
    """The task constraint with the active contacts appended: c(q) = 0, h_slots(q) = CONTACT_MARGIN.

    slots (..., S) long: the indices of `clearance`'s inequalities held active, -1 for an empty
    slot (a zero row, which the KKT regularisation gives a zero multiplier).
    """

    task: Constraint
    slots: torch.Tensor
    clearance: Clearance
    name: ClassVar[str] = "contacts"
    event_dims: ClassVar[dict[str, int]] = {"slots": 1}

    def check(self, robot: Robot) -> None:
        self.task.check(robot)

    def size(self, robot: Robot) -> int:
        return self.task.size(robot) + self.slots.shape[-1]

    @property
    def batch_shape(self) -> torch.Size:
        return torch.broadcast_shapes(self.task.batch_shape, self.slots.shape[:-1])

    def map(self, fn) -> Contacts:
        return Contacts(self.task.map(fn), fn(self.slots, 1), self.clearance)

    def position_target(self) -> torch.Tensor | None:
        return self.task.position_target()

    def placements(self, robot: Robot) -> list[Placement]:
        """The task's closed forms, for rows without contacts (a placement ignores them)."""

        def free_rows(placement: Placement) -> Placement:
            def place(q: torch.Tensor, constraint: Contacts):
                moved, found = placement.place(q, constraint.task)
                return moved, found & (constraint.slots < 0).all(-1)

            return Placement(placement.joints, place)

        return [free_rows(p) for p in self.task.placements(robot)]

    def linearize(self, robot: Robot, q: torch.Tensor, second_order: bool = False) -> Linearization:
        lin = self.task.linearize(robot, q, second_order)
        index = self.slots.expand(*q.shape[:-1], -1)
        h, rows, *curvature = self.clearance.selected(q, index, second_order)
        values = torch.where(index >= 0, h - CONTACT_MARGIN, 0.0)
        selector = lin.selector
        if selector is not None:
            selector = torch.cat([selector, selector.new_zeros(self.slots.shape[-1], selector.shape[-1])])
        return ContactLinearization(
            torch.cat([lin.residual, values], -1), torch.cat([lin.jacobian, rows], -2), lin.state, selector,
            curvature[0] if second_order else None,
        )


@dataclass(frozen=True)
class ContactLinearization(Linearization):
    """A `Linearization` of `Contacts`: the task's, plus the contacts' curvature (N, S, d, d) where asked for."""

    contacts: torch.Tensor | None = None

    def hessian(self, weights: torch.Tensor) -> torch.Tensor | None:
        task = super().hessian(weights)
        if self.contacts is None:
            return task
        width = self.contacts.shape[-3]
        bend = (weights[..., -width:, None, None] * self.contacts).sum(-3)
        return bend if task is None else task + bend

    def take(self, index: torch.Tensor) -> ContactLinearization:
        part = super().take(index)
        return ContactLinearization(*part.__dict__.values(), None if self.contacts is None else self.contacts[index])

    def owned(self) -> ContactLinearization:
        part = super().owned()
        return ContactLinearization(*part.__dict__.values(), None if self.contacts is None else self.contacts.clone())

    def put_(self, index: torch.Tensor, part: ContactLinearization) -> None:
        super().put_(index, part)
        if self.contacts is not None:
            self.contacts[index] = part.contacts


def _with_contacts(problem: Problem, held: torch.Tensor) -> Problem:
    """The same rows with the task constraint extended by the contacts `held` (N, S)."""
    return problem.replace_constraint(Contacts(problem.constraint, held, problem.clearance))


def _multipliers(problem: Problem, z: torch.Tensor, lin: Linearization, free: torch.Tensor) -> torch.Tensor:
    """Least-squares multipliers of the stationarity 2Mz + A^T lam = 0 on the free entries: (N, r + S)."""
    gradient = 2 * (problem.metric @ z.unsqueeze(-1)).squeeze(-1) * free
    a = lin.jacobian * free.unsqueeze(-2)
    gram = a @ a.transpose(-1, -2)
    scale = gram.diagonal(dim1=-2, dim2=-1).sum(-1).clamp_min(1e-300)
    gram = gram + 1e-12 * scale[:, None, None] * torch.eye(gram.shape[-1], dtype=z.dtype, device=z.device)
    return -torch.linalg.solve(gram, (a @ gradient.unsqueeze(-1))).squeeze(-1)


def refine_clear(problem: Problem, q0: torch.Tensor, *, max_iter: int, tol: float) -> Refinement:
    """Collision-free local minima from configurations q0 (N, d), one per row of `problem`.

    A collision-free q0 follows the SQP's path with every trial point required to stay clear
    (its `guard`): where the path meets an obstacle the start stops short of it, and the next
    round holds that contact (the nearest clearance). A colliding q0 is first
    pushed out to contact with its deepest collision. Returns a Refinement whose `feasible`
    means on the constraint and collision-free (every h_k >= 0), `converged` a KKT point.
    """
    clearance = problem.clearance
    n, d = q0.shape
    r = problem.constraint.size(problem.robot)
    held = torch.full((n, slots(problem.robot, problem.constraint)), -1, dtype=torch.long, device=q0.device)
    q = q0.clone()
    cost = torch.full((n,), torch.inf, dtype=q0.dtype, device=q0.device)
    feasible = torch.zeros(n, dtype=torch.bool, device=q0.device)
    converged = torch.zeros_like(feasible)
    todo = torch.arange(n, device=q0.device)
    held = _hold_worst(held, clearance.values(q))

    def clear(part: Problem, z: torch.Tensor) -> torch.Tensor:
        return (clearance.values(part.q_start + z) >= 0).all(-1)

    for _ in range(ROUNDS):
        if len(todo) == 0:
            break
        sub = _with_contacts(problem.take(todo), held[todo])
        found = refine(sub, q[todo], max_iter=max_iter, tol=tol, weighted=True, guard=clear, restore_iter=PUSH_ITER)
        q[todo], cost[todo], converged[todo] = found.q, found.cost, found.converged
        h = clearance.values(found.q)
        in_slot = torch.zeros_like(h, dtype=torch.bool).scatter_(-1, held[todo].clamp_min(0), held[todo] >= 0)
        violated = (h < 0) & ~in_slot
        collides = violated.any(-1)
        feasible[todo] = found.feasible & ~collides
        z = sub.lift(found.q)
        lam = _multipliers(sub, z, sub.constraint.linearize(sub.robot, found.q), ~sub.box.at_bound(z))[:, r:]
        scale = 2 * (sub.metric @ z.unsqueeze(-1)).squeeze(-1).abs().amax(-1, keepdim=True).clamp_min(1e-300)
        wrong = (held[todo] >= 0) & (lam > RELEASE_TOL * scale)
        release = found.feasible & ~collides & found.converged & wrong.any(-1)
        blocked = found.feasible & ~collides & ~found.converged
        rows = release.nonzero().squeeze(-1)
        if len(rows):  # release the most wrongly signed contact
            worst = torch.where(wrong[rows], lam[rows], -torch.inf).argmax(-1)
            held[todo[rows], worst] = -1
        # Hold the deepest new collision, or where the path stopped short of an obstacle, the nearest.
        nearest = torch.where(in_slot, torch.inf, h)
        stopped = blocked.unsqueeze(-1) & (nearest <= nearest.amin(-1, keepdim=True)) & torch.isfinite(nearest)
        held[todo] = _hold_worst(held[todo], torch.where(violated, h, torch.where(stopped, -1.0, torch.inf)))
        todo = todo[found.feasible & (collides | release | (blocked & stopped.any(-1)))]
    return Refinement(q, cost, feasible, converged & feasible)


def _hold_worst(held: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """Contacts (m, S) with each row's most negative clearance of h (m, K) put into a free slot,
    or in place of the first held one when every slot is taken; rows without one unchanged."""
    held = held.clone()
    worst = h.argmin(-1)
    rows = (h.gather(-1, worst.unsqueeze(-1)).squeeze(-1) < 0).nonzero().squeeze(-1)
    free = held[rows] < 0
    slot = torch.where(free.any(-1), free.to(torch.int8).argmax(-1), 0)
    held[rows, slot] = worst[rows]
    return held
