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
    task (information_gain); prior_sd: the spread of a family prior's parameters around the Euclidean metric;
    update_iterations: the solver steps one sequential update takes at most per task (the next update goes on
    from there)."""

    family: str | None = None
    normalization: str = "frobenius"
    ridge: float = 1e-6
    samples: int = 256
    prior_sd: float = 0.5
    update_iterations: int = 2

    def __post_init__(self) -> None:
        for name in ("ridge", "prior_sd"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0):
                raise MetricLearnError(f"design option {name}={value!r}; expected a positive number")
        for name, low in (("samples", 2), ("update_iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise MetricLearnError(f"design option {name}={value!r}; expected an integer >= {low}")


@dataclass(frozen=True)
class DesignProblem:
    """start (N, d), choices (N, m, d), tasks (N,) of the candidates; continuous (d,) wrapped joints; the family,
    normalization and options; posteriors: task -> `Posterior` for every task among the candidates; asked (N,):
    how often each candidate has been asked already, in units of one selected question (as many answers as a
    selected question will get; None: none asked), whose information `d_optimal` starts from."""

    start: torch.Tensor
    choices: torch.Tensor
    tasks: list[str]
    continuous: list[bool]
    family: str
    options: DesignOptions
    posteriors: dict[str, Posterior]
    asked: torch.Tensor | None = None

    def rows_of(self, task: str) -> torch.Tensor:
        """The candidate rows of `task`: (N_task,) long."""
        return torch.tensor([i for i, t in enumerate(self.tasks) if t == task], dtype=torch.long)

    @property
    def task_names(self) -> list[str]:
        """The tasks among the candidates, in first-appearance order."""
        return list(dict.fromkeys(self.tasks))
