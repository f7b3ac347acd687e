"""The start-dependence experiment: how much the best constant metric of one region of starts differs from another's.

The paper (Section "Metrics and Correlations", Fig. "constantproblems") argues that a constant
joint correlation cannot suit every start of the 7-DOF arm: with the shoulder yaw (joint_3) at
0, bending the elbow (joint_4) with a positive shoulder-pitch (joint_2) correlation looks
natural; at pi the same motion is mirrored and needs the opposite sign; at pi/2 the axes are
orthogonal. This module measures it. Participants here judge visual similarity the way the
eye does, by how far the arm moves in space: choice j of a question scores

    u_j = -beta * sum_k ||p_k(q_j) - p_k(q_s)||^2      (p_k: the arm's link points, metres),

with softmax choice probabilities (answers of infinitely many such participants, so no
sampling noise). That preference is a metric in joint space only locally (J^T J at q_s), so
the best constant metric depends on where the starts are. A question asks which of m
configurations near the start looks most like it: its choices move every joint but the hand's
rotation (joint_7, which moves no link point, so its cost could not be identified) from the
start by Gaussian steps and pass the question filters (`questions.admissible`). (With a task
constraint such as the paper's "elbow at 90 degrees" every choice would share the elbow's
change, and the elbow's cost would not be identified either.)

For each region (a band of joint_3 values) half of its questions train a full metric (scale
free: `normalization="free"`, since beta is arbitrary) and half are held out; one metric is
also fitted to the training questions of all regions (the constant metric used everywhere).
`StartDependence.heldout` is the held-out KL of every fit on every region, `lost` the
held-out KL a region loses with the pooled metric (or another region's) instead of its own;
`summary_table` gives each quantity's mean over the draws with its 95% Student-t interval.

>>> result = start_dependence(questions=8, draws=1, seed=0, family="diagonal")
>>> list(result.heldout.columns), len(result.heldout)              # 4 fits (3 bands, pooled) x 3 bands
(['draw', 'fit', 'eval_region', 'kl', 'converged'], 12)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.analysis.t_intervals import mean_interval
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence
from metriclearn.questions.generator import admissible
from metriclearn.robots import Robot

__all__ = [
    "REGIONS",
    "StartDependence",
    "pitch_elbow_correlation",
    "region_questions",
    "start_dependence",
    "summary_table",
    "visual_probabilities",
]

#: name -> (joint index, centre, half width): the paper's three shoulder-yaw (joint_3) starts.
REGIONS: dict[str, tuple[int, float, float]] = {
    "yaw 0": (2, 0.0, 0.3),
    "yaw pi/2": (2, math.pi / 2, 0.3),
    "yaw pi": (2, math.pi, 0.3),
}
ELBOW, PITCH, HAND = 3, 1, 6  # joint_4 (the paper's joint 3), joint_2 (its joint 1, shoulder pitch), joint_7
_CANDIDATES = 64


def region_questions(
    robot: Robot,
    region: tuple[int, float, float],
    n: int,
    m: int,
    step: float,
    generator: torch.Generator,
    max_attempts: int = 200,
) -> tuple[torch.Tensor, torch.Tensor]:
    """n questions with starts in `region`: start (n, d), choices (n, m, d) (the hand's rotation that of the start)."""
    joint, centre, half = region
    starts, choices = [], []
    for _ in range(n * max_attempts):
        if len(starts) == n:
            break
        start = robot.sample(1, generator)[0]
        start[joint] = centre + (2 * torch.rand((), generator=generator, dtype=torch.float64) - 1) * half
        start = torch.where(robot.continuous, robots.wrap_angle(start), start)
        if not bool(admissible(robot, start, start[None])[0]):
            continue
        candidates = start + step * torch.randn(_CANDIDATES, robot.dof, generator=generator, dtype=torch.float64)
        candidates[:, HAND] = start[HAND]
        candidates = torch.where(robot.continuous, robots.wrap_angle(candidates), candidates)
        candidates = candidates[admissible(robot, start, candidates)]
        if len(candidates) >= m:
            starts.append(start)
            choices.append(candidates[:m])
    if len(starts) < n:
        raise MetricLearnError(f"region {region}: found {len(starts)} of {n} questions in {n * max_attempts} draws")
    return torch.stack(starts), torch.stack(choices)


def visual_probabilities(robot: Robot, start: torch.Tensor, choices: torch.Tensor, beta: float) -> torch.Tensor:
    """softmax_j(-beta sum_k ||p_k(q_j) - p_k(q_s)||^2): start (n, d), choices (n, m, d) -> (n, m)."""
    moved = ((robot.points(choices) - robot.points(start)[:, None]) ** 2).sum((-1, -2))
    return torch.softmax(-beta * moved, dim=-1)


def pitch_elbow_correlation(M: torch.Tensor) -> torch.Tensor:
    """corr[joint_2, joint_4] = M_pe / sqrt(M_pp M_ee) of metrics M (..., d, d): (...)."""
    return M[..., PITCH, ELBOW] / (M[..., PITCH, PITCH] * M[..., ELBOW, ELBOW]).sqrt()


@dataclass(frozen=True)
class StartDependence:
    """heldout: one row per (draw, fit, eval_region) with the summed held-out KL (fit: a region's name or
    "pooled"); metrics: per draw, fit -> M (d, d); summary: per draw the quantities of `summarize`."""

    heldout: pd.DataFrame
    metrics: list[dict[str, torch.Tensor]]
    summary: pd.DataFrame


def summarize(heldout: pd.DataFrame, metrics: Mapping[str, torch.Tensor]) -> dict[str, float]:
    """One draw's numbers: per region the correlation corr[joint_2, joint_4] of its metric, the held-out KL it has
    with its own, the pooled and the worst other region's metric; the alignment of region metrics; the KL lost."""
    row: dict[str, float] = {}
    kl = heldout.set_index(["fit", "eval_region"])["kl"]
    names = [r for r in metrics if r != "pooled"]
    for name in names:
        row[f"kl_own[{name}]"] = float(kl[name, name])
        row[f"kl_pooled[{name}]"] = float(kl["pooled", name])
        row[f"kl_worst_other[{name}]"] = max(float(kl[other, name]) for other in names if other != name)
    for name, m in metrics.items():
        row[f"corr_pitch_elbow[{name}]"] = float(pitch_elbow_correlation(m))
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            row[f"alignment[{a} | {b}]"] = float(alignment(metrics[a], metrics[b][None])[0])
    row["kl_lost_pooled"] = sum(row[f"kl_pooled[{n}]"] - row[f"kl_own[{n}]"] for n in names)
    row["kl_own_total"] = sum(row[f"kl_own[{n}]"] for n in names)
    return row


def start_dependence(
    robot: Robot | str = "jaco7",
    regions: Mapping[str, tuple[int, float, float]] = REGIONS,
    questions: int = 150,
    m: int = 4,
    beta: float = 2.0,
    step: float = 0.6,
    draws: int = 3,
    seed: int = 0,
    family: str = "full",
) -> StartDependence:
    """Fit a constant metric of `family` per region and one for all, on half of each region's `questions`; score the rest.

    Every draw makes new questions from a generator seeded by (seed, draw). beta is in 1/m^2, step
    (the choices' joint steps) in radians.
    """
    robot = robots.load(robot) if isinstance(robot, str) else robot
    if questions < 2 or draws < 1 or m < 2 or not beta > 0 or not step > 0:
        raise MetricLearnError(
            f"questions={questions}, draws={draws}, m={m}, beta={beta}, step={step}; expected "
            "questions >= 2 (half train, half held out), draws >= 1, m >= 2, beta > 0, step > 0"
        )
    names = list(regions)
    rows, all_metrics, summaries = [], [], []
    for draw in range(draws):
        generator = torch.Generator().manual_seed(seed * 1_000_003 + draw)
        made = [region_questions(robot, regions[name], questions, m, step, generator) for name in names]
        start = torch.cat([s for s, _ in made])
        choices = torch.cat([c for _, c in made])
        probs = visual_probabilities(robot, start, choices, beta)
        region = torch.arange(len(names)).repeat_interleave(questions)
        train = (torch.arange(len(start)) % questions) < questions // 2
        fits = names + ["pooled"]
        weights = torch.stack([((region == k) & train).double() for k in range(len(names))] + [train.double()])
        fit = fit_batched(
            family,
            robot.dof,
            start,
            choices,
            probs.expand(len(fits), -1, -1),
            weights,
            robot.continuous.tolist(),
            normalization="free",
        )
        metrics = dict(zip(fits, fit.matrices))
        heldout = []
        for f, name in enumerate(fits):
            logp = choice_log_probabilities(fit.matrices[f], start, choices, robot.continuous)
            per_question = kl_divergence(probs, logp)
            for k, target in enumerate(names):
                kl = float(per_question[(region == k) & ~train].sum())
                heldout.append(
                    {"draw": draw, "fit": name, "eval_region": target, "kl": kl, "converged": bool(fit.converged[f])}
                )
        table = pd.DataFrame(heldout)
        rows.append(table)
        all_metrics.append(metrics)
        summaries.append({"draw": draw} | summarize(table, metrics))
    return StartDependence(pd.concat(rows, ignore_index=True), all_metrics, pd.DataFrame(summaries))


def summary_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per quantity of `StartDependence.summary` (every column but ``draw``): quantity, mean, lower, upper, the mean
    over the draws and its 95% Student-t interval (`t_intervals.mean_interval`)."""
    rows = []
    for column in summary.columns.drop("draw"):
        mean, low, high = mean_interval(summary[column].to_numpy(dtype=np.float64))
        rows.append({"quantity": column, "mean": mean, "lower": low, "upper": high})
    return pd.DataFrame(rows)
