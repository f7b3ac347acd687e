"""Named quantities of fitted metrics, as `intervals.csv` and the claims name them.

For M normalised to ||M||_F = 1 (so that metrics of any scale compare), with joint names:

- ``M[a,b]``: every entry on and above the diagonal;
- ``cost[a]``: the joint costs, the diagonal of M;
- ``corr[a,b]``: the correlations M_ab / sqrt(M_aa M_bb), a before b.

Families without correlations (diagonal, Euclidean) leave out the entries they hold at zero.

>>> import torch
>>> values = matrix_quantities(torch.eye(2, dtype=torch.float64)[None] * 3, ["shoulder", "elbow"])
>>> {name: round(v.item(), 4) for name, v in values.items()}
{'M[shoulder,shoulder]': 0.7071, 'M[shoulder,elbow]': 0.0, 'M[elbow,elbow]': 0.7071, 'cost[shoulder]': 0.7071, 'cost[elbow]': 0.7071, 'corr[shoulder,elbow]': 0.0}
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["KINDS", "matrix_quantities", "normalised"]

KINDS = ("M", "cost", "corr")  # the matrix quantities' prefixes: `name.split("[")[0]`


def normalised(matrices: torch.Tensor) -> torch.Tensor:
    """M / ||M||_F: (..., d, d) -> (..., d, d)."""
    return matrices / torch.linalg.matrix_norm(matrices)[..., None, None]


def matrix_quantities(
    matrices: torch.Tensor, joint_names: Sequence[str], diagonal: bool = False
) -> dict[str, torch.Tensor]:
    """The named quantities of B metrics (B, d, d) with d `joint_names`: name -> (B,), in a fixed order.

    `diagonal` leaves out what a diagonal family has zero by construction (the off-diagonal
    entries and the correlations).
    """
    matrices = torch.as_tensor(matrices, dtype=torch.float64)
    names = [str(n) for n in joint_names]
    if matrices.ndim != 3 or matrices.shape[-2:] != (len(names), len(names)):
        raise MetricLearnError(
            f"expected metrics (B, {len(names)}, {len(names)}) for joints {names}, got shape {tuple(matrices.shape)}"
        )
    m = normalised(matrices)
    d = len(names)
    costs = m.diagonal(dim1=-2, dim2=-1)
    correlations = m / (costs[:, :, None] * costs[:, None, :]).sqrt()
    values: dict[str, torch.Tensor] = {}
    for i in range(d):
        for j in range(i, i + 1 if diagonal else d):
            values[f"M[{names[i]},{names[j]}]"] = m[:, i, j]
    for i in range(d):
        values[f"cost[{names[i]}]"] = costs[:, i]
    for i in range(d):
        for j in range(i + 1, i + 1 if diagonal else d):
            values[f"corr[{names[i]},{names[j]}]"] = correlations[:, i, j]
    return values
