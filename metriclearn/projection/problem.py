"""`Problem`: a flat batch of projection problems in the lifted difference z = q - q_start."""

from __future__ import annotations

from functools import cached_property

import torch

from metriclearn.constraints.clearance import Clearance
from metriclearn.constraints.constraint import Constraint, Linearization
from metriclearn.model.choice_model import squared_norm
from metriclearn.projection.box import Box
from metriclearn.robots import Robot

__all__ = ["Problem"]


class Problem:
    """N problems min_z z^T M z s.t. c(q_start + z) = 0, z in `box`.

    z is the difference from the start with continuous joints lifted into [-pi, pi], so z^T M z
    is the wrapped squared M-distance ||wrap(q - q_start)||^2_M. metric (N, d, d) symmetric
    positive definite; metric_inverse (N, d, d); q_start (N, d); constraint flattened to N rows.

    `take` selects rows without copying: each field is gathered from the full batch the first
    time it is used (the solver's inner loops touch few of them).

    >>> from metriclearn import robots
    >>> from metriclearn.constraints import EndEffectorHeight
    >>> arm = robots.load("planar3")
    >>> problem = Problem.build(arm, torch.eye(3, dtype=torch.float64), torch.zeros(2, 3, dtype=torch.float64),
    ...                         EndEffectorHeight(0.5), torch.Size([2]))
    >>> problem.cost(torch.tensor([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]], dtype=torch.float64))
    tensor([0., 5.], dtype=torch.float64)
    """

    def __init__(self, robot: Robot, full: dict, index: torch.Tensor | None = None, clearance: Clearance | None = None):
        self.robot = robot
        self._full = full
        self._index = index
        self.clearance = clearance

    @staticmethod
    def build(
        robot: Robot,
        metric: torch.Tensor,
        q_start: torch.Tensor,
        constraint: Constraint,
        shape: torch.Size,
        clearance: Clearance | None = None,
        keep_branch: bool = False,
    ) -> Problem:
        """Broadcast validated inputs to batch `shape` and flatten them.

        `clearance`: the collision constraints h(q) >= 0 every goal must meet (None: none);
        `keep_branch`: the elbow's bounds are the start's branch (`Box.around`).
        """
        d = robot.dof
        metric = metric.expand(*shape, d, d).reshape(-1, d, d)
        q_start = q_start.expand(*shape, d).reshape(-1, d)
        full = {
            "constraint": constraint.flatten_to(shape),
            "metric": metric,
            "metric_inverse": torch.cholesky_inverse(torch.linalg.cholesky(metric)),
            "q_start": q_start,
            "box": Box.around(robot, q_start, keep_branch),
        }
        return Problem(robot, full, clearance=clearance)

    def _get(self, name: str):
        value = self._full[name]
        if self._index is None:
            return value
        return value.take(self._index) if isinstance(value, (Constraint, Box)) else value[self._index]

    @cached_property
    def constraint(self) -> Constraint:
        return self._get("constraint")

    @cached_property
    def metric(self) -> torch.Tensor:
        return self._get("metric")

    @cached_property
    def metric_inverse(self) -> torch.Tensor:
        return self._get("metric_inverse")

    @cached_property
    def q_start(self) -> torch.Tensor:
        return self._get("q_start")

    @cached_property
    def box(self) -> Box:
        return self._get("box")

    def __len__(self) -> int:
        return len(self._index) if self._index is not None else self._full["q_start"].shape[0]

    def take(self, index: torch.Tensor) -> Problem:
        """Problems `index` (a long tensor; repeats make one row per start)."""
        return Problem(self.robot, self._full, index if self._index is None else self._index[index], self.clearance)

    def replace_constraint(self, constraint: Constraint) -> Problem:
        """These rows with another constraint (flat, one row per problem), the rest shared."""
        full = {name: self._get(name) for name in ("metric", "metric_inverse", "q_start", "box")}
        return Problem(self.robot, {**full, "constraint": constraint}, clearance=self.clearance)

    def lift(self, q: torch.Tensor) -> torch.Tensor:
        """z = wrap(q - q_start) for configurations q (N, d)."""
        return self.robot.wrap(q - self.q_start)

    def configuration(self, z: torch.Tensor) -> torch.Tensor:
        """q = q_start + z with the continuous joints wrapped to (-pi, pi].

        Limited joints are clamped to their limits: z's bounds are limit - q_start, and adding
        q_start back can miss the limit by one unit of round-off.
        """
        lower, upper = (x.to(z.device) for x in (self.robot.lower, self.robot.upper))
        q = self.robot.wrap(self.q_start + z)
        return torch.where(self.box.periodic, q, torch.minimum(torch.maximum(q, lower), upper))

    def cost(self, z: torch.Tensor) -> torch.Tensor:
        """z^T M z: (N, d) -> (N,)."""
        return squared_norm(z, self.metric)

    def linearize(self, z: torch.Tensor) -> Linearization:
        """The constraint's residual, Jacobian and curvature at q_start + z (derivatives in z = in q)."""
        return self.constraint.linearize(self.robot, self.q_start + z, second_order=True)
