"""The global strategies: which starts each problem's local refinements run from.

`curve` samples the planar arm's analytic solution curve (global up to the sampling
resolution); `multistart` refines q_start, then starts drawn in the metric ellipsoid that the
first minimum defines and uniformly within the limits (any robot, any constraint). Each
returns the refinements of K starts per problem (problem-major) and which starts exist (N, K).
A position target beyond the robot's reach (`beyond_reach`) skips the search: the planar arm
stretched toward it is its closest configuration in closed form; elsewhere a few
restorations, which end at the closest points they reach, stand in (`closest_starts`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.projection import planar_curve
from metriclearn.projection.contacts import refine_clear
from metriclearn.projection.options import ProjectOptions
from metriclearn.projection.problem import Problem
from metriclearn.projection.refinement import Refinement
from metriclearn.projection.restoration import RESIDUAL_TOL, closest, restore
from metriclearn.projection.result import FEASIBILITY_TOL
from metriclearn.projection.seeds import ellipsoid_seeds, has_table_seeds, table_seeds, uniform_seeds
from metriclearn.projection.sqp import refine

__all__ = [
    "METHODS",
    "curve",
    "multistart",
    "collision_free",
    "search",
    "choose_method",
    "refine_starts",
    "retry_nearly_reached",
    "beyond_reach",
    "closest_starts",
    "FIRST_ITER",
    "CLOSEST_STARTS",
    "TOUCHED_STARTS",
]

#: SQP iterations q_start runs alone before the other starts join it.
FIRST_ITER = 10
#: Multistart: a problem none of whose starts reached the constraint, but one came within this
#: of it (metres or radians), is searched again from this many uniform starts.
RETRY_RESIDUAL = 1e-3
RETRY_STARTS = 128
#: Collision-free search: how many of a problem's starts merged on their way to a minimum are
#: refined again with the clearances, the cheapest first.
CLEAR_RESTARTS = 4
#: ... where the cheapest minimum collides, a search of fewer than RETRY_CLEAR_STARTS starts goes
#: on from this many more ...
TOUCHED_STARTS = 16
#: ... and a problem without a collision-free KKT point found is searched once more from this many starts.
RETRY_CLEAR_STARTS = 96
#: Restorations (q_start's, M-weighted, and uniform ones) that look for the closest point to
#: a target beyond reach, instead of the full search.
CLOSEST_STARTS = 4
#: LM iterations of those restorations (they cannot converge: they only bring the starts near
#: the closest point), then Newton iterations that take each to it (`restoration.closest`).
CLOSEST_RESTORE_ITER = 30
CLOSEST_ITER = 20

Method = Callable[[Problem, ProjectOptions, torch.Generator], tuple[Refinement, torch.Tensor]]


def refine_starts(
    problem: Problem, starts: torch.Tensor, present: torch.Tensor, options: ProjectOptions, merge: bool = False
) -> Refinement:
    """Refine starts (N, K, d) where present (N, K); absent ones come back infeasible at +inf.

    With `merge` (every start present), starts of a problem heading for the same minimum are
    merged (see `refine`), and the starts are restored onto the constraint in the Euclidean
    metric (they are samples, not the start whose M-closest point matters).
    """
    n, k, d = starts.shape
    rows = present.flatten().nonzero().squeeze(-1)
    owners = torch.arange(n, device=starts.device).repeat_interleave(k)[rows]
    group = k if merge and len(rows) == n * k else None
    found = refine(
        problem.take(owners),
        starts.reshape(n * k, d)[rows],
        max_iter=options.max_iter,
        tol=options.tol,
        group=group,
        weighted=not merge,
    )
    return found.spread(rows, n * k)


def beyond_reach(problem: Problem) -> torch.Tensor:
    """(N,) bool: position targets farther from the base than the end effector can be
    (`Robot.reach_bound`, the sum of the chain's translations; planar3's exact reach)."""
    target = problem.constraint.position_target()
    if target is None:
        return torch.zeros(len(problem), dtype=torch.bool, device=problem.q_start.device)
    return target.norm(dim=-1) > problem.robot.reach_bound


def curve(problem: Problem, options: ProjectOptions, generator: torch.Generator) -> tuple[Refinement, torch.Tensor]:
    """The lowest sampled local minima on the solution curve, refined along it (Brent).

    A target beyond the arm's reach gets the arm stretched toward it (`PlanarArm.stretched`),
    the closest configuration, exact (feasible where it is within FEASIBILITY_TOL). Another
    problem without minima (a target inside the arm's reach that the joint limits keep it
    from) gets q_start's refinement instead, which reports how close the restoration gets.
    """
    if not planar_curve.applies(problem):
        raise MetricLearnError(
            f"method 'curve' needs the planar arm and an EndEffectorPosition; got {problem.robot.name} and "
            f"{problem.constraint.name} (use method='multistart' or 'auto')"
        )
    arcs = planar_curve.Curve.of(problem)
    candidates = planar_curve.curve_candidates(arcs, options.samples, options.keep)
    minima = planar_curve.refine_on_curve(arcs, candidates)
    n, k = candidates.present.shape
    present = candidates.present & torch.isfinite(
        minima.cost
    )  # dropped: an arc end that another arc continues downhill
    beyond = beyond_reach(problem)
    empty = ~present.any(-1) & ~beyond
    fallback = refine_starts(problem, problem.q_start.unsqueeze(1), empty.unsqueeze(-1), options)
    stretched = problem.robot.stretched(problem.constraint.position_target())
    stretched_cost = problem.cost(problem.lift(stretched))
    reached = problem.constraint.linearize(problem.robot, stretched).residual.abs().amax(-1) <= FEASIBILITY_TOL
    last = fallback.where(beyond, Refinement(stretched, stretched_cost, reached, torch.ones_like(beyond)))
    sampled = Refinement(minima.q, torch.where(present, minima.cost, torch.inf), present, minima.converged & present)
    found = Refinement.cat([sampled, last.view(n, 1)], 1).flatten()
    return found, torch.cat([present, (empty | beyond).unsqueeze(-1)], 1)


def closest_starts(problem: Problem, count: int, generator: torch.Generator) -> tuple[Refinement, torch.Tensor]:
    """Restorations of q_start (M-weighted) and count - 1 uniform starts (Euclidean), for
    problems that no configuration solves: each ends at the closest point it reaches, and
    `select` takes the closest of them, the cheapest where several are as close. No SQP runs
    (there is no feasible point to descend from). Returns N * count refinements and (N, count)."""
    n, d = problem.q_start.shape
    starts = torch.cat([problem.q_start.unsqueeze(1), uniform_seeds(problem, count - 1, generator)], 1)
    weighted = torch.zeros(n, count, dtype=torch.bool, device=starts.device)
    weighted[:, 0] = True
    flat = problem.take(torch.arange(n, device=starts.device).repeat_interleave(count))
    z = flat.box.clamp(flat.lift(starts.flatten(0, 1)))[0]
    feasible = torch.zeros(n * count, dtype=torch.bool, device=z.device)
    for kind in (True, False):
        rows = (weighted.flatten() == kind).nonzero().squeeze(-1)
        if len(rows):
            z[rows], feasible[rows], _ = restore(
                flat.take(rows), z[rows], weighted=kind, max_iter=CLOSEST_RESTORE_ITER, damping=1e-3, tol=RESIDUAL_TOL
            )
    z = closest(flat, z, max_iter=CLOSEST_ITER)
    found = Refinement(flat.configuration(z), flat.cost(z), feasible, torch.zeros_like(feasible))
    return found, torch.ones(n, count, dtype=torch.bool, device=z.device)


def multistart(
    problem: Problem, options: ProjectOptions, generator: torch.Generator
) -> tuple[Refinement, torch.Tensor]:
    """`search` for the problems within reach, `closest_starts` for those beyond it (`beyond_reach`)."""
    beyond = beyond_reach(problem)
    if not beyond.any():
        return search(problem, options, generator)
    parts = [(beyond.nonzero().squeeze(-1), min(options.n_starts, CLOSEST_STARTS), closest_starts)]
    within = (~beyond).nonzero().squeeze(-1)
    if len(within):
        parts.append((within, options.n_starts, lambda sub, _, g: search(sub, options, g)))
    n, d, k = len(problem), problem.robot.dof, options.n_starts
    found = Refinement.absent((n, k), d, problem.q_start)
    present = torch.zeros(n, k, dtype=torch.bool, device=beyond.device)
    for rows, width, method in parts:
        part, part_present = method(problem.take(rows), width, generator)
        found = found.put((rows, slice(None, width)), part.view(len(rows), width))
        present[rows, :width] = part_present
    return found.flatten(), present


def search(problem: Problem, options: ProjectOptions, generator: torch.Generator) -> tuple[Refinement, torch.Tensor]:
    """q_start's local minimum, then n_starts - 1 more.

    q_start is refined alone for FIRST_ITER iterations (its cost so far bounds the ellipsoid
    the other starts are drawn in), then continues alongside them. For a position task up to
    `table_starts` of them come from the reach table; of the others ~3/4 are drawn in the
    metric ellipsoid and the rest uniformly. A problem that no start reached but one nearly
    did (a target at the edge of the workspace) is searched again (`retry_nearly_reached`).
    """
    n, d = problem.q_start.shape
    more = options.n_starts - 1
    present = torch.ones(n, 1, dtype=torch.bool, device=problem.q_start.device)
    if more == 0:
        return refine_starts(problem, problem.q_start.unsqueeze(1), present, options), present
    first = refine_starts(
        problem,
        problem.q_start.unsqueeze(1),
        present,
        options.replace(max_iter=min(FIRST_ITER, options.max_iter)),
    )
    # Where q_start reached no feasible point, the ellipsoid of the cheapest radius seen elsewhere stands in.
    radius2 = torch.where(first.feasible, first.cost, torch.nan)
    fallback = radius2.nanmedian() if torch.isfinite(radius2).any() else torch.tensor(1.0, dtype=radius2.dtype)
    radius2 = torch.where(first.feasible, first.cost, fallback)
    n_table = min(options.table_starts, more) if has_table_seeds(problem) else 0
    n_uniform = (more - n_table) // 4
    # q_start's iterate goes first: it keeps its place if it is already converged, and the
    # M-weighted restoration it needed has been done (the others are restored Euclidean).
    seeds = torch.cat(
        [
            first.q.view(n, 1, d),
            table_seeds(problem, n_table, generator),
            ellipsoid_seeds(problem, radius2, more - n_table - n_uniform, generator),
            uniform_seeds(problem, n_uniform, generator),
        ],
        dim=1,
    )
    every = torch.ones(n, more + 1, dtype=torch.bool, device=seeds.device)
    found = refine_starts(problem, seeds, every, options, merge=True)
    return retry_nearly_reached(problem, found, options, generator), every


def retry_nearly_reached(
    problem: Problem, found: Refinement, options: ProjectOptions, generator: torch.Generator
) -> Refinement:
    """`found` (N * K refinements) with the problems none of whose starts reached the constraint,
    but one came within RETRY_RESIDUAL of it, searched again from RETRY_STARTS uniform starts.

    Such a target lies at the edge of the workspace (an arm all but straight): restoration
    from most starts stalls at the straight-arm singularity ~1e-5 m away, from a minority of
    uniform starts it converges. Where the retry finds feasible minima, its K cheapest refinements
    take the problem's K places (winner and runner-up are among them). A target farther than
    RETRY_RESIDUAL from every start's closest point is taken as unreachable and not retried.
    """
    n, d = problem.q_start.shape
    k = len(found.cost) // n
    missed = ~found.feasible.view(n, k).any(-1)
    if not missed.any():
        return found
    rows = missed.nonzero().squeeze(-1)
    closest = problem.take(rows.repeat_interleave(k)).constraint.linearize(
        problem.robot, found.q.view(n, k, d)[rows].flatten(0, 1)
    )
    rows = rows[closest.residual.norm(dim=-1).view(-1, k).amin(-1) <= RETRY_RESIDUAL]
    if len(rows) == 0:
        return found
    sub = problem.take(rows)
    every = torch.ones(len(rows), RETRY_STARTS, dtype=torch.bool, device=rows.device)
    again = refine_starts(sub, uniform_seeds(sub, RETRY_STARTS, generator), every, options, merge=True)
    cost = torch.where(again.feasible, again.cost, torch.inf).view(len(rows), RETRY_STARTS)
    solved = torch.isfinite(cost).any(-1)
    cheapest = cost.argsort(-1)[solved, : min(k, RETRY_STARTS)]
    rows, picked = rows[solved], torch.arange(len(cheapest), device=rows.device).unsqueeze(-1)
    best = again.view(-1, RETRY_STARTS).take(solved).take((picked, cheapest))
    return found.view(n, k).put((rows, slice(None, cheapest.shape[1])), best).flatten()


def collision_free(
    problem: Problem, options: ProjectOptions, generator: torch.Generator
) -> tuple[Refinement, torch.Tensor]:
    """`multistart`, then the collision-free refinement (`contacts.refine_clear`) of q_start, of
    every minimum that collides and of the CLEAR_RESTARTS cheapest starts that stopped short of
    a minimum (merged into another), in place of the start's refinement.

    A minimum that does not collide is a minimum of the constrained problem too (its
    clearances are inactive); one that does is pushed out to contact and slides along it to a
    KKT point of the constrained problem, or is dropped. Starts merged on their way to a
    minimum stopped on the constraint: from there (where clear) and from q_start the
    refinement follows the descent path until it meets an obstacle, then slides along it.
    The search is multistart's, global in the same sense, with TOUCHED_STARTS more starts
    where the cheapest minimum collides (`_search_touched`). A problem left without a
    collision-free KKT point is searched once more with RETRY_CLEAR_STARTS starts
    (`_retry_without_goal`).
    """
    found, present = _search_touched(problem, *multistart(problem, options, generator), options, generator)
    n, k = present.shape
    owners = torch.arange(n, device=present.device).repeat_interleave(k)
    on = present.flatten() & (
        problem.take(owners).constraint.linearize(problem.robot, found.q).residual.abs().amax(-1) <= FEASIBILITY_TOL
    )
    rows = (on & found.feasible).nonzero().squeeze(-1)  # the minima (the stopped starts are pushed out if they collide)
    colliding = torch.zeros_like(on)
    colliding[rows] = problem.clearance.collides(found.q[rows])
    # Where the cheapest minimum is clear it is the constrained optimum (nothing feasible costs
    # less); elsewhere the colliding minima cheaper than the best clear one are refined again (a
    # minimum pushed out of collision costs more than it did).
    minima = torch.where(found.feasible, found.cost, torch.inf).view(n, k)
    clear_best = torch.where(found.feasible & ~colliding, found.cost, torch.inf).view(n, k).amin(-1)
    touched = minima.amin(-1) < clear_best
    hits = colliding
    colliding = colliding & (found.cost.view(n, k) < clear_best[:, None]).flatten()
    if not touched.any():
        return found, present
    # Of the points that stopped short of a minimum, the CLEAR_RESTARTS cheapest per problem.
    stopped = (on & ~found.feasible & touched.repeat_interleave(k)).view(n, k)
    rank = torch.where(stopped, found.cost.view(n, k), torch.inf).argsort(-1).argsort(-1)
    again_rows = ((colliding & found.feasible) | (stopped & (rank < CLEAR_RESTARTS)).flatten()).nonzero().squeeze(-1)
    problems = touched.nonzero().squeeze(-1)
    # One refinement for all: those points, and q_start of every touched problem (an extra start).
    rows_of = torch.cat([owners[again_rows], problems])
    again = refine_clear(
        problem.take(rows_of),
        torch.cat([found.q[again_rows], problem.q_start[problems]]),
        max_iter=options.max_iter,
        tol=options.tol,
        owners=rows_of,
    )
    count = len(again_rows)
    merged = found.put(again_rows, again.take(slice(None, count)))
    redone = torch.zeros_like(hits)
    redone[again_rows] = True
    # A point that collides and was not refined again is no goal.
    merged = dataclasses.replace(merged, feasible=merged.feasible & (~hits | redone))
    starts = torch.ones(len(problems), 1, dtype=torch.bool, device=present.device)
    joined, present = _widened(merged, present, problems, again.take(slice(count, None)), starts)
    return _retry_without_goal(problem, joined, present, options, generator)


def _search_touched(
    problem: Problem, found: Refinement, present: torch.Tensor, options: ProjectOptions, generator: torch.Generator
) -> tuple[Refinement, torch.Tensor]:
    """`found` (N * K refinements) with the problems whose cheapest minimum collides searched
    from E = min(TOUCHED_STARTS, n_starts - 1) more starts (3/4 in the metric ellipsoid of
    q_start's minimum, or of the cheapest one where q_start found none, the rest uniform):
    K + E places each (a single start stays a local solve; a search of RETRY_CLEAR_STARTS or more,
    as wide as the retry's, draws none: a second search would cost its iterations again).

    There the goal is the cheapest clear minimum, or a colliding one pushed out to contact:
    often in a basin other than the global one, which 24 starts find less often (few of the
    ellipsoid's starts descend into such a basin).
    """
    n, k = present.shape
    minima = torch.where(found.feasible, found.cost, torch.inf).view(n, k)
    cheapest = minima.argmin(-1)
    touched = torch.isfinite(minima.amin(-1)) & problem.clearance.collides(
        found.q.view(n, k, -1)[torch.arange(n), cheapest]
    )
    rows = touched.nonzero().squeeze(-1)
    count = min(TOUCHED_STARTS, options.n_starts - 1) if options.n_starts < RETRY_CLEAR_STARTS else 0
    if len(rows) == 0 or count <= 0:
        return found, present
    sub = problem.take(rows)
    radius2 = torch.where(torch.isfinite(minima[rows, 0]), minima[rows, 0], minima[rows].amin(-1))
    n_uniform = count // 4
    seeds = torch.cat(
        [ellipsoid_seeds(sub, radius2, count - n_uniform, generator), uniform_seeds(sub, n_uniform, generator)], 1
    )
    every = torch.ones(len(rows), count, dtype=torch.bool, device=seeds.device)
    return _widened(found, present, rows, refine_starts(sub, seeds, every, options, merge=True), every)


def _widened(
    found: Refinement, present: torch.Tensor, rows: torch.Tensor, extra: Refinement, extra_present: torch.Tensor
) -> tuple[Refinement, torch.Tensor]:
    """`found` (N * K) and `present` (N, K) with the refinements `extra` (R * E) of problems `rows`
    (R,) as E more places each, absent (+inf, infeasible) in the other problems."""
    n, k = present.shape
    width = extra_present.shape[1]
    tail = Refinement.absent((n, width), extra.q.shape[-1], extra.q).put(rows, extra.view(len(rows), width))
    more = torch.zeros(n, width, dtype=torch.bool, device=present.device)
    more[rows] = extra_present
    return Refinement.cat([found.view(n, k), tail], 1).flatten(), torch.cat([present, more], 1)


def _retry_without_goal(
    problem: Problem, found: Refinement, present: torch.Tensor, options: ProjectOptions, generator: torch.Generator
) -> tuple[Refinement, torch.Tensor]:
    """Problems on whose constraint no collision-free KKT point was found (every point found
    collides, or only a clear point a refinement stopped at), searched once more from
    RETRY_CLEAR_STARTS starts: their K places go to the retry's K cheapest refinements."""
    n, k = present.shape
    owners = torch.arange(n, device=present.device).repeat_interleave(k)
    none = ~(found.feasible & found.converged & present.flatten()).view(n, k).any(-1)
    reached = (
        (problem.take(owners).constraint.linearize(problem.robot, found.q).residual.abs().amax(-1) <= FEASIBILITY_TOL)
        .view(n, k)
        .any(-1)
    )
    rows = (none & reached).nonzero().squeeze(-1)
    if len(rows) == 0 or options.n_starts >= RETRY_CLEAR_STARTS:
        return found, present
    again, again_present = collision_free(problem.take(rows), options.replace(n_starts=RETRY_CLEAR_STARTS), generator)
    width = again_present.shape[1]
    cost = torch.where(again.feasible & again_present.flatten(), again.cost, torch.inf).view(len(rows), width)
    order = cost.argsort(-1)[:, :k]
    picked = (torch.arange(len(rows), device=rows.device)[:, None] * width + order).flatten()
    found = found.view(n, k).put(rows, again.take(picked).view(len(rows), k)).flatten()
    present = present.clone()
    present[rows] = again_present.flatten()[picked].view(len(rows), k)
    return found, present


METHODS: dict[str, Method] = {"curve": curve, "multistart": multistart}


def choose_method(method: str, problem: Problem, keep_branch: bool = False) -> Method:
    """The method's function: 'auto' -> 'curve' where the planar curve applies, else 'multistart'.

    With collision constraints or `keep_branch` (bounds the curve method does not know), the
    search is multistart, followed by the collision-free refinement where there are clearances.
    """
    if method != "auto" and method not in METHODS:
        raise MetricLearnError(f"unknown projection method {method!r}; expected 'auto' or one of {sorted(METHODS)}")
    constrained = problem.clearance is not None or keep_branch
    if method == "curve" and constrained:
        raise MetricLearnError(
            "method 'curve' takes no collision constraints or keep_branch; use method='multistart' or 'auto'"
        )
    if method == "auto":
        method = "curve" if planar_curve.applies(problem) and not constrained else "multistart"
    if method == "multistart" and problem.clearance is not None:
        return collision_free
    return METHODS[method]
