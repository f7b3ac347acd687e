"""`Constraint`: a batched task constraint c(q) = 0 with its first and second derivatives."""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.shapes import broadcast_shapes
from metriclearn.robots import Robot
from metriclearn.robots.kinematics import EndEffectorState

__all__ = ["Constraint", "Linearization", "Placement", "as_parameter"]


@dataclass(frozen=True)
class Linearization:
    """c, dc/dq and what the constraint's curvature needs, at a batch of configurations.

    residual (..., r); jacobian (..., r, dof). For a constraint of the end-effector position,
    `state` holds the kinematics and `selector` (r, k) maps residual weights to workspace
    weights, so `hessian(weights)` = sum_k w_k d2 c_k / dq dq; for a linear constraint both are
    None and the curvature is zero.
    """

    residual: torch.Tensor
    jacobian: torch.Tensor
    state: EndEffectorState | None = None
    selector: torch.Tensor | None = None

    def hessian(self, weights: torch.Tensor) -> torch.Tensor | None:
        """sum_k w_k d2 c_k / dq dq: weights (..., r) -> (..., dof, dof); None if c is linear."""
        if self.state is None:
            return None
        return self.state.weighted_hessian(weights @ self.selector.to(weights))

    def take(self, index: torch.Tensor) -> Linearization:
        """Rows `index` of a flat linearization."""
        state = None if self.state is None else self.state.take(index)
        jacobian = state.jacobian if self._shared() else self.jacobian[index]
        return Linearization(self.residual[index], jacobian, state, self.selector)

    def owned(self) -> Linearization:
        """A copy whose tensors may be written in place (see `put_`)."""
        state = None if self.state is None else self.state.owned()
        jacobian = state.jacobian if self._shared() else self.jacobian.expand(*self.residual.shape, -1).clone()
        return Linearization(self.residual.clone(), jacobian, state, self.selector)

    def put_(self, index: torch.Tensor, part: Linearization) -> None:
        """Write `part` into rows `index` of an owned linearization, in place."""
        self.residual[index] = part.residual
        if not self._shared():
            self.jacobian[index] = part.jacobian
        if self.state is not None:
            self.state.put_(index, part.state)

    def _shared(self) -> bool:
        # A position constraint's Jacobian is the state's: gathered and written once, not twice.
        return self.state is not None and self.jacobian is self.state.jacobian


@dataclass(frozen=True)
class Placement:
    """A closed form that puts configurations exactly onto a constraint by moving `joints` only.

    place(q, constraint) -> (moved, found): q (N, d) with `joints` moved to the solution on q's
    own branches, and found (N,) where that solution exists; `constraint` holds the N rows'
    parameters.
    """

    joints: tuple[int, ...]
    place: Callable[[torch.Tensor, Constraint], tuple[torch.Tensor, torch.Tensor]]


def as_parameter(value, what: str, example: str) -> torch.Tensor:
    """A float64 tensor from a number, sequence or float64 tensor; `what`/`example` name it in errors."""
    if torch.is_tensor(value):
        if value.dtype != torch.float64:
            raise MetricLearnError(
                f"{what} has dtype {value.dtype}; expected torch.float64 (use .double()), e.g. {example}"
            )
        tensor = value
    else:
        try:
            tensor = torch.as_tensor(value, dtype=torch.float64)
        except (TypeError, ValueError, RuntimeError) as exc:
            raise MetricLearnError(f"{what} = {value!r} is not numeric ({exc}); expected e.g. {example}") from None
    if not torch.isfinite(tensor).all():
        raise MetricLearnError(f"{what} = {value!r} holds non-finite numbers; expected finite values, e.g. {example}")
    return tensor


class Constraint(ABC):
    """A task constraint c(q) = 0 whose parameters may carry leading batch dimensions.

    Subclasses are frozen dataclasses; `event_dims` maps each tensor field to its number of
    trailing non-batch dimensions (a 3-D target: 1, a height: 0), so the solver can broadcast,
    flatten and index the parameters alongside the problems.
    """

    name: ClassVar[str]
    event_dims: ClassVar[dict[str, int]]

    @abstractmethod
    def check(self, robot: Robot) -> None:
        """Raise MetricLearnError if the parameters do not fit `robot`."""

    @abstractmethod
    def size(self, robot: Robot) -> int:
        """r, the number of residual entries."""

    @abstractmethod
    def linearize(
        self, robot: Robot, q: torch.Tensor, second_order: bool = False, kinematics: EndEffectorState | None = None
    ) -> Linearization:
        """c, dc/dq (and the curvature if `second_order`) at q (..., dof), batch shapes broadcast.

        `kinematics`: the end effector's state at q where the caller has it already (with the
        axes or levers second order needs), so that it is not computed twice."""

    def position_target(self) -> torch.Tensor | None:
        """The end-effector point (..., workspace_dim) this constraint fixes, or None if it fixes none.

        A position target gets starts from the robot's reach table and, on the planar arm, the
        solution-curve method.
        """
        return None

    def placements(self, robot: Robot) -> Sequence[Placement]:
        """Closed forms that put q exactly onto the constraint, to try in turn (none by default)."""
        return ()

    def restoring(self) -> Constraint:
        """The constraint a restoration drives starts onto: this one, or a relaxation of it that
        the SQP's iterations then hold (the collision-free contacts: `projection.contacts`)."""
        return self

    def residual(self, robot: Robot, q: torch.Tensor) -> torch.Tensor:
        """c(q): q (..., dof) -> (..., r)."""
        return self.linearize(robot, self._checked(robot, q)).residual

    def jacobian(self, robot: Robot, q: torch.Tensor) -> torch.Tensor:
        """dc/dq: q (..., dof) -> (..., r, dof)."""
        return self.linearize(robot, self._checked(robot, q)).jacobian

    @property
    def batch_shape(self) -> torch.Size:
        """The parameters' broadcast batch shape."""
        shapes = [getattr(self, f).shape[: getattr(self, f).ndim - n] for f, n in self.event_dims.items()]
        return broadcast_shapes(*shapes)

    def map(self, fn: Callable[[torch.Tensor, int], torch.Tensor]) -> Constraint:
        """The same constraint with fn(parameter, event_dims) applied to every tensor field."""
        return dataclasses.replace(self, **{f: fn(getattr(self, f), n) for f, n in self.event_dims.items()})

    def flatten_to(self, shape: torch.Size) -> Constraint:
        """Parameters broadcast to batch `shape` and flattened to one batch dimension."""

        def flat(x: torch.Tensor, n: int) -> torch.Tensor:
            event = x.shape[x.ndim - n :]
            return x.expand(torch.Size(shape) + event).reshape(-1, *event)

        return self.map(flat)

    def take(self, index: torch.Tensor) -> Constraint:
        """Rows `index` of a flattened constraint."""
        return self.map(lambda x, n: x[index])

    def _checked(self, robot: Robot, q: torch.Tensor) -> torch.Tensor:
        self.check(robot)
        if not torch.is_tensor(q) or q.dtype != torch.float64 or q.ndim == 0 or q.shape[-1] != robot.dof:
            shape = tuple(q.shape) if torch.is_tensor(q) else type(q).__name__
            raise MetricLearnError(
                f"{self.name}: q is {shape}; expected a float64 tensor (..., {robot.dof}) with joints {robot.joint_names}"
            )
        return q
