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
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from metriclearn.constraints.constraint import Linearization
from metriclearn.projection.box import Box
from metriclearn.projection.kkt import matvec, newton_step
from metriclearn.projection.problem import Problem
from metriclearn.projection.restoration import restore, retract

__all__ = ["Refinement", "refine", "Revise", "Revision", "RESIDUAL_TOL"]

#: Restoration and retraction keep iterates within this of c = 0 (metres / radians)...
RESIDUAL_TOL = 1e-10
#: ... and the minima found are polished to this by a last Newton retraction.
POLISH_TOL = 1e-12
#: LM iterations allowed to bring a start onto the constraint (most sampled starts need a small
#: fraction of them; near a straight arm convergence is linear and a start may need all of them).
RESTORE_ITER = 200
#: Newton corrections allowed to bring a trial step back onto the constraint.
RETRACT_ITER = 6
#: A bound is released once the step on the current face is this short.
FACE_TOL = 1e-6
#: Relative round-off of the cost z^T M z (with a condition number up to ~1e3 and more).
COST_ROUNDOFF = 1e-14
#: The longest SQP step, radians (the largest entry).
MAX_STEP = 1.0
#: Step-length fractions tried together in each backtracking round. Most steps pass at full
#: length and most of the others at one half: one length per round first (trying several at
#: once costs a trial retraction per length for every rejected step), then several at once, so
#: that stragglers cost a few batched calls, not one call per halving.
BACKTRACKING = ((1.0,), (0.5,), (0.25,), (0.125, 0.0625), (2.0**-5, 2.0**-7, 2.0**-9, 2.0**-11))
#: Trial points (pending rows times the remaining rounds' lengths) up to which the remaining
#: rounds are retracted together in one call: for few rows a call costs its overhead, not its rows.
TOGETHER = 256
#: Running starts closer than this (radians, largest entry of z) to a cheaper start of the same
#: problem are merged into it, every MERGE_EVERY iterations.
MERGE_TOL = 1e-2
MERGE_EVERY = 2
#: The working set is compacted when fewer than this fraction of its rows still iterate.
COMPACT = 2 / 3
#: Armijo sufficient-decrease fraction.
ARMIJO = 1e-4


@dataclass(frozen=True)
class Refinement:
    """Local solutions from N starts, or from a grid of starts (N, K) (`view`).

    q (..., d); cost (...); feasible (...): the restoration reached the constraint; converged
    (...): the last step was shorter than `tol`. An absent start (`absent`) is q = 0 at +inf,
    infeasible and unconverged. The methods return new refinements; none writes in place.

    >>> found = Refinement(torch.ones(2, 3), torch.tensor([1.0, 2.0]), torch.ones(2, dtype=torch.bool),
    ...                    torch.ones(2, dtype=torch.bool))
    >>> wide = found.spread(torch.tensor([0, 2]), 3)
    >>> wide.cost, wide.view(3, 1).q.shape
    (tensor([1., inf, 2.]), torch.Size([3, 1, 3]))
    """

    q: torch.Tensor
    cost: torch.Tensor
    feasible: torch.Tensor
    converged: torch.Tensor

    @staticmethod
    def absent(shape: tuple[int, ...], d: int, like: torch.Tensor) -> Refinement:
        """Absent starts of batch `shape`, q of `like`'s dtype and device."""
        flags = torch.zeros(shape, dtype=torch.bool, device=like.device)
        return Refinement(like.new_zeros(*shape, d), like.new_full(shape, torch.inf), flags, flags.clone())

    @staticmethod
    def cat(parts: Sequence[Refinement], dim: int = 0) -> Refinement:
        """Refinements joined along batch dimension `dim`."""
        return Refinement(*(torch.cat([getattr(p, name) for p in parts], dim) for name in _FIELDS))

    def map(self, fn: Callable[[torch.Tensor], torch.Tensor]) -> Refinement:
        """fn applied to every field."""
        return Refinement(*(fn(getattr(self, name)) for name in _FIELDS))

    def take(self, index) -> Refinement:
        """The starts `index` (any index of the batch dimensions)."""
        return self.map(lambda x: x[index])

    def put(self, index, part: Refinement) -> Refinement:
        """A copy with the starts `index` replaced by `part`'s."""

        def written(mine: torch.Tensor, theirs: torch.Tensor) -> torch.Tensor:
            out = mine.clone()
            out[index] = theirs
            return out

        return Refinement(*(written(getattr(self, name), getattr(part, name)) for name in _FIELDS))

    def spread(self, rows: torch.Tensor, n: int) -> Refinement:
        """These starts as rows `rows` of n, absent in the others."""
        return Refinement.absent((n,), self.q.shape[-1], self.q).put(rows, self)

    def where(self, mask: torch.Tensor, other: Refinement) -> Refinement:
        """`other`'s starts where `mask` (the batch shape), these elsewhere."""

        def chosen(mine: torch.Tensor, theirs: torch.Tensor) -> torch.Tensor:
            return torch.where(mask.view(*mask.shape, *([1] * (mine.ndim - mask.ndim))), theirs, mine)

        return Refinement(*(chosen(getattr(self, name), getattr(other, name)) for name in _FIELDS))

    def view(self, *shape: int) -> Refinement:
        """The same starts with batch shape `shape` (e.g. N * K -> (N, K))."""
        batch = self.cost.ndim
        return self.map(lambda x: x.view(*shape, *x.shape[batch:]))

    def flatten(self) -> Refinement:
        """The starts of a grid (N, K) as one batch dimension N * K."""
        batch = self.cost.ndim
        return self.map(lambda x: x.flatten(0, batch - 1))


