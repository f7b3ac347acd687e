"""The planar arm's end-effector position task, solved on its analytic solution curve.

For a planar 3-link arm the configurations that put the end effector at a target form a curve,
parameterised by the hand's absolute angle phi (`PlanarArm.ik_curve`, `PlanarArm.hand_angle_arcs`): the wrist sits at
target - l3 (cos phi, sin phi), and two-link inverse kinematics gives two elbow branches. The
wrist point is reachable with the elbow within its limits for phi = heading +- psi,
psi in [psi_lo, psi_hi]: each problem's curve is four arcs, two sides times two branches.

An arc ends where the two branches meet (the elbow straight: a *junction*, where q(psi) has a
square-root singularity), where the elbow reaches a limit (a *limit* end), or where psi reaches
0 or pi and the arc goes on as the other side's (a *continuation*). Each arc is parameterised
by s in [0, 1] through a map that is quadratic at junction ends and linear at the others, so
that q is smooth in s and has a non-zero derivative at every end. Sampling s uniformly, the
lowest local minima of the cost (+inf beyond the wrist limits) are refined inside the bracket
of their neighbours by a safeguarded Newton iteration on the derivative of the cost, after
limit crossings are located exactly; a minimum at a limit is approached from the valid side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from metriclearn.model.choice_model import squared_norm
from metriclearn.projection.problem import Problem
from metriclearn.robots import PlanarArm, wrap_angle
from metriclearn.robots.planar3 import ArcEnd

__all__ = ["applies", "Curve", "Candidates", "CurveMinima", "lifted_cost", "curve_candidates", "refine_on_curve"]
#: The arcs stop this fraction of their length short of their ends, where round-off could
#: put the wrist a hair out of reach.
END_MARGIN = 1e-12
#: Newton's absolute tolerance in the arc parameter s.
S_TOL = 1e-11
#: Central-difference step in s for the cost's first and second derivatives.
FD_STEP = 1e-6


def applies(problem: Problem) -> bool:
    """Whether the curve method fits: a planar 3-link arm (its analytic `ik_curve`) and a position target."""
    return isinstance(problem.robot, PlanarArm) and problem.constraint.position_target() is not None


@dataclass(frozen=True)
class Curve:
    """The arcs of N problems' solution curves and the cost along them.

    An arc point is (s, side, branch): s in [0, 1], side +-1 (phi = heading +- psi), branch 0
    (elbow < pi) or 1. Tensors of arc points lead with the problem dimension N.
    """

    problem: Problem
    psi_lo: torch.Tensor
    psi_hi: torch.Tensor
    reachable: torch.Tensor
    lo_end: torch.Tensor
    hi_end: torch.Tensor
    heading: torch.Tensor

    @staticmethod
    def of(problem: Problem) -> Curve:
        target = problem.constraint.position_target()
        return Curve(problem, *problem.robot.hand_angle_arcs(target), torch.atan2(target[:, 1], target[:, 0]))

    def take(self, index: torch.Tensor) -> Curve:
        """The arcs of problems `index`."""
        fields = (self.psi_lo, self.psi_hi, self.reachable, self.lo_end, self.hi_end, self.heading)
        return Curve(self.problem.take(index), *(x[index] for x in fields))

    def phi(self, s: torch.Tensor, side: torch.Tensor) -> torch.Tensor:
        """The hand angle at arc parameter s on `side`: (N, ...)."""
        shape = (-1,) + (1,) * (s.ndim - 1)
        junction_lo, junction_hi = (
            (self.lo_end == ArcEnd.JUNCTION).view(shape),
            (self.hi_end == ArcEnd.JUNCTION).view(shape),
        )
        # Quadratic at a junction end (q ~ sqrt(psi) there), linear at the others.
        fraction = torch.where(
            junction_lo,
            torch.where(junction_hi, (1 - torch.cos(math.pi * s)) / 2, 1 - torch.cos(math.pi * s / 2)),
            torch.where(junction_hi, torch.sin(math.pi * s / 2), s),
        )
        fraction = END_MARGIN + (1 - 2 * END_MARGIN) * fraction
        psi = self.psi_lo.view(shape) + (self.psi_hi - self.psi_lo).view(shape) * fraction
        return self.heading.view(shape) + side * psi

    def branches(self, s: torch.Tensor, side: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both branches' configurations at arc points (s, side) (N, ...): q (N, ..., 2, 3), valid (N, ..., 2)."""
        shape = (-1,) + (1,) * (s.ndim - 1)
        target = self.problem.constraint.position_target().view(*shape, 2)
        q, valid = self.problem.robot.ik_curve(target, self.phi(s, side))
        return q, valid & self.reachable.view(shape).unsqueeze(-1)

    def configurations(
        self, s: torch.Tensor, side: torch.Tensor, branch: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """q (N, ..., 3) and valid (N, ...) at arc points (s, side, branch) of equal shapes."""
        q, valid = self.branches(s, side)
        q = q.gather(-2, branch[..., None, None].expand(*branch.shape, 1, 3)).squeeze(-2)
        return q, valid.gather(-1, branch[..., None]).squeeze(-1)

    def costs(self, s: torch.Tensor, side: torch.Tensor) -> torch.Tensor:
        """The wrapped cost on both branches at arc points (s, side) (N, ...): (N, ..., 2), +inf where invalid."""
        q, valid = self.branches(s, side)
        return torch.where(valid, lifted_cost(self.problem, q)[0], torch.inf)

    def sheet_cost(
        self, s: torch.Tensor, side: torch.Tensor, branch: torch.Tensor, anchor: torch.Tensor
    ) -> torch.Tensor:
        """The cost at arc points (N, P) in the sheet around `anchor` (N, 3); +inf where invalid.

        In a sheet (see `lifted_cost`) the continuous joints' differences are lifted around the
        anchor, and points where they leave [-pi, pi] are invalid: the cost is smooth there
        even where the wrapped cost jumps (a correlated M at a half-turn difference).
        """
        q, valid = self.configurations(s, side, branch)
        cost, z = lifted_cost(self.problem, q, anchor[:, None, :])
        inside = (z[..., self.problem.box.periodic].abs() <= math.pi).all(-1)
        return torch.where(valid & inside, cost, torch.inf)

    def margin(self, s: torch.Tensor, side: torch.Tensor, branch: torch.Tensor, anchor: torch.Tensor) -> torch.Tensor:
        """The smallest distance to a joint limit or to the sheet's +-pi at arc points (N,) (< 0: outside)."""
        q, _ = self.configurations(s, side, branch)
        arm = self.problem.robot
        limited = ~arm.continuous
        lower, upper = arm.lower[limited].to(q), arm.upper[limited].to(q)
        _, z = lifted_cost(self.problem, q, anchor)
        limits = torch.minimum(q[..., limited] - lower, upper - q[..., limited]).amin(-1)
        periodic = self.problem.box.periodic
        if not periodic.any():  # a limited shoulder (`planar3(shoulder_limits=...)`): no sheet edge
            return limits
        return torch.minimum(limits, (math.pi - z[..., periodic].abs()).amin(-1))


def lifted_cost(
    problem: Problem, q: torch.Tensor, anchor: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """The cost z^T M z of configurations q (N, ..., 3), and z.

    z = wrap(q - q_start), or, with `anchor` (broadcasting against z), anchor + wrap(z - anchor)
    for the continuous joints: a lift that is continuous around the anchor.
    """
    shape = (q.shape[0],) + (1,) * (q.ndim - 2)
    z = problem.robot.wrap(q - problem.q_start.view(*shape, 3))
    if anchor is not None:
        z = torch.where(problem.box.periodic, anchor + wrap_angle(z - anchor), z)
    metric = problem.metric.view(*shape, 3, 3)
    return squared_norm(z, metric), z


@dataclass(frozen=True)
class Candidates:
    """K sampled local minima per problem, (N, K) each: which exist (present), the arc point
    (side +-1, branch 0 or 1, s) and its bracket [lo, hi], the neighbouring samples (the arc's
    end at its ends)."""

    present: torch.Tensor
    side: torch.Tensor
    branch: torch.Tensor
    s: torch.Tensor
    lo: torch.Tensor
    hi: torch.Tensor


@dataclass(frozen=True)
class CurveMinima:
    """The refined candidates: q (N, K, 3), cost (N, K) (+inf where not present or dropped) and
    converged (N, K)."""

    q: torch.Tensor
    cost: torch.Tensor
    converged: torch.Tensor


def curve_candidates(curve: Curve, samples: int, keep: int) -> Candidates:
    """The `keep` (>= 1) lowest local minima of the cost sampled at `samples` (>= 3, both checked
    by `ProjectOptions`) points along each of a problem's four arcs."""
    problem = curve.problem
    dtype, device = problem.q_start.dtype, problem.q_start.device
    s = torch.linspace(0.0, 1.0, samples, dtype=dtype, device=device)
    sides = torch.tensor([1.0, -1.0], dtype=dtype, device=device)
    cost = curve.costs(s.expand(len(problem), 2, samples), sides[:, None])  # (N, side, sample, branch)
    # Local minima along each arc (out-of-range and invalid neighbours count as +inf).
    padded = torch.nn.functional.pad(cost.transpose(-1, -2), (1, 1), value=math.inf).transpose(-1, -2)
    minimum = torch.isfinite(cost) & (cost <= padded[:, :, :-2]) & (cost <= padded[:, :, 2:])
    ranked = torch.where(minimum, cost, torch.inf).flatten(1)
    keep = min(keep, ranked.shape[1])
    best, index = ranked.topk(keep, dim=1, largest=False)
    side_index, rest = index // (samples * 2), index % (samples * 2)
    k, branch = rest // 2, rest % 2
    step = 1.0 / (samples - 1)
    centre = k.to(dtype) * step
    return Candidates(
        torch.isfinite(best),
        sides[side_index],
        branch,
        centre,
        (centre - step).clamp_min(0.0),
        (centre + step).clamp_max(1.0),
    )


def refine_on_curve(curve: Curve, candidates: Candidates, max_iter: int = 60) -> CurveMinima:
    """The local minimum of the cost along each candidate's arc inside its bracket [lo, hi].

    The search runs in the sheet of the candidate's sample (`_SheetCost`). A neighbour beyond a
    joint limit or the sheet is first replaced by the exact crossing (`_crossing`); an end of
    the bracket with the lowest cost is the answer if the cost rises into the bracket (and, at
    an arc end, along the arc that continues it; where it falls there the candidate is
    dropped, the other arc's candidate covering it: `_minima_at_ends`); otherwise a
    safeguarded Newton iteration on the cost's derivative runs inside the bracket (`_newton`)
    until the step is below S_TOL. Values alone would locate a minimum to ~sqrt(eps); the
    derivative's root locates it to ~1e-10. A refinement that ends above its own sample keeps
    the sample, unconverged.
    """
    n, k = candidates.present.shape
    rows = candidates.present.flatten().nonzero().squeeze(-1)
    arcs = curve.take(rows // k)
    side, branch, x, a, b = (
        t.flatten()[rows] for t in (candidates.side, candidates.branch, candidates.s, candidates.lo, candidates.hi)
    )
    start = x.clone()
    cost = _SheetCost(arcs, side, branch, lifted_cost(arcs.problem, arcs.configurations(x, side, branch)[0])[1])
    fx, fa, fb = cost(x), cost(a), cost(b)
    f_start = fx.clone()
    a, fa = _crossing(cost, x, a, fa)
    b, fb = _crossing(cost, x, b, fb)
    x, done, dropped = _minima_at_ends(cost, x, a, b, fx, fa, fb)
    x, done = _newton(cost, x, a, b, done, max_iter)
    # Safeguard: a refinement that ends above its own sample keeps the sample (not converged).
    f_final = cost(x)
    worse = ~(f_final <= f_start)
    x = torch.where(worse, start, x)
    done = done & ~worse
    q, _ = arcs.configurations(x, side, branch)
    final = torch.where(dropped, torch.inf, cost(x))
    final = torch.where(torch.isfinite(final), lifted_cost(arcs.problem, q, cost.anchor)[0], torch.inf)
    converged = done & torch.isfinite(final)
    return CurveMinima(
        _spread(q, rows, n, k, 0.0), _spread(final, rows, n, k, torch.inf), _spread(converged, rows, n, k, False)
    )


@dataclass(frozen=True)
class _SheetCost:
    """The cost along M candidates' arcs, each in the sheet of its sample: the arcs (M rows),
    each candidate's side, branch and anchor (M,) (`Curve.sheet_cost`)."""

    arcs: Curve
    side: torch.Tensor
    branch: torch.Tensor
    anchor: torch.Tensor

    def __call__(
        self, at: torch.Tensor, rows: torch.Tensor | None = None, flip_side: bool = False, flip_branch: bool = False
    ) -> torch.Tensor:
        """The cost at arc parameters `at`, (M,) or (M, J), of the candidates `rows` (every one
        where None), on the other side or branch where flipped: the shape of `at`."""
        c, sd, br, an = (
            (self.arcs, self.side, self.branch, self.anchor)
            if rows is None
            else (self.arcs.take(rows), self.side[rows], self.branch[rows], self.anchor[rows])
        )
        sd, br = -sd if flip_side else sd, 1 - br if flip_branch else br
        at2 = at if at.ndim == 2 else at[:, None]
        out = c.sheet_cost(at2, sd[:, None].expand_as(at2), br[:, None].expand_as(at2), an)
        return out if at.ndim == 2 else out[:, 0]


def _minima_at_ends(
    cost: _SheetCost,
    x: torch.Tensor,
    a: torch.Tensor,
    b: torch.Tensor,
    fx: torch.Tensor,
    fa: torch.Tensor,
    fb: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The candidates (M,) whose minimum is an end of the bracket [a, b]: that end no costlier
    than x, the cost rising from it into the bracket. Returns x moved there, which are done, and
    which of those are dropped (at an arc's end the curve goes on along another arc, downhill)."""
    done = torch.zeros_like(x, dtype=torch.bool)
    dropped = torch.zeros_like(done)
    for end, f_end, end_type in ((a, fa, cost.arcs.lo_end), (b, fb, cost.arcs.hi_end)):
        inward = end + torch.copysign(torch.full_like(end, FD_STEP), (a + b) / 2 - end)
        lowest = ~done & (f_end <= fx)
        rises = lowest & (cost(inward) > f_end)
        # At an arc's end the curve goes on along another arc: the other branch at a junction,
        # the other side at a continuation (both leave the end in the same direction of s).
        arc_end = (end == 0.0) | (end == 1.0)
        junction, continuation = arc_end & (end_type == ArcEnd.JUNCTION), arc_end & (end_type == ArcEnd.CONTINUATION)
        falls = (junction & (cost(inward, flip_branch=True) <= f_end)) | (
            continuation & (cost(inward, flip_side=True) <= f_end)
        )
        x = torch.where(rises, end, x)
        dropped = dropped | (rises & falls)
        done = done | rises
    return x, done, dropped


def _newton(
    cost: _SheetCost, x: torch.Tensor, a: torch.Tensor, b: torch.Tensor, done: torch.Tensor, max_iter: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """The safeguarded Newton iteration on the cost's derivative (central differences) for the
    candidates not done, inside their brackets [a, b] (M,): bisection where Newton leaves the
    bracket or sees no positive curvature, until the step is below S_TOL. Returns x and done."""
    x, a, b, done = x.clone(), a.clone(), b.clone(), done.clone()
    offsets = torch.tensor([-FD_STEP, 0.0, FD_STEP], dtype=x.dtype, device=x.device)
    todo = (~done).nonzero().squeeze(-1)
    for _ in range(max_iter):
        if len(todo) == 0:
            break
        xt, at, bt = x[todo], a[todo], b[todo]
        # Differences centred inside the arc: past its end the map folds back on itself.
        f = cost(xt.clamp(FD_STEP, 1 - FD_STEP)[:, None] + offsets, todo)
        slope = (f[:, 2] - f[:, 0]) / (2 * FD_STEP)
        curvature = (f[:, 2] - 2 * f[:, 1] + f[:, 0]) / (FD_STEP * FD_STEP)
        # The minimum lies on the descending side of x.
        at, bt = torch.where(slope < 0, xt, at), torch.where(slope > 0, xt, bt)
        newton = xt - slope / curvature
        step = torch.where((curvature > 0) & (newton > at) & (newton < bt), newton, (at + bt) / 2) - xt
        x[todo], a[todo], b[todo] = xt + step, at, bt
        finished = (step.abs() <= S_TOL) | (bt - at <= S_TOL) | (slope == 0)
        done[todo] = finished
        todo = todo[~finished]
    return x, done


def _spread(values: torch.Tensor, rows: torch.Tensor, n: int, k: int, fill) -> torch.Tensor:
    """values (R, ...) as rows `rows` of an (N, K, ...) grid, `fill` elsewhere."""
    out = torch.full((n * k, *values.shape[1:]), fill, dtype=values.dtype, device=values.device)
    out[rows] = values
    return out.view(n, k, *values.shape[1:])


def _crossing(
    cost: _SheetCost, inside: torch.Tensor, outside: torch.Tensor, f_outside: torch.Tensor, max_iter: int = 60
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where the arc leaves the valid set (a joint limit, the sheet's +-pi) between `inside` and `outside`.

    All (M,). Illinois (regula falsi) on `Curve.margin`, keeping the end strictly inside;
    returns it (within S_TOL of the crossing) and its cost, `outside` unchanged where it is
    valid.
    """
    crossed = (~torch.isfinite(f_outside)).nonzero().squeeze(-1)
    if len(crossed) == 0:
        return outside, f_outside
    arcs, sd, br, an = cost.arcs.take(crossed), cost.side[crossed], cost.branch[crossed], cost.anchor[crossed]
    good, bad = inside[crossed].clone(), outside[crossed].clone()
    m_good, m_bad = arcs.margin(good, sd, br, an), arcs.margin(bad, sd, br, an)
    kept = torch.zeros_like(good, dtype=torch.long)  # which end the last step kept: -1 good, +1 bad
    todo = torch.ones_like(good, dtype=torch.bool)
    for _ in range(max_iter):
        todo = todo & ((bad - good).abs() > S_TOL)
        if not todo.any():
            break
        trial = good - m_good * (bad - good) / (m_bad - m_good)
        trial = torch.where(torch.isfinite(trial) & ((trial - good) * (trial - bad) < 0), trial, (good + bad) / 2)
        m_trial = arcs.margin(trial, sd, br, an)
        # Strictly inside: at a difference of exactly -pi the wrapped cost is the other sheet's.
        within = todo & (m_trial > 0)
        beyond = todo & (m_trial <= 0)
        # Illinois: halve the margin of an end kept twice in a row, for superlinear convergence.
        m_good = torch.where(within, m_trial, torch.where(beyond & (kept == 1), m_good / 2, m_good))
        m_bad = torch.where(beyond, m_trial, torch.where(within & (kept == -1), m_bad / 2, m_bad))
        good, bad = torch.where(within, trial, good), torch.where(beyond, trial, bad)
        kept = torch.where(within, -1, torch.where(beyond, 1, kept))
    outside, f_outside = outside.clone(), f_outside.clone()
    outside[crossed] = good
    f_outside[crossed] = cost(good, crossed)
    return outside, f_outside
