"""Simulated planar3 datasets for the tests, independent of the shipped ones.

`write_planar3_dataset`, for the learning tests: questions with a random start, a random
reachable target and m choices on the analytic IK curve on the start's elbow branch, spread
over the hand angle; each participant picks by softmax(-beta * ||q_s - q_j||^2_M) with one
ground-truth M per criterion (||M||_F = 1). `small_dataset`, for the format tests: 2 + 2
questions from the library's own generator and simulator.
"""

from __future__ import annotations

import datetime
import math
from pathlib import Path

import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import questions_frame, write_dataset
from metriclearn.projection.threads import torch_threads
from metriclearn.questions.generator import generate
from metriclearn.simulation.simulate import ParticipantVariation, simulate_responses

__all__ = ["GROUND_TRUTH", "single_thread", "small_dataset", "write_planar3_dataset"]

# shoulder/wrist correlated, expensive elbow (contraction-like) and a cheap-shoulder metric
GROUND_TRUTH = {
    "naturalness": [[1.0, 0.4, 0.8], [0.4, 3.0, 0.5], [0.8, 0.5, 1.0]],
    "closeness": [[0.3, 0.0, 0.0], [0.0, 1.0, 0.2], [0.0, 0.2, 1.5]],
}


def single_thread():
    """One torch thread while fitting (as metriclearn-train runs): tiny tensors gain nothing from
    more, and on a busy machine OpenMP's waits make each op many times slower."""
    return torch_threads(1)


def _question(robot, task: str, m: int, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    phi = torch.linspace(-math.pi, math.pi, 181, dtype=torch.float64)[:-1]
    while True:
        start = robot.sample(1, g)[0]
        if bool(robot.self_collision(start)):
            continue
        radius = float(robot.end_effector(start).norm())
        low, high = (0.3, 0.9 * radius) if task == "contraction" else (1.1 * radius, 0.97 * robot.reach)
        if low >= high:
            continue
        r = low + (high - low) * torch.rand((), generator=g, dtype=torch.float64)
        angle = 2 * math.pi * torch.rand((), generator=g, dtype=torch.float64)
        target = torch.stack([r * torch.cos(angle), r * torch.sin(angle)])
        if robot.task(start, target) != task:
            continue
        branch = 0 if float(start[1]) < math.pi else 1
        q, valid = robot.ik_curve(target.expand(len(phi), 2), phi)
        q, valid = q[:, branch], valid[:, branch]
        candidates = q[valid & ~robot.self_collision(q)]
        if len(candidates) < 2 * m:
            continue
        candidates = candidates[torch.argsort(candidates[:, 2])]
        picks = torch.linspace(0, len(candidates) - 1, m).round().long()
        return start, target, candidates[picks]


def write_planar3_dataset(
    path: str | Path, n_per_task: int = 18, m: int = 4, participants: int = 23, beta: float = 4.0, seed: int = 0
):
    """Write a valid dataset folder (questions.csv, responses.csv, metadata.yaml); returns the PreferenceData."""
    robot = robots.load("planar3")
    g = torch.Generator().manual_seed(seed)
    tasks = ["contraction"] * n_per_task + ["expansion"] * n_per_task
    starts, targets, choices = (torch.stack(x) for x in zip(*(_question(robot, t, m, g) for t in tasks)))
    questions = questions_frame(robot.name, robot.joint_names, list(range(len(tasks))), tasks, targets, starts, choices)
    rows = []
    diff = robot.wrap(starts[:, None, :] - choices)
    for criterion, matrix in GROUND_TRUTH.items():
        metric = torch.tensor(matrix, dtype=torch.float64)
        metric = metric / torch.linalg.matrix_norm(metric)
        probs = torch.softmax(-beta * torch.einsum("nmi,ij,nmj->nm", diff, metric, diff), dim=-1)
        picks = torch.multinomial(probs, participants, replacement=True, generator=g)  # (n, participants)
        for question, answers in enumerate(picks.tolist()):
            rows += [(f"p{p:02d}", question, criterion, choice) for p, choice in enumerate(answers)]
    responses = pd.DataFrame(rows, columns=["participant_id", "question_id", "criterion", "choice"])
    metadata = {
        "robot": robot.name,
        "dof": robot.dof,
        "m": m,
        "criteria": list(GROUND_TRUTH),
        "joint_names": list(robot.joint_names),
        "created": {
            "command": "tests/preference_fixtures.py",
            "seed": seed,
            "date": datetime.date(2024, 1, 1).isoformat(),
        },
        "simulated": True,
        "ground_truth": {"metrics": GROUND_TRUTH, "beta": beta, "lapse": 0.0},
    }
    return write_dataset(path, questions, responses, metadata)


def small_dataset() -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """2 + 2 planar3 questions, 3 simulated participants, 2 criteria (Euclidean populations)."""
    robot = robots.load("planar3")
    questions = generate(robot, 2, 2, m=4, seed=5, progress=False)
    identity = (torch.ones(3, dtype=torch.float64), torch.eye(3, dtype=torch.float64))
    populations = {c: {"contraction": identity, "expansion": identity} for c in ("naturalness", "closeness")}
    responses = simulate_responses(robot, questions, populations, 3, 1.0, 0.1, ParticipantVariation(), seed=0).responses
    metadata = {
        "robot": "planar3",
        "dof": 3,
        "m": 4,
        "criteria": ["naturalness", "closeness"],
        "joint_names": ["shoulder", "elbow", "wrist"],
        "created": {"command": "pytest", "seed": 5, "date": datetime.date(2024, 1, 1).isoformat()},
        "simulated": True,
        "ground_truth": {"beta": 1.0, "lapse": 0.1},
    }
    return questions, responses, metadata
