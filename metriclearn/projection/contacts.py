"""Collision-free goals: local minima of z^T M z on c(q) = 0 with every clearance h_k(q) >= 0.

An active-set method around the equality SQP (`sqp.refine`). The contacts held active are
appended to the task constraint as equalities h_k(q) = CONTACT_MARGIN (`Contacts`, a
`Constraint`: the SQP's restoration, retraction and Newton steps then keep them, as they keep
c = 0). Each row runs on its current contacts until it stops, and then, inside the same SQP
loop (`refine`'s `revise`: the rows whose contacts change are restored and go on in the same
batch as the others, not one refinement per round):

- where the path met an obstacle (every SQP trial point must stay clear: the refinement's
  `guard`), holds that contact: the clearance the refused trial point violates most, the
  obstacle the step ran into (not a twin of a held one: an obstacle touching two capsules at
  their shared end is one contact, `Clearance.twins`);
- adds the most violated inactive clearance where the point found collides (a restoration
  or a half-turn flip landed in an obstacle: the next run pushes the arm out to contact);
- releases the contact whose multiplier has the wrong sign (the obstacle holds the arm back
  from no descent: the minimum lies off it), and the contacts a push lifted off their
  obstacle by more than LIFT_OFF;
- runs a row that stopped short for another reason (its iterations spent) again on the same
  contacts;

and stops a row when none applies: a KKT point of the constrained problem (first order:
stationarity with the contacts' multipliers of the right sign, c = 0, every h_k >= 0). At most
dof - r contacts are held at once (the feasible manifold's dimension). A push (the
restoration onto the new contacts, `Contacts.restoring`) brings the contact just added onto
its margin and keeps the others at or beyond theirs, one-sided: an arm pushed out of a board
may leave the side it rested on (held at equality, the two demands often have no common
solution). A row that still collides after ROUNDS runs, or whose push fails, is reported at
the cheapest clear point it stopped at (unconverged), or infeasible where it has none.

>>> import torch, metriclearn
>>> from metriclearn.constraints import EndEffectorPosition
>>> from metriclearn.geometry.scene import Scene, Sphere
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

from metriclearn.constraints.clearance import Clearance
from metriclearn.constraints.constraint import Constraint, Linearization, Placement
from metriclearn.projection.problem import Problem
from metriclearn.projection.sqp import Refinement, refine
from metriclearn.robots import Robot
from metriclearn.robots.kinematics import EndEffectorState
from metriclearn.robots.link_points import link_points

__all__ = ["Contacts", "ContactLinearization", "refine_clear", "CONTACT_MARGIN", "LIFT_OFF", "ROUNDS", "slots"]

#: Active contacts are held at this clearance (metres): a goal's clearance is then positive
#: beyond the restoration's 1e-10, never a round-off collision.
CONTACT_MARGIN = 1e-7
#: A held contact farther than this (metres) above its margin has lifted off: its row is no
#: constraint of the iterations, and the next revision releases it.
LIFT_OFF = 1e-6
#: Runs of the SQP per row (each up to max_iter iterations, the active set changed between them).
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
    slot (a zero row, which the KKT regularisation gives a zero multiplier); a contact lifted
    off by more than LIFT_OFF is a zero row too. fresh (..., S) bool: the contacts just added.
    `pushing` (the form restorations drive onto, `restoring`): the fresh contacts are
    equalities, the others one-sided, h >= CONTACT_MARGIN (a zero row where they hold).
    """

    task: Constraint
    slots: torch.Tensor
    clearance: Clearance
    fresh: torch.Tensor
    pushing: bool = False
    name: ClassVar[str] = "contacts"
    event_dims: ClassVar[dict[str, int]] = {"slots": 1, "fresh": 1}

    def check(self, robot: Robot) -> None:
        self.task.check(robot)

    def size(self, robot: Robot) -> int:
        return self.task.size(robot) + self.slots.shape[-1]

    @property
    def batch_shape(self) -> torch.Size:
        return torch.broadcast_shapes(self.task.batch_shape, self.slots.shape[:-1])

    def map(self, fn) -> Contacts:
        return Contacts(self.task.map(fn), fn(self.slots, 1), self.clearance, fn(self.fresh, 1), self.pushing)

    def restoring(self) -> Contacts:
        return Contacts(self.task, self.slots, self.clearance, self.fresh, pushing=True)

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

    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        # The clearances' link points include the end effector's: the task takes its state from them.
        links = link_points(robot, q)
        point = robot.end_effector_point
        lin = self.task.linearize(robot, q, second_order, kinematics=None if point is None else links.state(point))
        index = self.slots.expand(*q.shape[:-1], -1)
        h, rows = self.clearance.selected(q, index, links=links)
        above = h - CONTACT_MARGIN
        if self.pushing:
            held = (index >= 0) & (self.fresh.expand_as(index) | (above < 0))
        else:
            held = (index >= 0) & (above <= LIFT_OFF)
        values = torch.where(held, above, 0.0)
        rows = rows * held.unsqueeze(-1)
        selector = lin.selector
        if selector is not None:
            selector = torch.cat([selector, selector.new_zeros(self.slots.shape[-1], selector.shape[-1])])
        return ContactLinearization(
            torch.cat([lin.residual, values], -1),
            torch.cat([lin.jacobian, rows], -2),
            lin.state,
            selector,
            *((q, index, self.clearance) if second_order else ()),
        )


