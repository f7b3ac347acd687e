"""The scalars a `MetricLearner` fit logs for each optimiser iterate, computed for many iterates at once.

An `Iterate` is what the memoised closure holds after evaluating a point: the loss, the
per-question KL (n,), M (d, d) and the largest |gradient|. `iterate_scalars` turns a sequence of
them into the logged dicts (train KL summed and mean, the Euclidean baseline's, the loss, the
largest |gradient|, M's eigenvalues and condition number) with one reduction and one eigvalsh
over the stacked iterates rather than a handful of small calls per iterate: the learner gathers
an epoch's iterates and writes them at the epoch's end.

>>> import torch
>>> first = Iterate(step=0, loss=torch.tensor(3.0), kl=torch.tensor([1.0, 2.0]), matrix=torch.eye(2), max_abs_grad=0.5)
>>> [values] = iterate_scalars([first], euclidean_kl=torch.tensor([2.0, 4.0]))
>>> values["train/kl"], values["train/kl_euclidean_mean"], values["metric/condition_number"]
(3.0, 3.0, 1.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from metriclearn.learning.lightning.optimizer_iterations import MemoisedClosure

__all__ = ["Iterate", "iterate_scalars"]


@dataclass(frozen=True)
class Iterate:
    """One evaluated point of a fit: its iteration `step`, loss (), KL (n,), M (d, d) and max |gradient|."""

    step: int
    loss: torch.Tensor
    kl: torch.Tensor
    matrix: torch.Tensor
    max_abs_grad: float

    @classmethod
    def of(cls, step: int, closure: MemoisedClosure) -> Iterate:
        """The closure's current point, whose extras are (KL, M) as `MetricLearner`'s objective returns them."""
        kl, matrix = closure.extras
        return cls(step, closure.loss, kl, matrix, closure.max_abs_grad())


def iterate_scalars(iterates: Sequence[Iterate], euclidean_kl: torch.Tensor) -> list[dict[str, float]]:
    """The logged scalars of each iterate, in order; `euclidean_kl` (n,) is the baseline's KL on the same questions."""
    kl = torch.stack([it.kl for it in iterates])  # (k, n)
    eigenvalues = torch.linalg.eigvalsh(torch.stack([it.matrix for it in iterates]))  # (k, d), ascending
    sums, means = kl.sum(-1).tolist(), kl.mean(-1).tolist()
    baseline = {"train/kl_euclidean": euclidean_kl.sum().item(), "train/kl_euclidean_mean": euclidean_kl.mean().item()}
    columns = {
        "train/loss": torch.stack([it.loss for it in iterates]).tolist(),
        "train/max_abs_grad": [it.max_abs_grad for it in iterates],
        **{f"metric/eigenvalue_{j}": eigenvalues[:, j].tolist() for j in range(eigenvalues.shape[-1])},
        "metric/condition_number": (eigenvalues[:, -1] / eigenvalues[:, 0]).tolist(),
    }
    return [
        {
            "train/kl": sums[i],
            "train/kl_mean": means[i],
            **baseline,
            **{key: column[i] for key, column in columns.items()},
        }
        for i in range(len(iterates))
    ]
