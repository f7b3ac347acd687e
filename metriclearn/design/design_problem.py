"""What a criterion chooses from: the candidates' numbers, their tasks, the metric family and the posterior per task.

Each task (contraction, expansion) has its own metric in the paper's model, so the candidates of
a task are scored at that task's posterior; a criterion's `choose(problem, k, generator)` returns
k distinct candidate rows, best first.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from metriclearn.design.posterior import Posterior
from metriclearn.errors import MetricLearnError

__all__ = ["DesignOptions", "DesignProblem"]


@dataclass(frozen=True)
class DesignOptions:
    """family: the metric family whose free parameters the design is for (None: the paper's for the robot);
    normalization: its scale ("frobenius", the paper's model); ridge: the information every free direction
    starts with (d_optimal: log det is finite from the first question); samples: posterior samples drawn per
    task (information_gain); prior_sd: the spread of a family prior's parameters around the Euclidean metric."""

    family: str | None = None
    normalization: str = "frobenius"
    ridge: float = 1e-6
    samples: int = 256
    prior_sd: float = 0.5

    def __post_init__(self) -> None:
        for name in ("ridge", "prior_sd"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0):
                raise MetricLearnError(f"design option {name}={value!r}; expected a positive number")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 2:
            raise MetricLearnError(f"design option samples={self.samples!r}; expected an integer >= 2")


@dataclass(frozen=True)
class DesignProblem:
    """start (N, d), choices (N, m, d), tasks (N,) of the candidates; continuous (d,) wrapped joints; the family,
    normalization and options; posteriors: task -> `Posterior` for every task among the candidates."""

    start: torch.Tensor
    choices: torch.Tensor
    tasks: list[str]
    continuous: list[bool]
    family: str
    options: DesignOptions
    posteriors: dict[str, Posterior]

    def rows_of(self, task: str) -> torch.Tensor:
        """The candidate rows of `task`: (N_task,) long."""
        return torch.tensor([i for i, t in enumerate(self.tasks) if t == task], dtype=torch.long)

    @property
    def task_names(self) -> list[str]:
        """The tasks among the candidates, in first-appearance order."""
        return list(dict.fromkeys(self.tasks))
