"""How many directions of a metric M a set of multiple-choice questions can constrain.

A person's answer to a question depends on M only through the choices' distances
d_j = D_j^T M D_j, D_j = wrap(q_s - q_j) (`metriclearn.model.choice_model.wrapped_difference`), and a
softmax sees only their differences d_j - d_1, j = 2..m: each is linear in M's free entries, so
one m-way question constrains at most m - 1 directions, and a set of questions the rank of the
rows vec(D_j D_j^T - D_1 D_1^T) over the family's entries (d(d+1)/2 for full, the d costs for
diagonal, the scale for euclidean). Directions beyond the rank no answer frequency can fix;
within it, how well they are fixed depends on how many people answer.

>>> import torch
>>> start, choices = torch.zeros(1, 3), torch.tensor([[[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]])
>>> constrained_directions(start, choices, "full"), constrained_directions(start, choices, "diagonal")
((3, 6), (3, 3))
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.model.choice_model import wrapped_difference
from metriclearn.model.metrics import METRICS

__all__ = ["constrained_directions"]


def constrained_directions(
    start: torch.Tensor, choices: torch.Tensor, family: str, continuous: Sequence[bool] | torch.Tensor | None = None
) -> tuple[int, int]:
    """(rank, entries) for questions start (n, d), choices (n, m, d) and a family's M; `continuous` (d,) wraps joints."""
    if family not in METRICS:
        raise MetricLearnError(f"unknown metric family {family!r}; expected one of {sorted(METRICS)}")
    start, choices = (torch.as_tensor(x, dtype=torch.float64) for x in (start, choices))
    diff = wrapped_difference(start[:, None, :], choices, continuous)  # (n, m, d)
    outer = diff[..., :, None] * diff[..., None, :]
    contrast = outer[:, 1:] - outer[:, :1]  # (n, m - 1, d, d)
    d = start.shape[-1]
    if family == "full":
        rows, cols = torch.triu_indices(d, d)
        # an off-diagonal entry appears twice in z^T M z; the factor keeps the map exact (the rank is the same)
        features = contrast[..., rows, cols] * torch.where(rows == cols, 1.0, 2.0).to(contrast)
    elif family == "diagonal":
        features = contrast.diagonal(dim1=-2, dim2=-1)
    else:
        features = contrast.diagonal(dim1=-2, dim2=-1).sum(-1, keepdim=True)
    features = features.reshape(-1, features.shape[-1])
    return int(torch.linalg.matrix_rank(features)), features.shape[-1]
