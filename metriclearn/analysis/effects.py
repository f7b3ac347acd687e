"""The effects of metrics on a robot's choices, measured over seeded draws of contraction and expansion problems.

For each of R draws (independent seeds from `numpy.random.SeedSequence(seed).spawn(R)`) and each
task, `draw_task` gives N start-target problems, their perturbed starts and T collapse targets
with N starts each; every metric and the Euclidean one project them all
(`metriclearn.project` onto `EndEffectorPosition`; a start-dependent metric, a conditional checkpoint's, with
the M of each problem's start, `NamedMetric.at`). Per (metric, task, draw), the quantities
(`quantity_names`; radians, metres, shares in [0, 1]):

- ``displacement_<joint>`` / ``euclidean_displacement_<joint>``: the mean |wrap(q* - q_start)|
  of that joint over the N problems, for the metric's and Euclidean's solutions q*;
- ``joint_distance_to_euclidean``: the mean ||wrap(q_M - q_E)||_2 between the two solutions;
- ``workspace_distance_to_euclidean``: the mean over problems of the mean distance between
  their link points (`robot.points` without the base), metres;
- ``branch_change_share`` / ``euclidean_branch_change_share``: the share of solutions whose elbow
  is on the other side of pi than the start's (planar3 elbow, jaco7 joint_4);
- ``near_tie_share``: ill-conditioning, the share of problems whose best and runner-up minima are
  distinct (`Projection.runner_up_q`) with costs within `tie_tolerance` (relative);
- ``jump_share``: the share of problems whose solution moves by more than `jump_threshold`
  (largest wrapped joint difference) when the start moves by `perturbation` (random direction);
- ``distinct_per_start``: collapse, the number of distinct solutions (within
  `distinct_tolerance`, `measures.distinct_count`) of one target's N starts divided by N,
  averaged over the T targets;
- ``feasible_share``: the share of the N problems solved (targets come from reachable poses, so 1).

`summarize` gives each quantity's mean over the R draws and its Student-t interval
(``_lo``/``_hi``, `t_intervals.mean_interval`).

>>> from metriclearn import robots
>>> from metriclearn.analysis.families import named_metric
>>> arm = robots.load("planar3")
>>> per_draw = measure_effects(arm, [named_metric(arm, "expensive_wrist:10")],
...                            EffectSettings(n_starts=20, n_targets=1, draws=2), progress=False)
>>> table = summarize(per_draw)
>>> sorted(set(table["metric"])), len(table)
(['euclidean', 'expensive_wrist:10'], 4)
>>> bool((table["displacement_wrist"] <= table["euclidean_displacement_wrist"]).all())
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn.analysis.draws import TASKS, TaskDraw, draw_task
from metriclearn.analysis.families import NamedMetric, named_metric
from metriclearn.analysis.measures import (
    branch_changed,
    displacement,
    distinct_count,
    joint_distance,
    jumped,
    near_tie,
    workspace_distance,
)
from metriclearn.analysis.t_intervals import mean_interval
from metriclearn.constraints import EndEffectorPosition
from metriclearn.errors import MetricLearnError
from metriclearn.projection import Projection, project
from metriclearn.robots import Robot

__all__ = ["EffectSettings", "KEYS", "draw_seeds", "quantity_names", "measure_effects", "summarize"]

#: The columns that say what a row is about.
KEYS = ("robot", "metric", "family", "task")


@dataclass(frozen=True)
class EffectSettings:
    """Counts, seeds and tolerances of a measurement (all recorded in effects.json).

    n_starts: N problems per draw and task, and N starts per collapse target.
    n_targets: T collapse targets per draw and task.
    draws: R independent draws (>= 2, for the intervals).
    tie_tolerance: relative cost within which a distinct runner-up makes a near tie.
    perturbation: size of the start's perturbation (radians, Euclidean norm).
    jump_threshold: a perturbed solution farther than this (largest joint difference, radians) jumped.
    distinct_tolerance: solutions closer than this (largest joint difference, radians) are one.
    confidence: of the intervals.
    projection: options for `metriclearn.project` (e.g. {"n_starts": 16}); threads: its torch threads.
    """

    n_starts: int = 200
    n_targets: int = 5
    draws: int = 5
    seed: int = 0
    tie_tolerance: float = 0.05
    perturbation: float = 0.01
    jump_threshold: float = 0.1
    distinct_tolerance: float = 1e-3
    confidence: float = 0.95
    projection: dict[str, Any] = field(default_factory=dict)
    threads: int = 1

    def check(self) -> None:
        """MetricLearnError naming the first setting out of range."""
        if self.n_starts < 1 or not 1 <= self.n_targets <= self.n_starts:
            raise MetricLearnError(
                f"n_starts={self.n_starts}, n_targets={self.n_targets}; expected n_starts >= 1 and "
                "1 <= n_targets <= n_starts"
            )
        if self.draws < 2:
            raise MetricLearnError(f"draws={self.draws}; expected at least 2 (the intervals need them)")
        for name in ("tie_tolerance", "perturbation", "jump_threshold", "distinct_tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise MetricLearnError(f"{name}={value!r}; expected a finite positive number")
        if not 0 < self.confidence < 1:
            raise MetricLearnError(f"confidence={self.confidence!r}; expected a number in (0, 1)")

    def record(self) -> dict[str, Any]:
        return {**asdict(self), "draw_seeds": draw_seeds(self.seed, self.draws)}


def draw_seeds(seed: int, draws: int) -> list[int]:
    """The torch seeds of the R draws: independent children of `numpy.random.SeedSequence(seed)`."""
    return [int(child.generate_state(1, dtype=np.uint64)[0]) for child in np.random.SeedSequence(seed).spawn(draws)]


def quantity_names(robot: Robot) -> list[str]:
    """The measured quantities, in table order (see the module docstring)."""
    joints = list(robot.joint_names)
    return (
        [f"displacement_{j}" for j in joints]
        + [f"euclidean_displacement_{j}" for j in joints]
        + [
            "joint_distance_to_euclidean",
            "workspace_distance_to_euclidean",
            "branch_change_share",
            "euclidean_branch_change_share",
            "near_tie_share",
            "jump_share",
            "distinct_per_start",
            "feasible_share",
        ]
    )


@dataclass(frozen=True)
class _Solved:
    """One metric's projections of one draw: the N problems, their perturbed starts, the collapse starts (T, N)."""

    result: Projection
    perturbed_q: torch.Tensor
    collapse_q: torch.Tensor


