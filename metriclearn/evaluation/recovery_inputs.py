"""The inputs of a recovery table, checked: the robot, the families, the grid's counts, the simulation settings, the
planted metric and the question pool, each refusal naming the argument and its expected form.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from metriclearn import questions, robots
from metriclearn.data.format import question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.mixture_recovery import MIXTURE
from metriclearn.model.metrics import METRICS, NORMALIZATIONS

__all__ = ["check_settings", "checked_counts", "checked_family", "checked_planted", "question_pool", "robot_of"]


def robot_of(robot: str | robots.Robot) -> robots.Robot:
    return robots.load(robot) if isinstance(robot, str) else robot


def checked_family(family: str) -> str:
    if family not in METRICS and family != MIXTURE:
        raise MetricLearnError(
            f"unknown metric family {family!r}; expected one of {sorted(METRICS)} or {MIXTURE!r} (a mixture's free metric)"
        )
    return family


def checked_counts(values: Sequence[int], name: str) -> list[int]:
    values = list(values)
    if not values or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in values):
        raise MetricLearnError(f"{name}={values!r}; expected a non-empty list of integers >= 1")
    return sorted({int(v) for v in values})


def check_settings(d, replicates, seed, beta, lapse, cost_log_sd, correlation_df, normalization, threads) -> None:
    """MetricLearnError naming the first setting out of its range."""
    if normalization not in NORMALIZATIONS:
        raise MetricLearnError(f"normalization={normalization!r}; expected one of {list(NORMALIZATIONS)}")
    if not (isinstance(replicates, int) and not isinstance(replicates, bool) and replicates >= 1):
        raise MetricLearnError(f"replicates={replicates!r}; expected an integer >= 1")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise MetricLearnError(f"seed={seed!r}; expected an integer >= 0")
    if not beta > 0:
        raise MetricLearnError(f"beta={beta!r}; expected a positive rationality")
    if not 0.0 <= lapse <= 1.0:
        raise MetricLearnError(f"lapse={lapse!r}; expected a probability in [0, 1]")
    if not cost_log_sd >= 0:
        raise MetricLearnError(f"cost_log_sd={cost_log_sd!r}; expected a standard deviation >= 0")
    if correlation_df is not None and not (isinstance(correlation_df, int) and correlation_df >= d):
        raise MetricLearnError(
            f"correlation_df={correlation_df!r}; expected None (null in YAML) or an integer >= d = {d}"
        )
    if threads is not None and not (isinstance(threads, int) and threads >= 1):
        raise MetricLearnError(f"threads={threads!r}; expected None or an integer >= 1")


def checked_planted(planted: torch.Tensor, d: int) -> torch.Tensor:
    """The planted metric as float64 (d, d), exactly symmetric, ||.||_F = 1; MetricLearnError unless SPD."""
    m = torch.as_tensor(planted, dtype=torch.float64)
    if m.shape != (d, d):
        raise MetricLearnError(
            f"planted metric has shape {tuple(m.shape)}; expected ({d}, {d}) for the robot's {d} joints"
        )
    if not torch.isfinite(m).all() or not torch.allclose(m, m.T, rtol=0.0, atol=1e-9 * float(m.abs().max())):
        raise MetricLearnError(
            f"planted metric {m.tolist()} is not a finite symmetric matrix; expected an SPD (d, d) matrix"
        )
    m = (m + m.T) / 2
    if torch.linalg.eigvalsh(m).min() <= 0:
        raise MetricLearnError(
            f"planted metric {m.tolist()} is not positive definite (smallest eigenvalue "
            f"{torch.linalg.eigvalsh(m).min().item():.3g}); expected an SPD (d, d) matrix"
        )
    return m / torch.linalg.matrix_norm(m)


def question_pool(
    robot: robots.Robot, pool, needed: int, task: str, m: int, seed: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """start (Q, d), choices (Q, m, d): the given pool, or `needed` generated questions of `task`."""
    if pool is None:
        if task not in ("contraction", "expansion"):
            raise MetricLearnError(f"task={task!r}; expected 'contraction' or 'expansion'")
        counts = (
            {"n_contraction": needed, "n_expansion": 0}
            if task == "contraction"
            else {"n_contraction": 0, "n_expansion": needed}
        )
        table = questions.generate(robot, m=m, seed=seed, progress=False, **counts)
        _, start, choices = question_tensors(table, robot.joint_names, m, robot.workspace_dim)
        return start, choices
    start, choices = (torch.as_tensor(x, dtype=torch.float64) for x in pool)
    d = robot.dof
    if (
        start.ndim != 2
        or start.shape[1] != d
        or choices.ndim != 3
        or choices.shape[0] != start.shape[0]
        or choices.shape[2] != d
    ):
        raise MetricLearnError(
            f"pool start {tuple(start.shape)}, choices {tuple(choices.shape)}; expected (n, {d}) and (n, m, {d})"
        )
    if needed > start.shape[0]:
        raise MetricLearnError(
            f"questions={needed} but the pool holds {start.shape[0]} questions; expected at most that many"
        )
    return start[:needed], choices[:needed]  # no answers simulated to questions no cell asks
