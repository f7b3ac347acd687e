"""Named metric families: cheap or expensive joints, correlated joint pairs, and given metrics.

A metric is named ``FAMILY[:VALUE]`` on a command line:

- ``euclidean``: the identity (no value);
- ``cheap_<joint>`` / ``expensive_<joint>`` with a factor > 1 (default 10): that joint's cost is
  1/factor (cheap) or factor (expensive) times the others' cost of 1;
- ``positive_<a>_<b>`` / ``negative_<a>_<b>`` with a strength in (0, 1) (default 0.9): the
  correlation of joints a and b is +strength or -strength, all others 0. The paper's sign
  convention: M_ab > 0 makes the robot prefer moving a and b in opposite directions, M_ab < 0 in
  the same direction;

where <joint> is shoulder, elbow or wrist and <a>_<b> one of shoulder_elbow, shoulder_wrist,
elbow_wrist. Every matrix comes from `metriclearn.simulation.simulate.metric_from` (unit Frobenius norm).

The joints behind the paper's names (`JOINT_ROLES`): planar3 shoulder, elbow, wrist are its
joints 0, 1, 2. jaco7 follows the paper's loose names as `metriclearn.simulation.ground_truth` records them:
shoulder = joint_2 (index 1, the shoulder pitch), elbow = joint_4 (index 3), wrist = joint_6
(index 5, the wrist pitch, the question generator's wrist too); the rotations joint_1, joint_3,
joint_5 and joint_7 keep cost 1 and no correlation.

A learned metric comes from a checkpoint (`from_checkpoint`, through
`metriclearn.learning.checkpoint.load_metric`; a conditional one, M(q_s), gives each start its
own M through `NamedMetric.at`), any other through `from_matrix`.

>>> from metriclearn import robots
>>> metric = named_metric(robots.load("planar3"), "cheap_elbow:10")
>>> metric.name, [round(v, 4) for v in metric.matrix.diagonal().tolist()]
('cheap_elbow:10', [0.7053, 0.0705, 0.7053])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import load_metric
from metriclearn.model.metrics import Metric
from metriclearn.robots import Robot
from metriclearn.simulation.simulate import metric_from

__all__ = [
    "JOINT_ROLES",
    "FAMILIES",
    "Family",
    "NamedMetric",
    "family_names",
    "named_metric",
    "from_matrix",
    "from_checkpoint",
]

#: The paper's joint names -> joint index, per robot.
JOINT_ROLES: dict[str, dict[str, int]] = {
    "planar3": {"shoulder": 0, "elbow": 1, "wrist": 2},
    "jaco7": {"shoulder": 1, "elbow": 3, "wrist": 5},
}
_PAIRS = (("shoulder", "elbow"), ("shoulder", "wrist"), ("elbow", "wrist"))


@dataclass(frozen=True)
class NamedMetric:
    """A metric to analyse: `name` as tables show it, `family` (its family or "given"), `matrix` (d, d), ||.||_F = 1;
    for a start-dependent metric (a conditional checkpoint) `matrix` is None and `conditional` its module."""

    name: str
    family: str
    matrix: torch.Tensor | None
    conditional: Metric | None = None

    def at(self, starts: torch.Tensor) -> torch.Tensor:
        """M for starts (..., d): the conditional metric's M(q_s) (..., d, d), each scaled to ||.||_F = 1, or the
        constant `matrix` (d, d)."""
        if self.conditional is None:
            return self.matrix
        with torch.no_grad():
            matrices = self.conditional.matrix(torch.as_tensor(starts, dtype=torch.float64))
        return matrices / torch.linalg.matrix_norm(matrices)[..., None, None]


@dataclass(frozen=True)
class Family:
    """A metric family: `parameter` ("factor", "strength" or None), its `default`, its valid range in words, and a builder."""

    name: str
    parameter: str | None
    default: float | None
    valid: Callable[[float], bool]
    expected: str
    build: Callable[[Robot, float | None], torch.Tensor]


def _roles(robot: Robot) -> dict[str, int]:
    if robot.name not in JOINT_ROLES:
        raise MetricLearnError(
            f"no shoulder/elbow/wrist joints known for robot {robot.name!r}; expected one of {sorted(JOINT_ROLES)}"
        )
    return JOINT_ROLES[robot.name]


def _cost_family(joint: str, cheap: bool) -> Callable[[Robot, float | None], torch.Tensor]:
    def build(robot: Robot, factor: float | None) -> torch.Tensor:
        costs = torch.ones(robot.dof, dtype=torch.float64)
        costs[_roles(robot)[joint]] = 1 / factor if cheap else factor
        return metric_from(costs, torch.eye(robot.dof, dtype=torch.float64))

    return build


def _correlation_family(a: str, b: str, sign: float) -> Callable[[Robot, float | None], torch.Tensor]:
    def build(robot: Robot, strength: float | None) -> torch.Tensor:
        roles = _roles(robot)
        correlations = torch.eye(robot.dof, dtype=torch.float64)
        correlations[roles[a], roles[b]] = correlations[roles[b], roles[a]] = sign * strength
        return metric_from(torch.ones(robot.dof, dtype=torch.float64), correlations)

    return build


def _families() -> dict[str, Family]:
    families = {
        "euclidean": Family(
            "euclidean",
            None,
            None,
            lambda _: True,
            "no value",
            lambda robot, _: metric_from(
                torch.ones(robot.dof, dtype=torch.float64), torch.eye(robot.dof, dtype=torch.float64)
            ),
        )
    }
    for joint in ("shoulder", "elbow", "wrist"):
        for kind in ("cheap", "expensive"):
            name = f"{kind}_{joint}"
            families[name] = Family(
                name,
                "factor",
                10.0,
                lambda f: 1 < f < float("inf"),
                "a factor > 1",
                _cost_family(joint, kind == "cheap"),
            )
    for a, b in _PAIRS:
        for sign_name, sign in (("positive", 1.0), ("negative", -1.0)):
            name = f"{sign_name}_{a}_{b}"
            families[name] = Family(
                name, "strength", 0.9, lambda s: 0 < s < 1, "a strength in (0, 1)", _correlation_family(a, b, sign)
            )
    return families


#: Every named family, by name.
FAMILIES: dict[str, Family] = _families()


def family_names() -> list[str]:
    """The names `named_metric` knows, in registry order."""
    return list(FAMILIES)


def named_metric(robot: Robot, spec: str) -> NamedMetric:
    """The metric ``FAMILY[:VALUE]`` for `robot`; MetricLearnError quoting `spec` for an unknown family or a bad value."""
    name, _, text = str(spec).partition(":")
    if name not in FAMILIES:
        raise MetricLearnError(
            f"metric {spec!r}: unknown family {name!r}; expected one of {', '.join(FAMILIES)}, "
            "optionally with ':VALUE' (e.g. cheap_elbow:10, positive_shoulder_wrist:0.9)"
        )
    family = FAMILIES[name]
    if family.parameter is None:
        if text:
            raise MetricLearnError(f"metric {spec!r}: {name} takes no value; expected {name!r}")
        return NamedMetric(name, name, family.build(robot, None))
    try:
        value = float(text) if text else family.default
    except ValueError:
        raise MetricLearnError(
            f"metric {spec!r}: {family.parameter} {text!r} is not a number; expected {family.expected}"
        ) from None
    if not family.valid(value):
        raise MetricLearnError(
            f"metric {spec!r}: {family.parameter} {value:g} is out of range; expected {family.expected}"
        )
    return NamedMetric(f"{name}:{value:g}", name, family.build(robot, value))


def from_matrix(robot: Robot, matrix: torch.Tensor, name: str) -> NamedMetric:
    """A given symmetric positive-definite (d, d) matrix, scaled to ||M||_F = 1, as the metric `name`."""
    m = torch.as_tensor(matrix, dtype=torch.float64)
    d = robot.dof
    if m.shape != (d, d) or not torch.isfinite(m).all():
        raise MetricLearnError(
            f"metric {name!r} has shape {tuple(m.shape)}; expected a finite ({d}, {d}) matrix for "
            f"{robot.name}'s joints {robot.joint_names}"
        )
    if not torch.allclose(m, m.T, rtol=1e-9, atol=1e-12) or torch.linalg.eigvalsh((m + m.T) / 2).min() <= 0:
        raise MetricLearnError(f"metric {name!r} is not symmetric positive definite: {m.tolist()}")
    m = (m + m.T) / 2
    return NamedMetric(name, "given", m / torch.linalg.matrix_norm(m))


def from_checkpoint(robot: Robot, path: str | Path) -> NamedMetric:
    """The learned metric of a metriclearn checkpoint, named ``learned:<path>`` (a conditional one kept as its module,
    `NamedMetric.at` its M per start); MetricLearnError when it is for another robot."""
    metric = load_metric(path)
    continuous = [bool(c) for c in robot.continuous.tolist()]
    if metric.dof != robot.dof or [bool(c) for c in metric.continuous.tolist()] != continuous:
        raise MetricLearnError(
            f"checkpoint {str(path)!r} holds a metric of {metric.dof} joints with continuous joints "
            f"{[bool(c) for c in metric.continuous.tolist()]}; expected {robot.name}'s {robot.dof} "
            f"joints {robot.joint_names} with continuous {continuous}"
        )
    if metric.conditional:
        return NamedMetric(f"learned:{path}", "given", None, metric)
    return from_matrix(robot, metric.matrix(), f"learned:{path}")
