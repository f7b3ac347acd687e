"""Validation of `project`'s inputs: the metric, the start and the constraint (the options: `options`)."""

from __future__ import annotations

import torch

from metriclearn.constraints.constraint import Constraint, as_parameter
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.shapes import broadcast_shapes
from metriclearn.model.metrics import Metric
from metriclearn.robots import Robot
from metriclearn.robots.robot import LIMIT_TOLERANCE

__all__ = [
    "check_metric",
    "matrices_at",
    "module_matrices",
    "check_start",
    "check_constraint",
    "batch_shape",
]

#: Relative asymmetry |M - M^T| / |M| above which a metric is rejected (round-off is far below).
SYMMETRY_TOL = 1e-10


def module_matrices(robot: Robot, metric: Metric, q_start: torch.Tensor) -> torch.Tensor:
    """The matrices of a metric module for the checked starts q_start (..., d): a conditional metric's M(q_start)
    (..., d, d), one per problem; a constant one's `matrix()` (d, d). Detached, float64, on q_start's device.

    MetricLearnError when the module is for another number of joints or other continuous joints than the robot's.
    """
    continuous = [bool(c) for c in robot.continuous.tolist()]
    own = [bool(c) for c in metric.continuous.tolist()]
    if metric.dof != robot.dof or own != continuous:
        raise MetricLearnError(
            f"M is a {type(metric).__name__} metric of {metric.dof} joints with continuous joints {own}; expected "
            f"{robot.name}'s {robot.dof} joints {robot.joint_names} with continuous {continuous}"
        )
    with torch.no_grad():
        matrices = metric.matrix(q_start.to(metric.continuous.device)) if metric.conditional else metric.matrix()
    return matrices.detach().to(device=q_start.device, dtype=torch.float64)


def matrices_at(robot: Robot, metric: torch.Tensor | Metric, q_start: torch.Tensor) -> torch.Tensor:
    """One M per start (..., d): (..., d, d), from a (d, d) tensor or a metric module (`module_matrices`)."""
    if isinstance(metric, Metric):
        metric = module_matrices(robot, metric, q_start)
    return torch.as_tensor(metric, dtype=torch.float64).expand(*q_start.shape[:-1], robot.dof, robot.dof)


def check_metric(robot: Robot, metric, q_start: torch.Tensor) -> torch.Tensor:
    """A (..., d, d) symmetric positive-definite float64 metric, or MetricLearnError.

    `metric` is a tensor, or a `metriclearn.model.metrics.Metric` module (e.g. `metriclearn.load_metric`'s), whose
    matrices at the checked starts `q_start` (..., d) it checks (`module_matrices`).
    """
    d = robot.dof
    expected = (
        f"a symmetric positive-definite (..., {d}, {d}) float64 tensor for {robot.name}'s joints {robot.joint_names}, "
        "or a metriclearn Metric module"
    )
    if isinstance(metric, Metric):
        metric = module_matrices(robot, metric, q_start)
    metric = as_parameter(metric, "M", expected)
    if metric.ndim < 2 or metric.shape[-2:] != (d, d):
        raise MetricLearnError(f"M has shape {tuple(metric.shape)}; expected {expected}")
    scale = metric.abs().amax(dim=(-1, -2))
    asymmetry = (metric - metric.transpose(-1, -2)).abs().amax(dim=(-1, -2))
    bad = asymmetry > SYMMETRY_TOL * scale
    if bad.any():
        where = _first(bad)
        raise MetricLearnError(
            f"{_label(where)} is not symmetric (max |M - M^T| = {float(asymmetry[where]):.3g}); expected {expected}"
        )
    _, info = torch.linalg.cholesky_ex(metric)
    if (info != 0).any():
        where = _first(info != 0)
        smallest = float(torch.linalg.eigvalsh(metric[where]).min())
        raise MetricLearnError(
            f"{_label(where)} is not positive definite (smallest eigenvalue {smallest:.3g}); expected {expected}"
        )
    return metric


def check_start(robot: Robot, q_start) -> torch.Tensor:
    """A (..., d) float64 start configuration, or MetricLearnError."""
    d = robot.dof
    q_start = as_parameter(q_start, "q_start", f"a (..., {d}) tensor with joints {robot.joint_names}")
    if q_start.ndim == 0 or q_start.shape[-1] != d:
        raise MetricLearnError(
            f"q_start has shape {tuple(q_start.shape)}; expected (..., {d}) with joints {robot.joint_names}"
        )
    # A limited joint outside its limits is no configuration of the robot (its distances would be measured from an
    # angle the robot cannot hold); a continuous joint may take any angle (its differences are wrapped).
    low, high = robot.lower - LIMIT_TOLERANCE, robot.upper + LIMIT_TOLERANCE  # the tolerance load_dataset checks with
    outside = ~robot.continuous & ~((low <= q_start) & (q_start <= high))  # NaN is outside too
    if outside.any():
        index = tuple(int(i) for i in outside.nonzero()[0])
        j = index[-1]
        where = f"q_start[{', '.join(map(str, index))}]"
        raise MetricLearnError(
            f"{where} = {float(q_start[index]):.6g} ({robot.joint_names[j]}) is outside its limits "
            f"[{float(robot.lower[j]):.6g}, {float(robot.upper[j]):.6g}]; expected a start the robot "
            "can hold (continuous joints may take any angle)"
        )
    return q_start


def check_constraint(robot: Robot, constraint) -> Constraint:
    """The constraint, checked against the robot."""
    if not isinstance(constraint, Constraint):
        raise MetricLearnError(
            f"constraint = {constraint!r}; expected a metriclearn.constraints.Constraint, "
            "e.g. EndEffectorPosition(target), EndEffectorHeight(z) or JointValue(joint, value)"
        )
    constraint.check(robot)
    return constraint


def batch_shape(metric: torch.Tensor, q_start: torch.Tensor, constraint: Constraint) -> torch.Size:
    """The problems' batch shape: M's, q_start's and the constraint's batch shapes broadcast."""
    shapes = {"M": metric.shape[:-2], "q_start": q_start.shape[:-1], "constraint": constraint.batch_shape}
    try:
        return broadcast_shapes(*shapes.values())
    except RuntimeError:
        listed = ", ".join(f"{k} {tuple(v)}" for k, v in shapes.items())
        raise MetricLearnError(
            f"batch shapes do not broadcast: {listed}; expected shapes that broadcast (e.g. M (B, d, d) with q_start (B, d))"
        ) from None


def _first(mask: torch.Tensor) -> tuple[int, ...]:
    """The batch index of the first True entry (an empty tuple for an unbatched mask)."""
    if mask.ndim == 0:
        return ()
    return tuple(int(i) for i in mask.nonzero()[0])


def _label(where: tuple[int, ...]) -> str:
    return "M" if not where else f"M[{', '.join(map(str, where))}]"
