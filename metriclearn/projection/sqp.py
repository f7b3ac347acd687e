"""Batched SQP: from many starts to local minima of z^T M z on c(q_s + z) = 0 within the box.

z = q - q_s with continuous joints lifted into [-pi, pi] (`Box`), so the cost is one smooth
quadratic. A feasible-path active-set SQP: starts are first restored onto the constraint
(`restoration`), and every accepted iterate satisfies c = 0 (to 1e-10; the minima found are
polished to 1e-12) and the box. An iteration takes the Newton step of the current active set
(`kkt`), capped at MAX_STEP; stops it at the first bound it would cross (which becomes
active); retracts the trial point onto c = 0 (by the constraint's closed-form placement where
it has one, else by Newton's method; `restoration`) and backtracks until the cost falls
(Armijo). Once a face is solved, the bound whose multiplier has the wrong sign is released. A
continuous joint's difference that converges onto +-pi is flipped to the other side when that
is cheaper (a correlated M's wrapped cost jumps there). Newton steps with retraction converge
quadratically: minima to ~1e-11.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import torch

from metriclearn.constraints.constraint import Linearization
from metriclearn.projection.duplicate_starts import StartBlocks, cheaper_duplicates
from metriclearn.projection.kkt import matvec, newton_step, release_bound
from metriclearn.projection.line_search import COST_ROUNDOFF, line_search
from metriclearn.projection.problem import Problem
from metriclearn.projection.refinement import Refinement, Revise
from metriclearn.projection.restoration import RESIDUAL_TOL, RETRACT_ITER, restore, retract

__all__ = ["refine"]

#: The minima found are polished to this (metres / radians of c) by a last Newton retraction.
POLISH_TOL = 1e-12
#: LM iterations allowed to bring a start onto the constraint (most sampled starts need a small
#: fraction of them; near a straight arm convergence is linear and a start may need all of them).
RESTORE_ITER = 200
#: The longest SQP step, radians (the largest entry).
MAX_STEP = 1.0
#: Running starts are merged into cheaper duplicates (`metriclearn.projection.duplicate_starts`) every MERGE_EVERY
#: iterations.
MERGE_EVERY = 2
#: With `revise`, finished starts wait until they are at least this many times the starts still
#: iterating (or none iterates), then are revised together: their restorations share the LM's calls.
WAIT = 0.5
#: The working set is compacted when fewer than this fraction of its rows still iterate.
COMPACT = 2 / 3


@dataclass
class _Starts:
    """Every start's SQP iterate, (N, ...) each.

    z (N, d); active (N, d): the entries held on a bound; multiplier (N, r), with curved (N,)
    where it is an estimate (the Lagrangian's curvature is then used); feasible (N,): restored
    and not merged away; converged (N,); refused (N, d): the last trial point the guard refused
    in the current run (NaN where none).
    """

    z: torch.Tensor
    active: torch.Tensor
    multiplier: torch.Tensor
    curved: torch.Tensor
    feasible: torch.Tensor
    converged: torch.Tensor
    refused: torch.Tensor


@dataclass
class _WorkingSet:
    """The starts still iterating plus a few finished ones, with their problems and linearizations.

    rows (W,) index the starts; alive (W,) marks those still iterating. Finished rows are
    carried along as done until they make up more than a third of the set (`compacted`):
    gathering the set afresh costs more than carrying them.
    """

    rows: torch.Tensor
    alive: torch.Tensor
    problem: Problem
    lin: Linearization

    def compacted(self) -> _WorkingSet:
        if self.alive.sum() >= COMPACT * len(self.rows):
            return self
        keep = self.alive.nonzero().squeeze(-1)
        return _WorkingSet(self.rows[keep], self.alive[keep], self.problem.take(keep), self.lin.take(keep))


def refine(
    problem: Problem,
    q0: torch.Tensor,
    *,
    max_iter: int = 60,
    tol: float = 1e-11,
    group: int | torch.Tensor | None = None,
    weighted: bool = True,
    guard: Callable[[Problem, torch.Tensor], torch.Tensor] | None = None,
    restore_iter: int = RESTORE_ITER,
    revise: Revise | None = None,
) -> Refinement:
    """Local minima from starts q0 (N, d), one per row of `problem`.

    Starts are first restored onto the constraint by LM, M-weighted (`weighted`: a start lands
    near its M-closest point) or Euclidean (faster for a start far from it under an
    ill-conditioned M); those that cannot be are reported infeasible, their q the closest
    point reached. With `group`, rows are grouped into problems (an int: consecutive blocks of
    that many rows; a long tensor (N,): each row's problem): every MERGE_EVERY iterations a
    running start within `duplicate_starts.MERGE_TOL` of a cheaper start of its problem is stopped (it is heading
    for the same minimum) and reported infeasible, so that it neither costs iterations nor
    counts twice. Each iteration: the Newton step on the active face (`kkt.newton_step`), a
    bound released where its multiplier has the wrong sign (`kkt.release_bound`), the
    backtracking line search (`metriclearn.projection.line_search`) and the half-turn flip of finished starts
    (`_flip_half_turns`); at the end the minima are polished (`_polish`).
    `guard(sub, z)` (bool (len(sub),)), where given, must hold at every accepted trial point
    besides the decrease (the collision-free refinement's clearances: `contacts`); a start
    whose step it refuses stops there, unconverged. `restore_iter` caps the LM iterations of the
    first restoration. Restorations drive onto `Constraint.restoring()` (the constraint itself,
    or the relaxation the contacts are pushed onto), the iterations onto the constraint.

    `revise(rows, z, converged, refused)`, where given, is shown the starts that have
    finished (rows of `problem`, their z, whether they converged and the trial point the guard
    refused them, NaN where it refused none; those finished wait until they are WAIT times the
    starts still iterating, or none iterates, so that their restorations share calls) and returns a `Revision`: which to start again,
    which of the others are valid answers (the rest are reported infeasible), and the problem
    from then on, with the restarted rows' constraint revised (the collision-free refinement's
    active contacts). A start begun again is restored onto its new constraint (`restore_iter`
    LM iterations) and iterates up to `max_iter` more times, in the same batch as the others:
    one loop, not one refinement per change of the constraint. The minima are polished on the
    last revision's constraint.
    """
    starts, work = _restored(problem, q0, weighted, restore_iter)
    n, device = len(problem), starts.z.device
    begun = torch.zeros(n, dtype=torch.long, device=device)  # the iteration each start's current run began
    blocks = None if group is None else StartBlocks.of(group, n, device)
    waiting = torch.zeros(0, dtype=torch.long, device=device)  # finished, not yet shown to `revise`
    for iteration in itertools.count():
        if blocks is not None and iteration % MERGE_EVERY == MERGE_EVERY - 1 and work.alive.any():
            _merge_duplicates(problem, starts, work, blocks)
        if work.alive.any():
            work = work.compacted()
            running = work.alive.clone()
            _iterate(starts, work, tol, guard)
            work.alive = work.alive & (iteration + 1 - begun[work.rows] < max_iter)
            if revise is not None:
                waiting = torch.cat([waiting, work.rows[running & ~work.alive]])
        elif not len(waiting):
            break
        # the merge above may stop every running start: the waiting ones are then revised all the same
        alive = int(work.alive.sum())
        if len(waiting) and (alive == 0 or len(waiting) >= WAIT * alive):
            work, problem = _revised(problem, starts, work, waiting, revise, restore_iter, begun, iteration + 1)
            waiting = waiting[:0]
    _polish(problem, starts)
    return Refinement(problem.configuration(starts.z), problem.cost(starts.z), starts.feasible, starts.converged)


def _restored(problem: Problem, q0: torch.Tensor, weighted: bool, restore_iter: int) -> tuple[_Starts, _WorkingSet]:
    """The starts q0 (N, d) restored onto the constraint (`_restore`, at most `restore_iter` LM iterations), none
    converged, and the working set of those restored (the others are infeasible)."""
    z, feasible, lin = _restore(problem, problem.box.clamp(problem.lift(q0))[0], weighted, restore_iter)
    n, r = len(problem), problem.constraint.size(problem.robot)
    starts = _Starts(
        z,
        problem.box.at_bound(z),
        z.new_zeros(n, r),
        torch.zeros_like(feasible),
        feasible,
        torch.zeros_like(feasible),
        torch.full_like(z, torch.nan),
    )
    rows = feasible.nonzero().squeeze(-1)
    return starts, _WorkingSet(rows, torch.ones_like(rows, dtype=torch.bool), problem.take(rows), lin.take(rows))


def _iterate(
    starts: _Starts, work: _WorkingSet, tol: float, guard: Callable[[Problem, torch.Tensor], torch.Tensor] | None = None
) -> None:
    """One SQP iteration of the working set's rows, written into `starts` and `work` in place."""
    sub, lin = work.problem, work.lin
    x, act = starts.z[work.rows], starts.active[work.rows]
    metric2 = 2 * sub.metric
    gradient = matvec(metric2, x)
    hessian = metric2
    if lin.state is not None:
        hessian = metric2 + torch.where(
            starts.curved[work.rows][:, None, None], lin.hessian(starts.multiplier[work.rows]), 0.0
        )
    # Iterates are feasible: the tangential step alone decides convergence (restoration keeps c ~ 0).
    dz, lam = newton_step(hessian, metric2, gradient, lin.jacobian, ~act)
    release_bound(sub.box, x, act, dz, lam, hessian, metric2, gradient, lin.jacobian)

    slope = (gradient * dz).sum(-1)
    base_cost = sub.cost(x)
    # A step that predicts no decrease above the cost's round-off is converged (an
    # ill-conditioned M leaves steps of ~1e-8 that are round-off).
    done = (dz.abs().amax(-1) <= tol) | (slope >= -COST_ROUNDOFF * base_cost)
    # Steps longer than MAX_STEP radians rarely survive the manifold's curvature: shorten them.
    dz = dz * (MAX_STEP / dz.abs().amax(-1).clamp_min(MAX_STEP)).unsqueeze(-1)
    pending = (~(done | ~work.alive)).nonzero().squeeze(-1)
    new_x, new_act, alpha, passed, refused, refused_at = line_search(
        sub, lin, x, act, dz, slope, base_cost, pending, guard
    )
    starts.refused[work.rows[refused]] = refused_at
    accepted = done | passed
    starts.z[work.rows], starts.active[work.rows] = new_x, new_act
    starts.multiplier[work.rows], starts.curved[work.rows] = lam, True
    # A step that no backtracking makes pay, or pays only when shrunk a thousandfold while
    # already tiny, is below round-off: the start has converged.
    finished = work.alive & (done | ~accepted | ((alpha < 1e-3) & (dz.abs().amax(-1) <= 1e3 * tol)))
    finished = finished & ~_flip_half_turns(starts, work, new_x, new_act, finished)
    starts.converged[work.rows[finished]] = (done | (dz.abs().amax(-1) <= 1e3 * tol))[finished]
    work.alive = work.alive & ~finished


def _revised(
    problem: Problem,
    starts: _Starts,
    work: _WorkingSet,
    done: torch.Tensor,
    revise: Revise,
    restore_iter: int,
    begun: torch.Tensor,
    iteration: int,
) -> tuple[_WorkingSet, Problem]:
    """The working set and the problem after `revise` has seen the starts `done` (rows of `problem`
    that finished, R >= 1): those it starts again are restored onto their new constraint and join
    the rows still iterating, with the restoration's linearization (the others keep theirs)."""
    revision = revise(done, starts.z[done], starts.converged[done], starts.refused[done])
    again, problem = revision.again, revision.problem
    starts.feasible[done[~again & ~revision.valid]] = False
    rows = done[again]
    if len(rows) == 0:
        return work, problem
    sub = problem.take(rows)
    z, feasible, lin = _restore(sub, starts.z[rows], True, restore_iter)
    starts.z[rows], starts.feasible[rows], starts.converged[rows] = z, feasible, False
    starts.active[rows], starts.multiplier[rows], starts.curved[rows] = sub.box.at_bound(z), 0.0, False
    starts.refused[rows] = torch.nan
    begun[rows] = iteration
    alive, back = work.alive.nonzero().squeeze(-1), feasible.nonzero().squeeze(-1)
    # Room for the restarted rows' linearizations (any rows of the set; overwritten).
    order = torch.cat([alive, torch.zeros_like(back)])
    merged = work.lin.take(order).owned()
    merged.put_(torch.arange(len(alive), len(order), device=order.device), lin.take(back))
    rows = torch.cat([work.rows[alive], rows[back]])
    # A fresh take: the restarted rows' constraint (their contacts) has changed.
    return _WorkingSet(rows, torch.ones_like(rows, dtype=torch.bool), problem.take(rows), merged), problem


def _restore(
    problem: Problem, z: torch.Tensor, weighted: bool, max_iter: int
) -> tuple[torch.Tensor, torch.Tensor, Linearization]:
    """`restoration.restore` onto the constraint's `restoring()` form; the linearization returned
    is the constraint's own (the one the iterations use). A push onto that relaxation (the
    collision-free refinement's contacts) keeps the periodic entries on their sheet."""
    relaxed = problem.constraint.restoring()
    onto = problem if relaxed is problem.constraint else problem.replace_constraint(relaxed)
    z, feasible, lin = restore(
        onto, z, weighted=weighted, max_iter=max_iter, damping=1e-3, tol=RESIDUAL_TOL, wrap=onto is problem
    )
    return z, feasible, (lin if onto is problem else problem.linearize(z).owned())


def _flip_half_turns(
    starts: _Starts, work: _WorkingSet, new_x: torch.Tensor, new_act: torch.Tensor, finished: torch.Tensor
) -> torch.Tensor:
    """Finished rows with a periodic entry on +-pi that is cheaper from the other side: flipped there, to go on.

    The same configuration seen from the other side of the half-turn may cost less (a
    correlated M), so minima are minima of the wrapped cost and not of one sheet of it.
    Returns which working rows were flipped (W,).
    """
    box = work.problem.box
    flip = _cheaper_across(work.problem, new_x, new_act) & finished.unsqueeze(-1)
    flipped = flip.any(-1)
    if flipped.any():
        rows, joints = flip.nonzero().unbind(-1)
        opposite = torch.where(box.at_upper(new_x), box.lower, box.upper)
        starts.z[work.rows[rows], joints] = opposite[rows, joints]
    return flipped


def _merge_duplicates(problem: Problem, starts: _Starts, work: _WorkingSet, blocks: StartBlocks) -> None:
    """Stop the running starts heading for a cheaper start's minimum (reported infeasible)."""
    running = work.alive.nonzero().squeeze(-1)
    merged = cheaper_duplicates(problem, starts.z, starts.feasible, work.rows[running], blocks)
    starts.feasible[work.rows[running[merged]]] = False
    work.alive[running[merged]] = False


def _polish(problem: Problem, starts: _Starts) -> None:
    """A last Newton retraction of every feasible start to POLISH_TOL, where it converges."""
    rows = starts.feasible.nonzero().squeeze(-1)
    polished, _, ok, _ = retract(
        problem.take(rows), starts.z[rows], starts.active[rows], max_iter=RETRACT_ITER, tol=POLISH_TOL
    )
    starts.z[rows[ok]] = polished[ok]


def _cheaper_across(problem: Problem, z: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
    """For each entry on a periodic bound, whether flipping it to the opposite bound lowers the cost.

    Only the cheapest flip per row is marked: bool (N, d).
    """
    candidates = active & problem.box.periodic
    if not candidates.any():
        return candidates
    base = problem.cost(z)
    # z^T M z changes by -4 z_i (M z)_i + 4 M_ii z_i^2 when z_i becomes -z_i.
    mz = (problem.metric @ z.unsqueeze(-1)).squeeze(-1)
    change = -4 * z * mz + 4 * problem.metric.diagonal(dim1=-2, dim2=-1) * z * z
    change = torch.where(candidates, change, torch.inf)
    best, index = change.min(-1)
    mark = torch.zeros_like(candidates)
    rows = (best < -1e-12 * base.clamp_min(1e-300)).nonzero().squeeze(-1)
    mark[rows, index[rows]] = True
    return mark
