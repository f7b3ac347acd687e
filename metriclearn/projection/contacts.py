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
from metriclearn.projection.refinement import Refinement, Revision
from metriclearn.projection.sqp import refine
from metriclearn.robots import Robot
from metriclearn.robots.kinematics import EndEffectorState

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
        """The task's closed forms, for rows without contacts (a placement ignores them; it is
        computed for those rows only)."""

        def free_rows(placement: Placement) -> Placement:
            def place(q: torch.Tensor, constraint: Contacts):
                rows = (constraint.slots < 0).all(-1).expand(len(q)).nonzero().squeeze(-1)
                moved, found = q.clone(), torch.zeros(len(q), dtype=torch.bool, device=q.device)
                if len(rows):
                    moved[rows], found[rows] = placement.place(q[rows], constraint.task.take(rows))
                return moved, found

            return Placement(placement.joints, place)

        return [free_rows(p) for p in self.task.placements(robot)]

    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        # The proxy's points include the end effector's: the task takes its state from them.
        links = self.clearance.points(q)
        point = robot.proxy.end_effector_point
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
    made as rows finish, inside one SQP loop (`refine`'s `revise`: `_ContactSearch.revise`), up
    to ROUNDS runs per row of up to `max_iter` iterations each. Returns a Refinement whose
    `feasible` means on the constraint and collision-free (every h_k >= 0), `converged` a KKT
    point. A row whose last run fails (its push finds no contact) keeps the cheapest clear
    point it stopped at, unconverged. With `owners` (N,) long, the rows of one problem that
    head for the same point are merged (`refine`'s `group`): several starts often end on one
    contact.
    """
    search = _ContactSearch.start(problem, q0)
    found = refine(
        search.problem,
        q0,
        max_iter=max_iter,
        tol=tol,
        group=owners,
        weighted=True,
        guard=search.clear,
        restore_iter=PUSH_ITER,
        revise=search.revise,
    )
    return search.answer(found)


@dataclass(frozen=True)
class _Finished:
    """R rows that have stopped, as the contact search sees them: rows (R,) of the problem,
    part (their problems, with the contacts they ran on), z and q (R, d), the contacts held
    (R, S), every clearance h (R, K) and which of them are held (in_slot, (R, K)), whether the
    run converged (R,) and the trial point the guard refused (R, d), NaN where none."""

    rows: torch.Tensor
    part: Problem
    z: torch.Tensor
    q: torch.Tensor
    held: torch.Tensor
    h: torch.Tensor
    in_slot: torch.Tensor
    converged: torch.Tensor
    refused: torch.Tensor

    @property
    def violated(self) -> torch.Tensor:
        """(R, K): the clearances below zero that no contact holds."""
        return (self.h < 0) & ~self.in_slot

    @property
    def collides(self) -> torch.Tensor:
        """(R,): the rows that stopped in collision."""
        return self.violated.any(-1)


class _ContactSearch:
    """The collision-free refinement's state across its runs, row by row: the contacts held
    (held (N, S), fresh (N, S): those just added), the runs so far, and the cheapest clear point
    each stopped at (fallback, its cost (N,); fallback_z (N, d)). `problem` is the rows' problem
    with their current contacts (`Contacts`); each `revise` makes a new one."""

    def __init__(self, problem: Problem, held: torch.Tensor, fresh: torch.Tensor, runs, fallback, fallback_z):
        self.problem, self.held, self.fresh = problem, held, fresh
        self.runs, self.fallback, self.fallback_z = runs, fallback, fallback_z
        self.clearance = problem.clearance
        self.r = problem.constraint.task.size(problem.robot)

    @staticmethod
    def start(problem: Problem, q0: torch.Tensor) -> _ContactSearch:
        """The first run's state: each row holding its deepest collision at q0 (none where clear)."""
        clearance = problem.clearance
        n, d = q0.shape
        empty = torch.full((n, slots(problem.robot, problem.constraint)), -1, dtype=torch.long, device=q0.device)
        held = clearance.pieces(q0, _hold_worst(empty, clearance.values(q0)))
        sub = _with_contacts(problem, held)
        return _ContactSearch(
            sub,
            sub.constraint.slots,
            sub.constraint.fresh,
            torch.ones(n, dtype=torch.long, device=q0.device),
            torch.full((n,), torch.inf, dtype=q0.dtype, device=q0.device),
            q0.new_zeros(n, d),
        )

    def clear(self, part: Problem, z: torch.Tensor) -> torch.Tensor:
        """The SQP's guard: whether q_start + z (len(part), d) is collision-free, bool (len(part),)."""
        return (self.clearance.values(part.q_start + z) >= 0).all(-1)

    def revise(self, rows: torch.Tensor, z: torch.Tensor, converged: torch.Tensor, refused: torch.Tensor) -> Revision:
        """`refine`'s revision of rows that have stopped: which run again (a collision, a
        contact to release, a run stopped short, while runs are left) on which contacts, and
        which are answers (the clear ones)."""
        part = self.problem.take(rows)
        held = self.held[rows]
        q = part.q_start + z
        h = self.clearance.values(q)
        in_slot = (torch.arange(h.shape[-1], device=h.device)[None, :, None] == held[:, None, :]).any(-1)
        done = _Finished(rows, part, z, q, held, h, in_slot, converged, refused)
        wrong, lam = self._wrongly_signed(done)
        collides = done.collides
        release = ~collides & converged & wrong.any(-1)
        stuck = ~collides & ~converged
        again = (collides | release | stuck) & (self.runs[rows] < ROUNDS)
        self._keep_cheapest_clear(done)
        contacts, fresh = self._next_contacts(done, release, wrong, lam, self._ran_into(done, stuck))
        self._restart(rows[again], contacts[again], fresh[again])
        return Revision(again, ~collides, self.problem)

    def answer(self, found: Refinement) -> Refinement:
        """`refine`'s answers, with the cheapest clear point a row stopped at where its answer is
        infeasible or costlier (unconverged)."""
        lost = torch.isfinite(self.fallback) & (~found.feasible | (self.fallback < found.cost))
        kept = Refinement(found.q, found.cost, found.feasible, found.converged & found.feasible)
        fallback = Refinement(
            self.problem.configuration(self.fallback_z), self.fallback, torch.ones_like(lost), torch.zeros_like(lost)
        )
        return kept.where(lost, fallback)

    def _wrongly_signed(self, done: _Finished) -> tuple[torch.Tensor, torch.Tensor]:
        """Which held contacts' multipliers have the wrong sign (the obstacle holds the arm back
        from no descent), and the multipliers: (R, S) each."""
        part, z = done.part, done.z
        lin = part.constraint.linearize(part.robot, done.q)
        lam = _multipliers(part, z, lin, ~part.box.at_bound(z))[:, self.r :]
        scale = 2 * (part.metric @ z.unsqueeze(-1)).squeeze(-1).abs().amax(-1, keepdim=True).clamp_min(1e-300)
        return (done.held >= 0) & (lam > RELEASE_TOL * scale), lam

    def _ran_into(self, done: _Finished, stuck: torch.Tensor) -> torch.Tensor:
        """(R, K): where the guard refused a stuck row's step, the clearance it would have violated
        most, not one held already (nor a twin of a held one, the same contact measured twice)."""
        clearance, part, refused = self.clearance, done.part, done.refused
        beyond = torch.full_like(done.h, torch.inf)
        hit = (stuck & torch.isfinite(refused).all(-1)).nonzero().squeeze(-1)
        beyond[hit] = clearance.values(part.q_start[hit] + refused[hit])
        # Twins where the step ran into them: there a held end's distance equals its capsule's.
        twin = torch.zeros_like(done.in_slot)
        twin[hit] = clearance.twins(
            beyond[hit], done.held[hit], clearance.values_of(part.q_start[hit] + refused[hit], done.held[hit])
        )
        beyond = torch.where((beyond < 0) & ~done.in_slot & ~twin, beyond, torch.inf)
        return (beyond <= beyond.amin(-1, keepdim=True)) & torch.isfinite(beyond)

    def _keep_cheapest_clear(self, done: _Finished) -> None:
        """The fallback: each clear row's point where it is the cheapest it has stopped at."""
        cost = done.part.cost(done.z)
        keep = ~done.collides & (cost < self.fallback[done.rows])
        self.fallback[done.rows[keep]], self.fallback_z[done.rows[keep]] = cost[keep], done.z[keep]

    def _next_contacts(
        self, done: _Finished, release: torch.Tensor, wrong: torch.Tensor, lam: torch.Tensor, stopped: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Each row's contacts for its next run and which of them are new, (R, S) each: without
        those lifted off by more than LIFT_OFF and, where `release`, the most wrongly signed one;
        with the deepest new collision, or the clearance the refused step ran into (`stopped`),
        as the smooth piece met where it was measured (`Clearance.pieces`)."""
        clearance, q = self.clearance, done.q
        contacts = done.held.clone()
        lifted = (contacts >= 0) & (clearance.values_of(q, done.held) - CONTACT_MARGIN > LIFT_OFF)
        contacts[lifted] = -1
        mine = release.nonzero().squeeze(-1)
        if len(mine):
            worst = torch.where(wrong[mine], lam[mine], -torch.inf).argmax(-1)
            contacts[mine, worst] = -1
        kept = contacts.clone()
        contacts = _hold_worst(contacts, torch.where(done.violated, done.h, torch.where(stopped, -1.0, torch.inf)))
        added = contacts != kept
        new = added.any(-1).nonzero().squeeze(-1)
        if len(new):
            at = torch.where(done.collides[new, None], q[new], done.part.q_start[new] + done.refused[new])
            pieces = clearance.pieces(at, torch.where(added[new], contacts[new], -1))
            contacts[new] = _distinct(torch.where(added[new], pieces, contacts[new]))
        return contacts, contacts != kept

    def _restart(self, rows: torch.Tensor, contacts: torch.Tensor, fresh: torch.Tensor) -> None:
        """Rows `rows` run again on `contacts` (fresh where just added): a new problem for them."""
        if len(rows) == 0:
            return
        self.held, self.fresh = self.held.clone(), self.fresh.clone()
        self.held[rows], self.fresh[rows] = contacts, fresh
        self.runs[rows] += 1
        task = self.problem.constraint.task
        self.problem = self.problem.replace_constraint(Contacts(task, self.held, self.clearance, self.fresh))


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
