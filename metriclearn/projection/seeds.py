"""Starts for the multi-start search: q_start, the metric's ellipsoid around it, and uniform draws.

Every configuration that beats a known local minimum of cost f lies in the ellipsoid
{q : ||wrap(q - q_start)||^2_M <= f}. Drawing starts inside it (rather than uniformly over the
joint box) concentrates them where the global minimum must be: along the metric's cheap
directions, which for an ill-conditioned M are long. A few uniform draws keep the search
global where the first minimum is poor or missing.
"""

from __future__ import annotations

import torch

from metriclearn.projection.problem import Problem

__all__ = ["uniform_seeds", "ellipsoid_seeds"]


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