_FIELDS = ("q", "cost", "feasible", "converged")


@dataclass(frozen=True)
class Revision:
    """What `refine`'s `revise` decides for the R starts that have just finished.

    again (R,) bool: which start again, on `problem`; valid (R,) bool: which of the others are
    answers (the rest are reported infeasible); problem: every row's problem from now on, the
    same rows, metrics and starts, with the restarted rows' constraint revised (a new
    `Problem`; the one `refine` was given is not changed).
    """

    again: torch.Tensor
    valid: torch.Tensor
    problem: Problem


#: `refine`'s `revise(rows, z, converged, refused) -> Revision`.
Revise = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], Revision]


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
    running start within MERGE_TOL of a cheaper start of its problem is stopped (it is heading
    for the same minimum) and reported infeasible, so that it neither costs iterations nor
    counts twice. Each iteration: the Newton step on the active face (`kkt.newton_step`), a
    bound released where its multiplier has the wrong sign (`_release_bound`), the
    backtracking line search (`_line_search`) and the half-turn flip of finished starts
    (`_flip_half_turns`); at the end the minima are polished (`_polish`).
    `guard(sub, z)` (bool (len(sub),)), where given, must hold at every accepted trial point
    besides the decrease (the collision-free refinement's clearances: `contacts`); a start
    whose step it refuses stops there, unconverged. `restore_iter` caps the LM iterations of the
    first restoration. Restorations drive onto `Constraint.restoring()` (the constraint itself,
    or the relaxation the contacts are pushed onto), the iterations onto the constraint.

    `revise(rows, z, converged, refused)`, where given, is shown the starts that have just
    finished (rows of `problem`, their z, whether they converged and the trial point the guard
    refused them, NaN where it refused none) and returns a `Revision`: which to start again,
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
    blocks = None if group is None else _Blocks.of(group, n, device)
    for iteration in itertools.count():
        if blocks is not None and iteration % MERGE_EVERY == MERGE_EVERY - 1 and work.alive.any():
            _merge_duplicates(problem, starts, work, blocks)
        if not work.alive.any():
            break
        work = work.compacted()
        running = work.alive.clone()
        _iterate(starts, work, tol, guard)
        work.alive = work.alive & (iteration + 1 - begun[work.rows] < max_iter)
        if revise is not None:
            work, problem = _revised(
                problem, starts, work, running & ~work.alive, revise, restore_iter, begun, iteration + 1
            )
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
    _release_bound(sub.box, x, act, dz, lam, hessian, metric2, gradient, lin.jacobian)

    slope = (gradient * dz).sum(-1)
    base_cost = sub.cost(x)
    # A step that predicts no decrease above the cost's round-off is converged (an
    # ill-conditioned M leaves steps of ~1e-8 that are round-off).
    done = (dz.abs().amax(-1) <= tol) | (slope >= -COST_ROUNDOFF * base_cost)
    # Steps longer than MAX_STEP radians rarely survive the manifold's curvature: shorten them.
    dz = dz * (MAX_STEP / dz.abs().amax(-1).clamp_min(MAX_STEP)).unsqueeze(-1)
    pending = (~(done | ~work.alive)).nonzero().squeeze(-1)
    new_x, new_act, alpha, passed, refused, refused_at = _line_search(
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
    finished: torch.Tensor,
    revise: Revise,
    restore_iter: int,
    begun: torch.Tensor,
    iteration: int,
) -> tuple[_WorkingSet, Problem]:
    """The working set and the problem after `revise` has seen the rows that finished (W,): those
    it starts again are restored onto their new constraint and join the rows still iterating,
    with the restoration's linearization in place of their old one (the others keep theirs)."""
    positions = finished.nonzero().squeeze(-1)
    if len(positions) == 0:
        return work, problem
    done = work.rows[positions]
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
    order = torch.cat([alive, positions[again][back]])
    merged = work.lin.take(order).owned()
    merged.put_(torch.arange(len(alive), len(order), device=order.device), lin.take(back))
    rows = work.rows[order]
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


def _release_bound(
    box: Box,
    x: torch.Tensor,
    act: torch.Tensor,
    dz: torch.Tensor,
    lam: torch.Tensor,
    hessian: torch.Tensor,
    metric2: torch.Tensor,
    gradient: torch.Tensor,
    jacobian: torch.Tensor,
) -> None:
    """Once the current face is nearly solved, release the bound whose multiplier has the wrong sign
    the most, unless the new step would push that entry straight back out; act, dz and lam in place."""
    face_solved = dz.abs().amax(-1) <= FACE_TOL
    stationarity = gradient + matvec(jacobian.transpose(-1, -2), lam)
    wrong = torch.where(box.at_upper(x), stationarity, -stationarity).clamp_min(0.0) * act
    release = face_solved & (wrong.amax(-1) > 1e-10 * gradient.abs().amax(-1).clamp_min(1e-300))
    if not release.any():
        return
    rows = release.nonzero().squeeze(-1)
    joint = wrong[rows].argmax(-1)
    freed = act[rows].clone()
    freed[torch.arange(len(rows)), joint] = False
    dz_r, lam_r = newton_step(hessian[rows], metric2[rows], gradient[rows], jacobian[rows], ~freed)
    upper = box.at_upper(x)[rows].gather(-1, joint[:, None]).squeeze(-1)
    move = dz_r.gather(-1, joint[:, None]).squeeze(-1)
    inward = torch.where(upper, move < 0, move > 0)
    keep = rows[inward]
    act[keep], dz[keep], lam[keep] = freed[inward], dz_r[inward], lam_r[inward]


def _line_search(
    sub: Problem,
    lin: Linearization,
    x: torch.Tensor,
    act: torch.Tensor,
    dz: torch.Tensor,
    slope: torch.Tensor,
    base_cost: torch.Tensor,
    pending: torch.Tensor,
    guard: Callable[[Problem, torch.Tensor], torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Batched Armijo backtracking along dz for the `pending` rows, each trial retracted onto c = 0.

    A step stops at the first bound it would cross, which becomes active. The rounds of
    BACKTRACKING are tried in order; where few trial points remain (at most TOGETHER), the
    remaining rounds are retracted in one call and judged round by round (`_judged`): the same
    decisions, fewer calls. Accepted rows' `lin` is updated in place. Returns the new x and
    active set, the step length alpha (0 where none passed), which rows passed (W,), and the rows
    the guard refused with the longest of their refused trial points, (R,) and (R, d).
    """
    alpha_max, blocking = sub.box.step_to_boundary(x, dz, ~act)
    alpha = torch.zeros_like(alpha_max)
    passed_rows = torch.zeros_like(alpha_max, dtype=torch.bool)
    refused_rows, refused_at = [pending.new_zeros(0)], [x.new_zeros(0, x.shape[-1])]
    new_x, new_act = x.clone(), act.clone()
    done = 0
    while done < len(BACKTRACKING) and len(pending):
        rounds = BACKTRACKING[done:]
        if len(pending) * sum(map(len, rounds)) > TOGETHER:
            rounds = rounds[:1]
        done += len(rounds)
        fractions = sum(rounds, ())
        f = torch.tensor(fractions, dtype=x.dtype, device=x.device)
        rows = pending.repeat_interleave(len(f))  # pending-major, longest step first
        a = alpha_max[rows] * f.repeat(len(pending))
        reach = blocking[rows] & (f == 1.0).repeat(len(pending)).unsqueeze(-1)  # the full step hits the limit
        part = sub.take(rows)
        trial = part.box.clamp(part.box.snap(x[rows] + a.unsqueeze(-1) * dz[rows], reach))[0]
        trial, trial_act, restored, trial_lin = retract(
            part, trial, act[rows] | reach, max_iter=RETRACT_ITER, tol=RESIDUAL_TOL
        )
        f0 = base_cost[rows]
        good = restored & (part.cost(trial) <= f0 + ARMIJO * a * slope[rows] + COST_ROUNDOFF * f0)
        in_round = torch.tensor([i for i, r in enumerate(rounds) for _ in r], device=x.device)
        decided, pick, refused, longest = _judged(part, trial, good.view(len(pending), len(f)), in_round, guard)
        refused_rows.append(pending[refused])
        refused_at.append(trial[longest[refused]])
        passed = decided & ~refused
        pick, winners = pick[passed], pending[passed]
        new_x[winners], new_act[winners], alpha[winners] = trial[pick], trial_act[pick], a[pick]
        lin.put_(winners, trial_lin.take(pick))
        passed_rows[winners] = True
        pending = pending[~decided]
    return new_x, new_act, alpha, passed_rows, torch.cat(refused_rows), torch.cat(refused_at)


def _judged(
    part: Problem,
    trial: torch.Tensor,
    good: torch.Tensor,
    in_round: torch.Tensor,
    guard: Callable[[Problem, torch.Tensor], torch.Tensor] | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The line search's decisions on P rows' trial points (P * F, pending-major, longest step
    first; `good` (P, F): restored with sufficient decrease; `in_round` (F,): each length's
    round). A row is decided in the first round where a trial is good: the guard (where given)
    is asked of that round's good trials, and one it refuses (it would collide) stops the row,
    refused: shorter ones would only creep toward the obstacle, and the caller holds the
    contact instead. Returns decided (P,), the flat index of each row's longest good trial
    (P,), refused (P,) and the flat index of each row's longest refused trial (P,)."""
    p, f = good.shape
    base = torch.arange(p, device=good.device) * f
    decided = good.any(-1)
    first = good.to(torch.int8).argmax(-1)
    ask = good & (in_round == in_round[first].unsqueeze(-1)) & decided.unsqueeze(-1)
    collided = torch.zeros_like(good)
    if guard is not None:
        check = ask.flatten().nonzero().squeeze(-1)
        collided.view(-1)[check] = ~guard(part.take(check), trial[check])
    refused = collided.any(-1)
    return decided, base + first, refused, base + collided.to(torch.int8).argmax(-1)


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


@dataclass(frozen=True)
class _Blocks:
    """Rows grouped by problem: table (B, W) of each problem's rows (-1 pads), and each row's
    problem block (N,) and place in it, position (N,)."""

    table: torch.Tensor
    block: torch.Tensor
    position: torch.Tensor

    @staticmethod
    def of(group: int | torch.Tensor, n: int, device: torch.device) -> _Blocks:
        rows = torch.arange(n, device=device)
        if isinstance(group, int):
            return _Blocks(rows.view(-1, group), rows // group, rows % group)
        block = torch.unique(group, return_inverse=True)[1]
        ordered, order = block.sort(stable=True)
        counts = torch.bincount(block)
        place = torch.empty_like(order)
        place[order] = rows - (counts.cumsum(0) - counts)[ordered]
        table = torch.full((len(counts), int(counts.max())), -1, dtype=torch.long, device=device)
        table[block, place] = rows
        return _Blocks(table, block, place)


def _merge_duplicates(problem: Problem, starts: _Starts, work: _WorkingSet, blocks: _Blocks) -> None:
    """Stop the running starts heading for a cheaper start's minimum (reported infeasible)."""
    running = work.alive.nonzero().squeeze(-1)
    merged = _merged(problem, starts.z, starts.feasible, work.rows[running], blocks)
    starts.feasible[work.rows[running[merged]]] = False
    work.alive[running[merged]] = False


def _polish(problem: Problem, starts: _Starts) -> None:
    """A last Newton retraction of every feasible start to POLISH_TOL, where it converges."""
    rows = starts.feasible.nonzero().squeeze(-1)
    polished, _, ok, _ = retract(
        problem.take(rows), starts.z[rows], starts.active[rows], max_iter=RETRACT_ITER, tol=POLISH_TOL
    )
    starts.z[rows[ok]] = polished[ok]


def _merged(
    problem: Problem, z: torch.Tensor, feasible: torch.Tensor, live: torch.Tensor, blocks: _Blocks
) -> torch.Tensor:
    """Which running starts lie within MERGE_TOL of a cheaper feasible start of the same problem: bool (len(live),).

    Only the problems with running starts are costed (late on, a few of them).
    """
    d, width = z.shape[-1], blocks.table.shape[-1]
    used, owner = torch.unique(blocks.block[live], return_inverse=True)
    table = blocks.table[used]
    rows = table.clamp_min(0).flatten()
    cost = problem.take(rows).cost(z[rows]).view(-1, width)
    score = torch.where(feasible[rows].view(-1, width) & (table >= 0), cost, torch.inf)
    mine = blocks.position[live]
    own_cost = cost[owner, mine]
    gap = (z[rows].view(-1, width, d)[owner] - z[live].unsqueeze(1)).abs().amax(-1)  # (live, width)
    others = score[owner]
    cheaper = (others < own_cost.unsqueeze(-1)) | (
        (others == own_cost.unsqueeze(-1)) & (torch.arange(width, device=z.device) < mine.unsqueeze(-1))
    )
    return ((gap <= MERGE_TOL) & cheaper & torch.isfinite(others)).any(-1)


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
