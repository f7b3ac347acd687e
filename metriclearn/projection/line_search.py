"""The SQP's line search: batched Armijo backtracking along a step, each trial point retracted onto c = 0.

A step stops at the first bound it would cross, which becomes active; the trial points of
several step lengths are retracted together (`BACKTRACKING`), and for few pending rows all the
remaining rounds at once (`TOGETHER`; `TOGETHER_GUARDED` with a guard), so that the rejected
steps of a batch cost a few batched calls. An optional guard (the collision-free refinement's
clearances) must hold at an accepted point; a step it refuses stops its row.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from metriclearn.constraints.constraint import Linearization
from metriclearn.projection.problem import Problem
from metriclearn.projection.restoration import RESIDUAL_TOL, RETRACT_ITER, retract

__all__ = ["ARMIJO", "BACKTRACKING", "COST_ROUNDOFF", "TOGETHER", "TOGETHER_GUARDED", "line_search"]

#: Relative round-off of the cost z^T M z (with a condition number up to ~1e3 and more).
COST_ROUNDOFF = 1e-14
#: Step-length fractions tried together in each backtracking round. Most steps pass at full
#: length and most of the others at one half: one length per round first (trying several at
#: once costs a trial retraction per length for every rejected step), then several at once, so
#: that stragglers cost a few batched calls, not one call per halving.
BACKTRACKING = ((1.0,), (0.5,), (0.25,), (0.125, 0.0625), (2.0**-5, 2.0**-7, 2.0**-9, 2.0**-11))
#: Trial points (pending rows times the remaining rounds' lengths) up to which the remaining
#: rounds are retracted together in one call: for few rows a call costs its overhead, not its rows.
TOGETHER = 256
#: ... and with a guard (the collision-free refinement): its linearizations (the contacts' link
#: points and distances at every correction) cost several times more operations per call.
TOGETHER_GUARDED = 4096
#: Armijo sufficient-decrease fraction.
ARMIJO = 1e-4


def line_search(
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
    BACKTRACKING are tried in order; where few trial points remain (at most TOGETHER; TOGETHER_GUARDED with a guard), the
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
    done, together = 0, TOGETHER if guard is None else TOGETHER_GUARDED
    while done < len(BACKTRACKING) and len(pending):
        rounds = BACKTRACKING[done:]
        if len(pending) * sum(map(len, rounds)) > together:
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
