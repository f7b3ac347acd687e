"""Validation of `project`'s inputs: the metric, the start, the constraint and the options."""

from __future__ import annotations

import math
import numbers

import torch

from metriclearn.constraints.constraint import Constraint, as_parameter
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.shapes import broadcast_shapes
from metriclearn.robots import Robot
from metriclearn.robots.robot import LIMIT_TOLERANCE

__all__ = [
    "check_metric",
    "check_start",
    "check_constraint",
    "check_options",
    "batch_shape",
    "INTEGER_OPTIONS",
    "POSITIVE_OPTIONS",
]

#: Relative asymmetry |M - M^T| / |M| above which a metric is rejected (round-off is far below).
SYMMETRY_TOL = 1e-10


def check_metric(robot: Robot, metric) -> torch.Tensor:
    """A (..., d, d) symmetric positive-definite float64 metric, or MetricLearnError."""
    d = robot.dof
    expected = (
        f"a symmetric positive-definite (..., {d}, {d}) float64 tensor for {robot.name}'s joints {robot.joint_names}"
    )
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


#: project()'s integer options and their smallest valid value: fewer than 3 samples per arc
#: cannot bracket a minimum, keep = 0 or n_starts = 0 refine nothing (every answer infeasible).
INTEGER_OPTIONS = {"samples": 3, "keep": 1, "n_starts": 1, "table_starts": 0, "max_iter": 1, "seed": 0, "chunk_size": 1}
#: The largest seed torch.Generator.manual_seed takes.
MAX_SEED = 2**64 - 1
#: project()'s real options that must be finite and positive (radians; NaN would stop nothing).
POSITIVE_OPTIONS = ("tol", "distinct_tol")


def check_options(options: dict, defaults: dict) -> dict:
    """`defaults` updated with the user's `options`, each checked; MetricLearnError names the first bad one.

    Integers (`INTEGER_OPTIONS`, Python or NumPy integers, not bools) at least their smallest
    valid value; `tol` and `distinct_tol` finite and positive; `progress` a bool; `threads`
    None or a positive integer. `method` is checked against the methods (`choose_method`).

    >>> check_options({"keep": 5}, {"keep": 3, "tol": 1e-11})
    {'keep': 5, 'tol': 1e-11}
    >>> check_options({"keep": 0}, {"keep": 3})
    Traceback (most recent call last):
    ...
    metriclearn.errors.MetricLearnError: project(): keep = 0; expected an integer >= 1
    """
    unknown = sorted(set(options) - set(defaults))
    if unknown:
        raise MetricLearnError(f"unknown project() options {unknown}; expected some of {sorted(defaults)}")
    checked = {**defaults, **options}
    for name, lowest in INTEGER_OPTIONS.items():
        if name in checked:
            highest = MAX_SEED if name == "seed" else None
            checked[name] = _integer(name, checked[name], lowest, highest)
    for name in POSITIVE_OPTIONS:
        if name in checked:
            value = checked[name]
            if not _real(value) or not math.isfinite(value) or value <= 0:
                raise MetricLearnError(f"project(): {name} = {value!r}; expected a finite number > 0")
            checked[name] = float(value)
    for name in ("progress", "collision_free", "keep_branch"):
        if name in checked and not isinstance(checked[name], bool):
            raise MetricLearnError(f"project(): {name} = {checked[name]!r}; expected True or False")
    if "obstacles" in checked and not isinstance(checked["obstacles"], (list, tuple)):
        raise MetricLearnError(
            f"project(): obstacles = {checked['obstacles']!r}; expected a list of metriclearn.geometry.scene.Sphere / Box"
        )
    if checked.get("threads") is not None:
        checked["threads"] = _integer("threads", checked["threads"], 1, None, "None (leave torch's setting) or ")
    return checked


def _integer(name: str, value, lowest: int, highest: int | None, alternative: str = "") -> int:
    within = (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and value >= lowest
        and (highest is None or value <= highest)
    )
    if not within:
        expected = f"an integer >= {lowest}" if highest is None else f"an integer in [{lowest}, {highest}]"
        raise MetricLearnError(f"project(): {name} = {value!r}; expected {alternative}{expected}")
    return int(value)


def _real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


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
