"""`Projection`, the solver's answer, and the choice of the winner among local minima."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum

import torch

from metriclearn.projection.problem import Problem
from metriclearn.projection.refinement import Refinement

__all__ = ["Projection", "select", "FEASIBILITY_TOL", "STATUS", "Status"]


class Status(IntEnum):
    """Why a problem is (in)feasible: `Projection.status`, with its text in STATUS."""

    FEASIBLE = 0
    UNREACHABLE = 1
    COLLIDING = 2


#: Each Status's reason (`Projection.reasons`).
STATUS = (
    "feasible",
    "no configuration within the joint limits meets the task constraint; q is the closest found",
    "every goal found on the task constraint collides; q is the least costly of them, in collision",
)

#: |c(q)|_inf at or below which a problem counts as solved (metres or radians).
FEASIBILITY_TOL = 1e-9
#: Unsolved problems: points whose residual |c|_2 is within this of the least one are as close,
#: and the cheapest of them is the answer.
CLOSEST_RTOL, CLOSEST_ATOL = 1e-9, 1e-12


@dataclass(frozen=True)
class Projection:
    """The M-nearest configurations under a constraint, for a batch of problems.

    Attributes (batch shape (...) of the broadcast inputs):
        q: (..., d) the best local minimum found (the global one, see `project`); continuous
            joints in (-pi, pi], limited joints within their limits.
        cost: (...) ||wrap(q - q_start)||^2_M at q.
        residual: (..., r) c(q).
        feasible: (...) bool, |c(q)|_inf <= FEASIBILITY_TOL. Where False (an unreachable
            target, a joint value outside the limits) q is the configuration found closest to
            the constraint: the least residual |c(q)|_2, then the least cost among those as
            close (to CLOSEST_RTOL); cost is its (finite) cost. A position target beyond the
            robot's reach gets it without a search; on the planar arm it is the arm
            stretched toward the target, exact (residual |target| - full reach).
        runner_up_q: (..., d) the best local minimum farther than `distinct_tol` (max wrapped
            joint difference) from q; equal to q where there is none.
        runner_up_cost: (...) its cost; +inf where there is none.
        n_candidates: (...) int, the number of distinct feasible local minima found.
        converged: (...) bool, whether q's last SQP step was below tolerance (a KKT point).
        clearance: (...) metres, the signed distance to the nearest collision at q less the
            `margin` (negative: closer than the margin) under the collision constraints asked
            for; NaN where none were.
        status: (...) int, why the problem is (in)feasible: a `Status`, an index of STATUS (`reasons`).
        goal: (...) int, the index of the chosen constraint of a goal set (0 for one constraint).
        mesh_clearance: (...) metres, with verify="mesh" the exact signed distance between the robot's link
            meshes and the scene, and within the robot, at q (`metriclearn.robots.mesh_clearance`); NaN otherwise.

    >>> import metriclearn
    >>> arm = metriclearn.robots.load("planar3")
    >>> q_start = arm.sample(100, torch.Generator().manual_seed(0))
    >>> target = torch.tensor([1.0, 0.8], dtype=torch.float64)
    >>> result = metriclearn.project(arm, torch.eye(3, dtype=torch.float64), q_start,
    ...                              metriclearn.constraints.EndEffectorPosition(target))
    >>> result.q.shape, bool(result.feasible.all()), bool((result.runner_up_cost >= result.cost).all())
    (torch.Size([100, 3]), True, True)
    """

    q: torch.Tensor
    cost: torch.Tensor
    residual: torch.Tensor
    feasible: torch.Tensor
    runner_up_q: torch.Tensor
    runner_up_cost: torch.Tensor
    n_candidates: torch.Tensor
    converged: torch.Tensor
    clearance: torch.Tensor
    status: torch.Tensor
    goal: torch.Tensor
    mesh_clearance: torch.Tensor

    @property
    def reasons(self) -> list[str] | str:
        """STATUS's text for each problem: nested lists of the batch shape (a string unbatched)."""
        texts = [STATUS[i] for i in self.status.reshape(-1).tolist()]
        if self.status.ndim == 0:
            return texts[0]
        return _nested(texts, list(self.status.shape))

    @property
    def has_runner_up(self) -> torch.Tensor:
        """(...) bool, whether a distinct second local minimum was found."""
        return torch.isfinite(self.runner_up_cost)

    def reshape(self, shape: torch.Size) -> Projection:
        """The same answers with batch shape `shape` (from a flat batch)."""
        fields = {}
        for name, value in self.__dict__.items():
            event = value.shape[1:] if name in ("q", "residual", "runner_up_q") else ()
            fields[name] = value.reshape(torch.Size(shape) + event)
        return Projection(**fields)

    def expand(self, shape: torch.Size) -> Projection:
        """The answers broadcast to batch `shape`."""
        fields = {}
        for name, value in self.__dict__.items():
            event = value.shape[self.cost.ndim :]
            fields[name] = value.expand(torch.Size(shape) + event)
        return Projection(**fields)

    @staticmethod
    def choose(answers: list[Projection], chosen: torch.Tensor) -> Projection:
        """Each problem's answer from answers[chosen] (answers of one batch shape (...), chosen (...)
        long), with goal = chosen."""
        shape = chosen.shape
        fields = {}
        for name in answers[0].__dict__:
            stacked = torch.stack([getattr(a, name) for a in answers])
            index = chosen.reshape(1, *shape, *([1] * (stacked.ndim - 1 - len(shape)))).expand(1, *stacked.shape[1:])
            fields[name] = stacked.gather(0, index).squeeze(0)
        return dataclasses.replace(Projection(**fields), goal=chosen)

    @staticmethod
    def cat(parts: list[Projection]) -> Projection:
        """Flat projections joined along the batch dimension."""
        return Projection(**{name: torch.cat([getattr(p, name) for p in parts]) for name in parts[0].__dict__})


