"""Starts for the multi-start search: q_start, a reach table, the metric's ellipsoid, uniform draws.

Every configuration cheaper than a known feasible point of cost f lies in the ellipsoid
{q : ||wrap(q - q_start)||^2_M <= f}. Drawing starts inside it (rather than uniformly over the
joint box) concentrates them where the global minimum must be: along the metric's cheap
directions, which for an ill-conditioned M are long. A few uniform draws keep the search
global where the first minimum is poor or missing. For a position task, the cheapest (under M,
from q_start) of the reach table's configurations near the target come first (`reach_table`).
"""

from __future__ import annotations

import torch

from metriclearn.model.choice_model import squared_distance
from metriclearn.projection.problem import Problem
from metriclearn.projection.reach_table import reach_table

__all__ = ["uniform_seeds", "ellipsoid_seeds", "table_seeds", "has_table_seeds"]


def has_table_seeds(problem: Problem) -> bool:
    """Whether the constraint fixes an end-effector position, which the reach table is keyed by."""
    return problem.constraint.position_target() is not None


def table_seeds(problem: Problem, count: int, generator: torch.Generator) -> torch.Tensor:
    """The count table configurations within a cell of each target cheapest under M: (N, count, d).

    Where fewer lie near the target (an unreachable or barely reachable one), uniform draws
    fill the remaining places.
    """
    n, d = problem.q_start.shape
    device = problem.q_start.device
    if count == 0:
        return problem.q_start.new_zeros(n, 0, d)
    table = reach_table(problem.robot)
    index, valid = table.near(problem.constraint.position_target().cpu())
    candidates = table.q[index].to(device)  # (N, C, d)
    cost = squared_distance(
        candidates, problem.q_start.unsqueeze(1), problem.metric.unsqueeze(1), problem.robot.continuous
    )
    cost = torch.where(valid.to(device), cost, torch.inf)
    cheapest, chosen = cost.topk(min(count, cost.shape[-1]), dim=-1, largest=False)
    seeds = candidates.gather(1, chosen.unsqueeze(-1).expand(-1, -1, d))
    found = torch.isfinite(cheapest)
    if count > seeds.shape[1]:
        seeds = torch.cat([seeds, seeds.new_zeros(n, count - seeds.shape[1], d)], 1)
        found = torch.cat([found, found.new_zeros(n, count - found.shape[1])], 1)
    return torch.where(found.unsqueeze(-1), seeds, uniform_seeds(problem, count, generator))


def uniform_seeds(problem: Problem, count: int, generator: torch.Generator) -> torch.Tensor:
    """count configurations per problem drawn uniformly within the joint limits: (N, count, d)."""
    n, d = problem.q_start.shape
    return problem.robot.sample(n * count, generator).reshape(n, count, d).to(problem.q_start.device)


def ellipsoid_seeds(problem: Problem, radius2: torch.Tensor, count: int, generator: torch.Generator) -> torch.Tensor:
    """count configurations per problem uniform in {z : z^T M z <= radius2}: (N, count, d).

    radius2 (N,) finite and non-negative. Limited joints are clamped into their limits and
    continuous ones wrapped (the refinement restores the seeds onto the constraint anyway).
    """
    n, d = problem.q_start.shape
    dtype, device = problem.q_start.dtype, problem.q_start.device
    direction = torch.randn(n, count, d, generator=generator, dtype=dtype).to(device)
    radius = torch.rand(n, count, 1, generator=generator, dtype=dtype).to(device) ** (1.0 / d)
    unit_ball = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-300) * radius
    # z = M^(-1/2) u maps the unit ball onto z^T M z <= 1.
    values, vectors = torch.linalg.eigh(problem.metric)
    inverse_root = vectors @ torch.diag_embed(values.rsqrt()) @ vectors.transpose(-1, -2)
    z = radius2.sqrt()[:, None, None] * (inverse_root.unsqueeze(1) @ unit_ball.unsqueeze(-1)).squeeze(-1)
    q = problem.q_start.unsqueeze(1) + z
    robot = problem.robot
    lower, upper = robot.lower.to(device), robot.upper.to(device)
    return torch.where(robot.continuous.to(device), robot.wrap(q), torch.minimum(torch.maximum(q, lower), upper))