@dataclass(frozen=True)
class ContactLinearization(Linearization):
    """A `Linearization` of `Contacts`: the task's, and where the curvature was asked for, the
    configurations q (N, d) and contacts (N, S) that `hessian` computes the contacts' from (once
    per SQP iteration, not at every trial point and correction that linearizes)."""

    q: torch.Tensor | None = None
    contacts: torch.Tensor | None = None
    clearance: Clearance | None = None

    def hessian(self, weights: torch.Tensor) -> torch.Tensor | None:
        task = super().hessian(weights)
        if self.q is None:
            return task
        curvature = self.clearance.selected(self.q, self.contacts, second_order=True)[2]
        bend = (weights[..., -self.contacts.shape[-1] :, None, None] * curvature).sum(-3)
        return bend if task is None else task + bend

    def _task(self, part: Linearization, q: torch.Tensor | None, contacts: torch.Tensor | None) -> ContactLinearization:
        return ContactLinearization(
            part.residual, part.jacobian, part.state, part.selector, q, contacts, self.clearance
        )

    def take(self, index: torch.Tensor) -> ContactLinearization:
        return self._task(
            super().take(index), *((None, None) if self.q is None else (self.q[index], self.contacts[index]))
        )

    def owned(self) -> ContactLinearization:
        return self._task(
            super().owned(), *((None, None) if self.q is None else (self.q.clone(), self.contacts.clone()))
        )

    def put_(self, index: torch.Tensor, part: ContactLinearization) -> None:
        super().put_(index, part)
        if self.q is not None:
            self.q[index], self.contacts[index] = part.q, part.contacts


def _with_contacts(problem: Problem, held: torch.Tensor) -> Problem:
    """The same rows with the task constraint extended by the contacts `held` (N, S), all fresh."""
    return problem.replace_constraint(Contacts(problem.constraint, held, problem.clearance, held >= 0))


def _multipliers(problem: Problem, z: torch.Tensor, lin: Linearization, free: torch.Tensor) -> torch.Tensor:
    """Least-squares multipliers of the stationarity 2Mz + A^T lam = 0 on the free entries: (N, r + S)."""
    gradient = 2 * (problem.metric @ z.unsqueeze(-1)).squeeze(-1) * free
    a = lin.jacobian * free.unsqueeze(-2)
    gram = a @ a.transpose(-1, -2)
    scale = gram.diagonal(dim1=-2, dim2=-1).sum(-1).clamp_min(1e-300)
    gram = gram + 1e-12 * scale[:, None, None] * torch.eye(gram.shape[-1], dtype=z.dtype, device=z.device)
    return -torch.linalg.solve(gram, (a @ gradient.unsqueeze(-1))).squeeze(-1)


