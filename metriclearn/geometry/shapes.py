"""Broadcasting of batch shapes, the NumPy rule, in plain Python.

`torch.broadcast_shapes` would do, but its first call imports torch's symbolic-shape machinery
and with it SymPy, an import a first `project` or `inverse_kinematics` call should not
pay.

>>> broadcast_shapes((4, 1), (3,), ())
torch.Size([4, 3])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["broadcast_shapes"]


def broadcast_shapes(*shapes: Sequence[int]) -> torch.Size:
    """The shape that `shapes` broadcast to; RuntimeError (as torch's) where two sizes clash."""
    ndim = max((len(shape) for shape in shapes), default=0)
    result = []
    for axis, sizes in enumerate(zip(*[(1,) * (ndim - len(shape)) + tuple(shape) for shape in shapes])):
        distinct = {size for size in sizes if size != 1}
        if len(distinct) > 1:
            raise RuntimeError(
                f"shapes {[tuple(s) for s in shapes]} do not broadcast: sizes {sorted(distinct)} at dimension {axis}"
            )
        result.append(distinct.pop() if distinct else 1)
    return torch.Size(result)
