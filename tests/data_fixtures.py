"""A small valid planar3 dataset built with the library's own generator and simulator."""

from __future__ import annotations

import datetime

import pandas as pd
import torch

from metriclearn import robots
from metriclearn.queries import generate
from metriclearn.simulate import ParticipantVariation, simulate_responses

__all__ = ["small_dataset"]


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