def refine_clear(
    problem: Problem, q0: torch.Tensor, *, max_iter: int, tol: float, owners: torch.Tensor | None = None
) -> Refinement:
    """Collision-free local minima from configurations q0 (N, d), one per row of `problem`.

    A collision-free q0 follows the SQP's path with every trial point required to stay clear
    (its `guard`): where the path meets an obstacle the start stops short of it and goes on
    holding that contact (the clearance its refused step violated most). A colliding q0 is
    first pushed out to contact with its deepest collision. The changes of the active set are
    made as rows finish, inside one SQP loop (`refine`'s `revise`), up to ROUNDS runs per row
    of up to `max_iter` iterations each. Returns a Refinement whose `feasible` means on the
    constraint and collision-free (every h_k >= 0), `converged` a KKT point. A row whose last
    run fails (its push finds no contact) keeps the cheapest clear point it stopped at,
    unconverged. With `owners` (N,) long, the rows of one problem that head for the same point
    are merged (`refine`'s `group`): several starts often end on one contact.
    """
    clearance = problem.clearance
    n, d = q0.shape
    r = problem.constraint.size(problem.robot)
    held = clearance.pieces(
        q0,
        _hold_worst(
            torch.full((n, slots(problem.robot, problem.constraint)), -1, dtype=torch.long, device=q0.device),
            clearance.values(q0),
        ),
    )
    sub = _with_contacts(problem, held)
    held, fresh = sub.constraint.slots, sub.constraint.fresh  # revised in place as rows finish
    runs = torch.ones(n, dtype=torch.long, device=q0.device)
    fallback = torch.full((n,), torch.inf, dtype=q0.dtype, device=q0.device)
    fallback_z = q0.new_zeros(n, d)

    def clear(part: Problem, z: torch.Tensor) -> torch.Tensor:
        return (clearance.values(part.q_start + z) >= 0).all(-1)

    def revise(
        rows: torch.Tensor, z: torch.Tensor, converged: torch.Tensor, refused: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        part = sub.take(rows)
        q = part.q_start + z
        h = clearance.values(q)
        held_h = clearance.values_of(q, held[rows])
        in_slot = (torch.arange(h.shape[-1], device=h.device)[None, :, None] == held[rows][:, None, :]).any(-1)
        violated = (h < 0) & ~in_slot
        collides = violated.any(-1)
        lam = _multipliers(part, z, part.constraint.linearize(part.robot, q), ~part.box.at_bound(z))[:, r:]
        scale = 2 * (part.metric @ z.unsqueeze(-1)).squeeze(-1).abs().amax(-1, keepdim=True).clamp_min(1e-300)
        wrong = (held[rows] >= 0) & (lam > RELEASE_TOL * scale)
        release = ~collides & converged & wrong.any(-1)
        stuck = ~collides & ~converged
        # Where the guard refused a step: hold the clearance it would have violated most, not
        # one held already (nor a twin of a held one, the same contact measured twice).
        beyond = torch.full_like(h, torch.inf)
        hit = (stuck & torch.isfinite(refused).all(-1)).nonzero().squeeze(-1)
        beyond[hit] = clearance.values(part.q_start[hit] + refused[hit])
        # Twins where the step ran into them: there a held end's distance equals its capsule's.
        twin = torch.zeros_like(in_slot)
        twin[hit] = clearance.twins(
            beyond[hit], held[rows][hit], clearance.values_of(part.q_start[hit] + refused[hit], held[rows][hit])
        )
        beyond = torch.where((beyond < 0) & ~in_slot & ~twin, beyond, torch.inf)
        stopped = (beyond <= beyond.amin(-1, keepdim=True)) & torch.isfinite(beyond)
        again = (collides | release | stuck) & (runs[rows] < ROUNDS)
        cost = part.cost(z)
        keep = ~collides & (cost < fallback[rows])
        fallback[rows[keep]], fallback_z[rows[keep]] = cost[keep], z[keep]
        slots_now = held[rows]
        lifted = (slots_now >= 0) & (held_h - CONTACT_MARGIN > LIFT_OFF)
        slots_now[lifted] = -1
        mine = release.nonzero().squeeze(-1)
        if len(mine):  # release the most wrongly signed contact
            worst = torch.where(wrong[mine], lam[mine], -torch.inf).argmax(-1)
            slots_now[mine, worst] = -1
        # Hold the deepest new collision, or the clearance the refused step ran into.
        kept = slots_now.clone()
        slots_now = _hold_worst(slots_now, torch.where(violated, h, torch.where(stopped, -1.0, torch.inf)))
        added = slots_now != kept
        new = added.any(-1).nonzero().squeeze(-1)
        if len(new):  # held as the smooth piece met where it was measured (`Clearance.pieces`)
            at = torch.where(collides[new, None], q[new], part.q_start[new] + refused[new])
            slots_now[new] = _distinct(
                torch.where(
                    added[new], clearance.pieces(at, torch.where(added[new], slots_now[new], -1)), slots_now[new]
                )
            )
        held[rows[again]], fresh[rows[again]] = slots_now[again], (slots_now != kept)[again]
        runs[rows[again]] += 1
        return again, ~collides

    found = refine(
        sub,
        q0,
        max_iter=max_iter,
        tol=tol,
        group=owners,
        weighted=True,
        guard=clear,
        restore_iter=PUSH_ITER,
        revise=revise,
    )
    lost = torch.isfinite(fallback) & (~found.feasible | (fallback < found.cost))
    q = torch.where(lost[:, None], sub.configuration(fallback_z), found.q)
    return Refinement(
        q, torch.where(lost, fallback, found.cost), found.feasible | lost, found.converged & found.feasible & ~lost
    )


def _distinct(held: torch.Tensor) -> torch.Tensor:
    """Contacts (m, S) with each index held in one slot only (the others emptied)."""
    repeated = (held.unsqueeze(-1) == held.unsqueeze(-2)).tril(-1).any(-1) & (held >= 0)
    return torch.where(repeated, -1, held)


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
