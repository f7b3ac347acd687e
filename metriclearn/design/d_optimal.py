"""`d_optimal`: greedy maximisation of log det of the summed Fisher information, at the prior's estimate.

The information of a set of questions about a task's metric is A = ridge I + sum_q G_q G_q^T
(`metriclearn.design.fisher`: one answer's information G_q G_q^T, rank m - 1, in the free
directions of M at the posterior's `center`); the ridge makes log det A finite before the
first question. Each greedy step adds the candidate with the largest gain

    log det(A + G G^T) - log det A = log det(I_m + G^T A^-1 G),

(the matrix determinant lemma: an m x m determinant per candidate), then updates A^-1 by the
Woodbury identity, a rank m - 1 update. log det is concave and increasing on PSD matrices, so a
question's gain only falls as others are added (diminishing returns): a question like those
already chosen gains little, one along an unexplored direction much. Candidates of different
tasks inform different metrics, so each task keeps its own A; the total is the sum of the
tasks' log dets. Candidates already asked (`DesignProblem.asked`, e.g. a pilot's questions, n_q times) start
A at ridge I + sum_q n_q G_q G_q^T, so the steps complement what is known rather than repeat it. The steps are
deterministic (ties go to the lower row).

>>> import torch
>>> inverse = torch.eye(2, dtype=torch.float64)
>>> factors = torch.tensor([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]], dtype=torch.float64)
>>> [round(g, 12) for g in log_det_gains(inverse, factors).tolist()]     # log 2, log 5
[0.69314718056, 1.609437912434]
"""

from __future__ import annotations

import torch

from metriclearn.design.design_problem import DesignProblem
from metriclearn.design.fisher import information_factors

__all__ = ["InformationState", "choose", "log_det_gains"]


def log_det_gains(inverse: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """log det(I_m + G^T A^-1 G) for A^-1 (r, r) and factors G (N, r, m): (N,)."""
    m = factors.shape[-1]
    inner = factors.mT @ inverse @ factors
    return torch.linalg.slogdet(torch.eye(m, dtype=factors.dtype) + inner)[1]


class InformationState:
    """A^-1 per task as questions are added: starts at (ridge I + known)^-1 in each task's free directions, known
    (r, r) the information a task already has (default none)."""

    def __init__(self, sizes: dict[str, int], ridge: float, known: dict[str, torch.Tensor] | None = None):
        known = known or {}
        self.inverse = {}
        for task, r in sizes.items():
            start = ridge * torch.eye(r, dtype=torch.float64) + known.get(task, torch.zeros(r, r, dtype=torch.float64))
            self.inverse[task] = torch.linalg.inv(start)

    def add(self, task: str, factor: torch.Tensor) -> None:
        """A <- A + G G^T for G (r, m), by Woodbury: A^-1 - A^-1 G (I + G^T A^-1 G)^-1 G^T A^-1."""
        inverse = self.inverse[task]
        projected = inverse @ factor
        inner = torch.eye(factor.shape[-1], dtype=factor.dtype) + factor.mT @ projected
        updated = inverse - projected @ torch.linalg.solve(inner, projected.mT)
        self.inverse[task] = (updated + updated.mT) / 2


def _factors(problem: DesignProblem) -> dict[str, torch.Tensor]:
    """Per task, the candidates' information factors at the task posterior's center: (N_task, r, m)."""
    factors = {}
    for task in problem.task_names:
        rows = problem.rows_of(task)
        factors[task] = information_factors(
            problem.posteriors[task].center,
            problem.start[rows],
            problem.choices[rows],
            problem.family,
            problem.options.normalization,
            problem.continuous,
        )
    return factors


def choose(problem: DesignProblem, k: int, generator: torch.Generator) -> list[int]:
    """k candidate rows by greedy log det gain, in the order chosen (deterministic: `generator` is not drawn from)."""
    factors = _factors(problem)
    rows = {task: problem.rows_of(task) for task in factors}
    known = None
    if problem.asked is not None:
        known = {task: torch.einsum("n,nra,nsa->rs", problem.asked[rows[task]], f, f) for task, f in factors.items()}
    state = InformationState({task: f.shape[1] for task, f in factors.items()}, problem.options.ridge, known)
    taken = {task: torch.zeros(len(r), dtype=torch.bool) for task, r in rows.items()}
    chosen: list[int] = []
    for _ in range(k):
        best = None
        for task, f in factors.items():
            gains = log_det_gains(state.inverse[task], f).masked_fill(taken[task], -torch.inf)
            local = int(gains.argmax())
            candidate = (float(gains[local]), -int(rows[task][local]), task, local)
            best = candidate if best is None or candidate[:2] > best[:2] else best
        _, _, task, local = best
        state.add(task, factors[task][local])
        taken[task][local] = True
        chosen.append(int(rows[task][local]))
    return chosen
