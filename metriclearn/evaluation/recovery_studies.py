"""How a recovery table's studies are simulated: the settings a dataset records, the memory they need, the answers.

`recorded_simulation` reads a dataset's simulation settings (its metadata.yaml's
``ground_truth``) for one cell; `StudySimulation` draws every participant's choices in a cell's
replicate studies, each N's from its own generator, in chunks of replicates that bound the
memory (`check_memory` refuses a study that cannot fit at all).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.simulation.simulate import ParticipantVariation, per_cell, study_choices

__all__ = ["StudySimulation", "available_memory", "check_memory", "recorded_simulation"]

_CHUNK = 2_000_000  # answers simulated per chunk of replicates: bounds memory whatever N and Q


def recorded_simulation(metadata: Mapping[str, Any], criterion: str, task: str, **overrides: Any) -> dict[str, Any]:
    """The simulation settings a dataset's metadata.yaml records for (criterion, task) (``ground_truth``: beta,
    lapse, variation; beta and the Euclidean-minded share may be per criterion and task, `simulate.per_cell`), each
    replaced by a given override that is not None (``correlation_df="none"``: no correlation variation)."""
    recorded = metadata.get("ground_truth") or {}
    variation = recorded.get("variation") or {}
    settings = {
        "beta": per_cell(recorded.get("beta", 1.0), criterion, task, "ground_truth.beta"),
        "lapse": recorded.get("lapse", 0.05),
        "cost_log_sd": variation.get("cost_log_sd", 0.25),
        "correlation_df": variation.get("correlation_df"),
        "euclidean_share": per_cell(
            variation.get("euclidean_share", 0.0), criterion, task, "ground_truth.variation.euclidean_share"
        ),
    }
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise MetricLearnError(f"unknown simulation settings {unknown}; expected {sorted(settings)}")
    for key, value in overrides.items():
        if value is not None:
            settings[key] = None if key == "correlation_df" and value == "none" else value
    return settings


@dataclass(frozen=True)
class StudySimulation:
    """How a cell's studies are simulated: `replicates` studies of new participants (`variation` around the planted
    metric, answering by `beta` and `lapse`), those of N participants from a generator seeded by (seed, N)."""

    replicates: int
    seed: int
    variation: ParticipantVariation
    beta: float
    lapse: float

    def picks(
        self, planted: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: torch.Tensor, n: int
    ) -> torch.Tensor:
        """Every participant's choice (replicates, n, Q) in the studies of n participants to the questions (Q, ...)."""
        generator = torch.Generator().manual_seed(
            int(np.random.SeedSequence((self.seed, n)).generate_state(1, np.uint64)[0])
        )
        return _picks(
            planted, self.variation, start, choices, continuous, n, self.replicates, self.beta, self.lapse, generator
        )


#: Bytes a simulated answer takes at its peak per (participant, question, choice): the choice's difference to the
#: start (d float64s), its cost and probability.
def _answer_bytes(d: int) -> int:
    return 8 * (d + 2)


def available_memory() -> int | None:
    """Bytes of memory the system can give now (Linux's MemAvailable), else its physical memory, else None."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def check_memory(n: int, questions: int, m: int, d: int) -> None:
    """Refuse a study size whose simulation (one chunk of replicates) cannot fit in memory, naming what it needs."""
    answers = max(1, _CHUNK // (n * questions)) * n * questions  # one chunk of studies, as `_frequencies` draws them
    need, available = answers * m * _answer_bytes(d), available_memory()
    if available is not None and need > available:
        raise MetricLearnError(
            f"participants={n}: simulating one study needs about {need / 1e9:.1f} GB of memory ({n:,} "
            f"participants x {questions} questions x {m} choices), and {available / 1e9:.1f} GB is "
            "available; use fewer participants"
        )


def _picks(planted, variation, start, choices, continuous, n, replicates, beta, lapse, generator) -> torch.Tensor:
    """Every participant's choice (replicates, n, Q) in `replicates` studies of n new participants each."""
    costs = planted.diagonal()
    correlations = planted / (costs[:, None] * costs[None, :]).sqrt()
    correlations.fill_diagonal_(1.0)
    chunk = max(1, _CHUNK // (n * choices.shape[0]))
    out = []
    for first in range(0, replicates, chunk):
        r = min(chunk, replicates - first)
        # each of the r studies its own Euclidean-minded count, as in a dataset's simulation
        out.append(
            study_choices(costs, correlations, variation, start, choices, continuous, n, r, beta, lapse, generator)
        )
    return torch.cat(out)
