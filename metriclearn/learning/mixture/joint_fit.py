"""`fit_jointly`: the M-step fits of one family's free components in several EM runs, one solver over all of them.

Run r asks for B_r fits of one family: its responsibility-weighted pooled counts (B_r, n, m), its
parameters (B_r, P) to start from and its solver's damping (B_r,) from its previous M-step. Each
fit minimises sum_ij C_ij log sigma_ij(M) written as a `fit_batched` problem: frequencies C_i / q_i,
question weights q_i scaled to mean 1 (which moves no optimum). The fits are independent problems
of one `BatchedObjective`, every problem with its own damping and its own stopping rule
(`LevenbergMarquardt`): a problem that has stopped leaves the batch, the others go on. So the fits
are each run's own (to rounding: a batch's arithmetic can differ in the last bits from a single
problem's, which moves parameters along a flat direction of the loss at most), and one solver
iteration costs about what one problem's does, whatever the number of runs. A conditional family's fits
(`options` its own) are problems of a `ConditionalObjective` (matrices (B_r, n, d, d), M at each
question's start; its prior on W counts against the data at question weights of mean 1, as a single
conditional fit's does).

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> from metriclearn.learning.mixture.mixture_data import MixtureData
>>> data = MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"))
>>> counts = data.counts.sum(0, keepdim=True)
>>> start, damping = torch.zeros(1, 4, dtype=torch.float64), torch.full((1,), float("nan"), dtype=torch.float64)
>>> one, two = fit_jointly(data, "diagonal", [counts, counts], [start, start], [damping, damping])
>>> one.rows.tolist(), two.rows.tolist(), torch.allclose(one.matrices, two.matrices, rtol=1e-6, atol=0)
([0], [1], True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.conditional_objective import ConditionalObjective
from metriclearn.learning.levenberg_marquardt import ConvergenceRule, LevenbergMarquardt
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.model.metrics import METRICS

__all__ = ["FitShare", "fit_jointly"]


@dataclass(frozen=True)
class FitShare:
    """One run's share of a joint fit: the `objective` of all the runs' problems and its `rows` in it (B_r,),
    the fits' `parameters` (B_r, P) and `parameter_names`, `matrices` (B_r, d, d) (a conditional family's
    (B_r, n, d, d)), whether each `stopped` and
    `converged` (B_r,), and the solver's `damping` (B_r,) to start the run's next fit from."""

    objective: BatchedObjective | ConditionalObjective
    rows: torch.Tensor
    parameters: torch.Tensor
    parameter_names: tuple[str, ...]
    matrices: torch.Tensor
    stopped: torch.Tensor
    converged: torch.Tensor
    damping: torch.Tensor


def fit_jointly(
    data: MixtureData,
    family: str,
    counts: Sequence[torch.Tensor],
    initial: Sequence[torch.Tensor],
    damping: Sequence[torch.Tensor],
    max_iter: int = 1000,
    options: Mapping[str, object] | None = None,
) -> list[FitShare]:
    """Fit every run's components of `family` to its counts (B_r, n, m) from its `initial` parameters (B_r, P)
    and `damping` (B_r,; NaN: set from the first Hessian), at most `max_iter` solver iterations each: one
    `FitShare` per run, in order. `options`: a conditional family's own (module doc)."""
    joined = torch.cat(list(counts))
    totals = joined.sum(-1)
    probs = torch.where(totals[..., None] > 0, joined / totals.clamp(min=1e-300)[..., None], 1 / joined.shape[-1])
    mean = totals.mean(-1, keepdim=True)
    weights = torch.where(mean > 0, totals / mean.clamp(min=1e-300), 0.0)
    problem = (data.dof, data.start, data.choices, probs, weights, data.continuous, "free")
    if METRICS[family].conditional:
        objective = ConditionalObjective(*problem, options)
    else:
        objective = BatchedObjective(family, *problem)
    solver = LevenbergMarquardt(objective, ConvergenceRule(), torch.cat(list(initial)))
    solver.damping = torch.cat(list(damping)).clone()
    fit = solver.run(max_iter)
    shares, offset = [], 0
    for block in counts:
        rows = torch.arange(offset, offset + len(block))
        offset += len(block)
        shares.append(
            FitShare(
                objective,
                rows,
                fit.parameters[rows],
                fit.parameter_names,
                fit.matrices[rows],
                fit.stopped[rows],
                fit.converged[rows],
                solver.damping[rows].clone(),
            )
        )
    return shares
