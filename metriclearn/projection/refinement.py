"""What the batched SQP (`metriclearn.projection.sqp.refine`) returns, and what its `revise` callback decides.

`Refinement` holds local solutions from N starts, or from a grid of starts (N, K), with
methods that select, join, spread and reshape them (none writes in place). `Revision` is a
`Revise` callback's decision about a batch of starts that have finished: which begin again,
on which constraint.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from metriclearn.projection.problem import Problem

__all__ = ["Refinement", "Revise", "Revision"]


@dataclass(frozen=True)
class Refinement:
    """Local solutions from N starts, or from a grid of starts (N, K) (`view`).

    q (..., d); cost (...); feasible (...): the restoration reached the constraint; converged
    (...): the last step was shorter than `tol`. An absent start (`absent`) is q = 0 at +inf,
    infeasible and unconverged. The methods return new refinements; none writes in place.

    >>> found = Refinement(torch.ones(2, 3), torch.tensor([1.0, 2.0]), torch.ones(2, dtype=torch.bool),
    ...                    torch.ones(2, dtype=torch.bool))
    >>> wide = found.spread(torch.tensor([0, 2]), 3)
    >>> wide.cost, wide.view(3, 1).q.shape
    (tensor([1., inf, 2.]), torch.Size([3, 1, 3]))
    """

    q: torch.Tensor
    cost: torch.Tensor
    feasible: torch.Tensor
    converged: torch.Tensor

    @staticmethod
    def absent(shape: tuple[int, ...], d: int, like: torch.Tensor) -> Refinement:
        """Absent starts of batch `shape`, q of `like`'s dtype and device."""
        flags = torch.zeros(shape, dtype=torch.bool, device=like.device)
        return Refinement(like.new_zeros(*shape, d), like.new_full(shape, torch.inf), flags, flags.clone())

    @staticmethod
    def cat(parts: Sequence[Refinement], dim: int = 0) -> Refinement:
        """Refinements joined along batch dimension `dim`."""
        return Refinement(*(torch.cat([getattr(p, name) for p in parts], dim) for name in _FIELDS))

    def map(self, fn: Callable[[torch.Tensor], torch.Tensor]) -> Refinement:
        """fn applied to every field."""
        return Refinement(*(fn(getattr(self, name)) for name in _FIELDS))

    def take(self, index) -> Refinement:
        """The starts `index` (any index of the batch dimensions)."""
        return self.map(lambda x: x[index])

    def put(self, index, part: Refinement) -> Refinement:
        """A copy with the starts `index` replaced by `part`'s."""

        def written(mine: torch.Tensor, theirs: torch.Tensor) -> torch.Tensor:
            out = mine.clone()
            out[index] = theirs
            return out

        return Refinement(*(written(getattr(self, name), getattr(part, name)) for name in _FIELDS))

    def spread(self, rows: torch.Tensor, n: int) -> Refinement:
        """These starts as rows `rows` of n, absent in the others."""
        return Refinement.absent((n,), self.q.shape[-1], self.q).put(rows, self)

    def where(self, mask: torch.Tensor, other: Refinement) -> Refinement:
        """`other`'s starts where `mask` (the batch shape), these elsewhere."""

        def chosen(mine: torch.Tensor, theirs: torch.Tensor) -> torch.Tensor:
            return torch.where(mask.view(*mask.shape, *([1] * (mine.ndim - mask.ndim))), theirs, mine)

        return Refinement(*(chosen(getattr(self, name), getattr(other, name)) for name in _FIELDS))

    def view(self, *shape: int) -> Refinement:
        """The same starts with batch shape `shape` (e.g. N * K -> (N, K))."""
        batch = self.cost.ndim
        return self.map(lambda x: x.view(*shape, *x.shape[batch:]))

    def flatten(self) -> Refinement:
        """The starts of a grid (N, K) as one batch dimension N * K."""
        batch = self.cost.ndim
        return self.map(lambda x: x.flatten(0, batch - 1))


_FIELDS = ("q", "cost", "feasible", "converged")


@dataclass(frozen=True)
class Revision:
    """What `refine`'s `revise` decides for the R starts that have finished (shown in batches).

    again (R,) bool: which start again, on `problem`; valid (R,) bool: which of the others are
    answers (the rest are reported infeasible); problem: every row's problem from now on, the
    same rows, metrics and starts, with the restarted rows' constraint revised (a new
    `Problem`; the one `refine` was given is not changed).
    """

    again: torch.Tensor
    valid: torch.Tensor
    problem: Problem


#: `refine`'s `revise(rows, z, converged, refused) -> Revision`.
Revise = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], Revision]