def select(problem: Problem, found: Refinement, present: torch.Tensor, distinct_tol: float) -> Projection:
    """The winner and runner-up among K local minima per problem.

    Args:
        problem: N problems.
        found: refinements of N * K starts, problem-major.
        present: (N, K) which starts exist.
    """
    n, k = present.shape
    d = problem.robot.dof
    q = found.q.reshape(n, k, d)
    cost = found.cost.reshape(n, k)
    flat = problem.take(torch.arange(n, device=q.device).repeat_interleave(k))
    res = flat.constraint.linearize(problem.robot, q.reshape(n * k, d)).residual.reshape(n, k, -1)
    # Refinements reported infeasible include starts merged into a cheaper one: not minima.
    feasible = present & found.feasible.reshape(n, k) & (res.abs().amax(-1) <= FEASIBILITY_TOL)
    winner = _winner(cost, res, present, feasible)
    rows = torch.arange(n, device=q.device)
    best_q = q[rows, winner]
    runner_q, runner_cost = _runner_up(problem, q, cost, best_q, feasible, distinct_tol)
    residual = res[rows, winner]
    clearance, chosen = _clearance(problem, best_q, feasible[rows, winner])
    return Projection(
        q=best_q,
        cost=cost[rows, winner],
        residual=residual,
        feasible=chosen,
        runner_up_q=runner_q,
        runner_up_cost=runner_cost,
        n_candidates=_distinct_minima(problem, q, cost, feasible, distinct_tol),
        converged=found.converged.reshape(n, k)[rows, winner],
        clearance=clearance,
        status=_status(problem, chosen, residual),
        goal=torch.zeros(n, dtype=torch.long, device=best_q.device),
        mesh_clearance=torch.full((n,), math.nan, dtype=torch.float64, device=best_q.device),
    )


def _winner(cost: torch.Tensor, res: torch.Tensor, present: torch.Tensor, feasible: torch.Tensor) -> torch.Tensor:
    """Each problem's winning start (N,): the cheapest feasible minimum (costs (N, K)); with none,
    the closest point stands in: least residual |c|_2 (res (N, K, r)), then least cost among
    those as close (to round-off)."""
    score = torch.where(feasible, cost, torch.inf)
    distance = torch.where(present, res.norm(dim=-1), torch.inf)
    closest = distance <= distance.amin(-1, keepdim=True) * (1 + CLOSEST_RTOL) + CLOSEST_ATOL
    fallback = torch.where(closest, cost, torch.inf).argmin(-1)
    return torch.where(feasible.any(-1), score.argmin(-1), fallback)


def _runner_up(
    problem: Problem,
    q: torch.Tensor,
    cost: torch.Tensor,
    best_q: torch.Tensor,
    feasible: torch.Tensor,
    distinct_tol: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The cheapest feasible minimum farther than distinct_tol from the winner best_q (N, d):
    its q (N, d) and cost (N,); the winner at +inf where there is none."""
    distance = problem.robot.wrap(q - best_q.unsqueeze(1)).abs().amax(-1)
    distinct = feasible & (distance > distinct_tol)
    runner = torch.where(distinct, cost, torch.inf).argmin(-1)
    has_runner = distinct.any(-1)
    rows = torch.arange(len(q), device=q.device)
    runner_q = torch.where(has_runner.unsqueeze(-1), q[rows, runner], best_q)
    return runner_q, torch.where(has_runner, cost[rows, runner], math.inf)


def _distinct_minima(
    problem: Problem, q: torch.Tensor, cost: torch.Tensor, feasible: torch.Tensor, distinct_tol: float
) -> torch.Tensor:
    """How many distinct feasible minima each problem has (N,): a feasible start counts unless a
    cheaper (or equal, earlier) one lies within distinct_tol."""
    score = torch.where(feasible, cost, torch.inf)
    order = score.argsort(dim=-1, stable=True)
    rank = order.argsort(-1)
    pairwise = problem.robot.wrap(q.unsqueeze(2) - q.unsqueeze(1)).abs().amax(-1)
    earlier = rank.unsqueeze(2) > rank.unsqueeze(1)
    duplicate = (earlier & (pairwise <= distinct_tol) & feasible.unsqueeze(1)).any(-1)
    return (feasible & ~duplicate).sum(-1)


def _clearance(problem: Problem, best_q: torch.Tensor, chosen: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The winners' clearance (N,) (NaN without collision constraints) and whether each is a
    feasible answer: a colliding winner is not."""
    if problem.clearance is None:
        return torch.full((len(best_q),), math.nan, dtype=best_q.dtype, device=best_q.device), chosen
    clearance = problem.clearance(best_q)
    # The collision-free refinement marks colliding minima infeasible; this holds it for the answer.
    return clearance, chosen & (clearance >= 0)


def _status(problem: Problem, chosen: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """Each answer's STATUS index (N,): feasible, or why not (the constraint missed, or met only in collision)."""
    reached = residual.abs().amax(-1) <= FEASIBILITY_TOL
    return torch.where(
        chosen,
        Status.FEASIBLE,
        torch.where(reached & (problem.clearance is not None), Status.COLLIDING, Status.UNREACHABLE),
    )


def _nested(flat: list, shape: list[int]) -> list:
    if len(shape) == 1:
        return flat
    step = len(flat) // shape[0]
    return [_nested(flat[i * step : (i + 1) * step], shape[1:]) for i in range(shape[0])]