def _solve(robot: Robot, metric: NamedMetric, draw: TaskDraw, settings: EffectSettings) -> _Solved:
    """Every problem of the draw projected with `metric` (a start-dependent one at each problem's own start)."""
    n, d = draw.starts.shape
    t = draw.collapse_targets.shape[0]
    starts = torch.cat([draw.starts, draw.perturbed, draw.collapse_starts.reshape(-1, d)])
    targets = torch.cat([draw.targets, draw.targets, draw.collapse_targets.repeat_interleave(n, 0)])
    result = project(
        robot, metric.at(starts), starts, EndEffectorPosition(targets), threads=settings.threads, **settings.projection
    )
    first = Projection(**{k: v[:n] for k, v in result.__dict__.items()})
    return _Solved(first, result.q[n : 2 * n], result.q[2 * n :].reshape(t, n, d))


def _quantities(
    robot: Robot, draw: TaskDraw, solved: _Solved, euclidean: _Solved, settings: EffectSettings
) -> dict[str, float]:
    q, q_e = solved.result.q, euclidean.result.q
    values = {}
    for prefix, answer in (("", q), ("euclidean_", q_e)):
        for name, value in zip(robot.joint_names, displacement(robot, draw.starts, answer).mean(0).tolist()):
            values[f"{prefix}displacement_{name}"] = value
    values["joint_distance_to_euclidean"] = joint_distance(robot, q, q_e).mean().item()
    values["workspace_distance_to_euclidean"] = workspace_distance(robot, q, q_e).mean().item()
    values["branch_change_share"] = branch_changed(robot, draw.starts, q).double().mean().item()
    values["euclidean_branch_change_share"] = branch_changed(robot, draw.starts, q_e).double().mean().item()
    values["near_tie_share"] = near_tie(solved.result, settings.tie_tolerance).double().mean().item()
    values["jump_share"] = jumped(robot, q, solved.perturbed_q, settings.jump_threshold).double().mean().item()
    n = draw.starts.shape[0]
    values["distinct_per_start"] = float(
        np.mean([distinct_count(robot, c, settings.distinct_tolerance) / n for c in solved.collapse_q])
    )
    values["feasible_share"] = solved.result.feasible.double().mean().item()
    return {name: values[name] for name in quantity_names(robot)}


def measure_effects(
    robot: Robot, metrics: Sequence[NamedMetric], settings: EffectSettings = EffectSettings(), progress: bool = True
) -> pd.DataFrame:
    """Every quantity per (metric, task, draw): one row each, columns KEYS, "draw" and `quantity_names(robot)`.

    Euclidean is always measured (first), the baseline of the comparisons; names must be unique.
    """
    settings.check()
    euclidean = named_metric(robot, "euclidean")
    metrics = [euclidean] + [m for m in metrics if m.name != euclidean.name]
    names = [m.name for m in metrics]
    if len(set(names)) != len(names):
        raise MetricLearnError(f"metrics {names}: a name is given twice; expected each metric once")
    rows = []
    with tqdm(
        total=settings.draws * len(TASKS) * len(metrics), desc=f"{robot.name} effects", disable=not progress
    ) as bar:
        for index, seed in enumerate(draw_seeds(settings.seed, settings.draws)):
            generator = torch.Generator().manual_seed(seed)
            for task in TASKS:
                draw = draw_task(robot, task, settings.n_starts, settings.n_targets, settings.perturbation, generator)
                baseline: _Solved | None = None
                for metric in metrics:
                    solved = _solve(robot, metric, draw, settings)
                    if baseline is None:  # the first metric is Euclidean
                        baseline = solved
                    rows.append(
                        {
                            "robot": robot.name,
                            "metric": metric.name,
                            "family": metric.family,
                            "task": task,
                            "draw": index,
                            **_quantities(robot, draw, solved, baseline, settings),
                        }
                    )
                    bar.update()
    return pd.DataFrame(rows)


def summarize(per_draw: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """One row per (robot, metric, task): KEYS, draws, and each quantity's mean over the draws with ``_lo``/``_hi``."""
    quantities = [c for c in per_draw.columns if c not in (*KEYS, "draw")]
    rows = []
    for keys, group in per_draw.groupby(list(KEYS), sort=False):
        row = dict(zip(KEYS, keys), draws=len(group))
        for name in quantities:
            row[name], row[f"{name}_lo"], row[f"{name}_hi"] = mean_interval(group[name].tolist(), confidence)
        rows.append(row)
    return pd.DataFrame(rows)
