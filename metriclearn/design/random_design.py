"""`random`: the paper's design, k candidates uniformly at random without replacement (the baseline).

The pool is the paper's generator's draws, so k random candidates are k questions of the paper's
protocol; the order is the draw's.

>>> import torch
>>> from metriclearn.design.design_problem import DesignOptions, DesignProblem
>>> problem = DesignProblem(torch.zeros(5, 2), torch.zeros(5, 2, 2), ["contraction"] * 5, [False, False], "diagonal",
...                         DesignOptions(), {})
>>> sorted(choose(problem, 5, torch.Generator().manual_seed(0)))
[0, 1, 2, 3, 4]
"""

from __future__ import annotations

import torch

from metriclearn.design.design_problem import DesignProblem

__all__ = ["choose"]


def choose(problem: DesignProblem, k: int, generator: torch.Generator) -> list[int]:
    """k distinct candidate rows drawn uniformly by `generator`."""
    return torch.randperm(len(problem.tasks), generator=generator)[:k].tolist()
