"""Population metrics after the paper's findings, the ground truth of the simulated datasets.

The paper reports its learned metrics qualitatively ("expensive elbow", "~.99 correlation of
shoulder and wrist"); this module turns those words into numbers: a neutral joint costs 1,
an expensive one `EXPENSIVE`, a cheap one `CHEAP`, "cheap by an order of magnitude" and "very
cheap" `VERY_CHEAP`; unstated correlations are 0. Stated correlations that do not form a
positive-definite matrix are replaced by the nearest correlation matrix with eigenvalues >=
`EIGENVALUE_FLOOR` (`metriclearn.simulation.correlation.nearest_correlation`); both are recorded.

Jaco7 joints by index (the paper counts joints from 0 and names them loosely): 0 joint_1
(base rotation, the paper's "shoulder roll"), 1 joint_2 (shoulder pitch), 2 joint_3 (upper-arm
rotation, the paper's "shoulder yaw": its value pi mirrors the elbow's bending direction, as in
the paper's Fig. "constantproblems"), 3 joint_4 (elbow), 4 joint_5 (forearm rotation, the
paper's "wrist roll" that turns the wrist to reach the shelf), 5 joint_6 (wrist pitch),
6 joint_7 (hand rotation; it does not move the end-effector position, kept neutral).

>>> populations("planar3")["closeness"]["expansion"][0]
tensor([0.1000, 1.0000, 1.0000], dtype=torch.float64)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.simulation.correlation import nearest_correlation
from metriclearn.simulation.simulate import metric_from

__all__ = [
    "CRITERIA",
    "EXPENSIVE",
    "CHEAP",
    "VERY_CHEAP",
    "EIGENVALUE_FLOOR",
    "StatedMetric",
    "PAPER_METRICS",
    "populations",
    "describe",
]

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
EXPENSIVE, CHEAP, VERY_CHEAP = 2.0, 0.5, 0.1
EIGENVALUE_FLOOR = 5e-3


@dataclass(frozen=True)
class StatedMetric:
    """Joint costs and the correlations (i, j, value) the paper states; `source` quotes it."""

    costs: tuple[float, ...]
    correlations: tuple[tuple[int, int, float], ...]
    source: str

    def stated_matrix(self) -> torch.Tensor:
        """The stated correlations as a symmetric unit-diagonal matrix (d, d); it may be indefinite."""
        c = torch.eye(len(self.costs), dtype=torch.float64)
        for i, j, value in self.correlations:
            c[i, j] = c[j, i] = value
        return c

    def population(self) -> tuple[torch.Tensor, torch.Tensor]:
        """costs (d,) and a valid correlation matrix (d, d): the stated one unless it has an
        eigenvalue below EIGENVALUE_FLOOR, else its nearest valid replacement."""
        stated = self.stated_matrix()
        if torch.linalg.eigvalsh(stated).min() >= EIGENVALUE_FLOOR:
            return torch.tensor(self.costs, dtype=torch.float64), stated
        return torch.tensor(self.costs, dtype=torch.float64), nearest_correlation(stated, EIGENVALUE_FLOOR)


_PLANAR_CONTRACTION = StatedMetric(
    (1.0, EXPENSIVE, 1.0),
    ((0, 1, 0.5), (0, 2, 0.99), (1, 2, 0.5)),
    "contraction, all criteria: expensive elbow; shoulder-wrist ~.99; shoulder-elbow and elbow-wrist ~.50",
)
_PLANAR_SIMILAR = StatedMetric(
    (VERY_CHEAP, 1.0, 1.0),
    ((0, 1, 0.97), (0, 2, 0.4), (1, 2, 0.0)),
    "expansion similarity/closeness: shoulder-elbow ~.97, shoulder-wrist ~.4, elbow-wrist negligible, "
    "cheap shoulder (by an order of magnitude)",
)
_JACO_CONTRACTION = StatedMetric(
    (1.0, EXPENSIVE, EXPENSIVE, 1.0, 1.0, 1.0, 1.0),
    (),
    "contraction, all criteria (diagonal): expensive shoulder pitch (1) and shoulder yaw (2)",
)
_JACO_EXPANSION = StatedMetric(
    (VERY_CHEAP, 1.0, VERY_CHEAP, EXPENSIVE, VERY_CHEAP, 1.0, 1.0),
    (),
    "expansion, all criteria (diagonal): expensive elbow (3); very cheap shoulder roll (0), shoulder yaw (2), "
    "wrist roll (4)",
)

#: robot -> criterion -> task -> StatedMetric
PAPER_METRICS: dict[str, dict[str, dict[str, StatedMetric]]] = {
    "planar3": {
        "naturalness": {
            "contraction": _PLANAR_CONTRACTION,
            "expansion": StatedMetric(
                (1.0, EXPENSIVE, CHEAP),
                ((0, 1, 0.3), (1, 2, 0.3), (0, 2, -0.25)),
                "expansion naturalness: shoulder-elbow ~.3, elbow-wrist ~.3, shoulder-wrist ~-.25; "
                "expensive elbow, neutral shoulder, cheap wrist",
            ),
        },
        "similarity": {"contraction": _PLANAR_CONTRACTION, "expansion": _PLANAR_SIMILAR},
        "closeness": {"contraction": _PLANAR_CONTRACTION, "expansion": _PLANAR_SIMILAR},
        "predictability": {
            "contraction": _PLANAR_CONTRACTION,
            "expansion": StatedMetric(
                (1.0, EXPENSIVE, CHEAP),
                ((0, 1, 0.7), (0, 2, -0.65)),
                "expansion predictability: shoulder-elbow ~.70, shoulder-wrist ~-.65 (elbow-wrist not stated: 0); "
                "expensive elbow, neutral shoulder, cheap wrist",
            ),
        },
    },
    "jaco7": {c: {"contraction": _JACO_CONTRACTION, "expansion": _JACO_EXPANSION} for c in CRITERIA},
}


def _stated(robot_name: str) -> dict[str, dict[str, StatedMetric]]:
    if robot_name not in PAPER_METRICS:
        known = sorted(PAPER_METRICS)
        raise MetricLearnError(f"no paper ground truth for robot {robot_name!r}; expected one of {known}")
    return PAPER_METRICS[robot_name]


def populations(robot_name: str) -> dict[str, dict[str, tuple[torch.Tensor, torch.Tensor]]]:
    """criterion -> task -> (costs (d,), correlations (d, d)), ready for `simulate_responses`."""
    return {c: {t: s.population() for t, s in per_task.items()} for c, per_task in _stated(robot_name).items()}


def describe(robot_name: str) -> dict[str, Any]:
    """A YAML-ready record: per criterion and task the stated and used correlations, the costs,
    the normalised population metric and the paper's words."""
    record: dict[str, Any] = {}
    for criterion, per_task in _stated(robot_name).items():
        record[criterion] = {}
        for task, stated in per_task.items():
            costs, used = stated.population()
            record[criterion][task] = {
                "paper": stated.source,
                "costs": costs.tolist(),
                "stated_correlations": stated.stated_matrix().tolist(),
                "correlations": used.tolist(),
                "repaired": not torch.equal(used, stated.stated_matrix()),
                "stated_min_eigenvalue": torch.linalg.eigvalsh(stated.stated_matrix()).min().item(),
                "metric": metric_from(costs, used).tolist(),
            }
    return record
