"""A mixture's components: what each one is (a metric family, free or pinned) and the checks on a specification.

A component is either free, a metric of its family with a free scale beta (normalization
"free": its d(d+1)/2, d or 1 matrix entries are the free parameters), or pinned, a fixed matrix
M with no free parameter. `parse_components` reads a specification:

- an int K: K free components of `family`;
- a list of entries, each a family name (``"full"``, ``"diagonal"``, ``"euclidean"``: free) or a
  mapping ``{"family": ..., "beta": b}`` (a Euclidean component pinned at M = b I / sqrt(d);
  b = 0 answers at random) or ``{"family": ..., "matrix": M}`` (pinned at M, of the family).

>>> [c.label for c in parse_components(["full", {"family": "euclidean", "beta": 0.0}], dof=3)]
['full', 'euclidean (pinned, beta=0)']
>>> parse_components(2, dof=3, family="diagonal")[1].free_parameters(3)
3
>>> [c.free_parameters(3, lapse=True) for c in parse_components(["full", {"family": "euclidean", "beta": 0.0}], dof=3)]
[7, 0]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.fit_checks import family_basis
from metriclearn.model.metrics import METRICS

__all__ = ["Component", "parse_components"]

_KEYS = ("family", "beta", "matrix")


@dataclass(frozen=True)
class Component:
    """One component: its metric `family` and, when pinned, its matrix `pinned` (d rows of d floats; None: free)."""

    family: str
    pinned: tuple[tuple[float, ...], ...] | None = None

    @property
    def free(self) -> bool:
        return self.pinned is None

    @property
    def label(self) -> str:
        """The family, and for a pinned component its scale: 'full', 'euclidean (pinned, beta=0)'."""
        return self.family if self.free else f"{self.family} (pinned, beta={float(self.matrix().norm()):.6g})"

    def matrix(self) -> torch.Tensor:
        """A pinned component's M: (d, d) float64."""
        if self.pinned is None:
            raise MetricLearnError(f"a free {self.family!r} component has no pinned matrix")
        return torch.tensor(self.pinned, dtype=torch.float64)

    @property
    def random(self) -> bool:
        """Pinned at M = 0: every answer at random, a lapse makes no difference."""
        return not self.free and not any(any(row) for row in self.pinned)

    def free_parameters(self, dof: int, lapse: bool = False) -> int:
        """The number of free parameters: the family's matrix entries (scale included), 0 when pinned; with `lapse`
        one more, the component's lapse, unless it answers at random."""
        entries = family_basis(self.family, dof).shape[0] if self.free else 0
        return entries + int(lapse and not self.random)


def _family(value: object, where: str) -> str:
    constant = sorted(name for name, family in METRICS.items() if not family.conditional)
    if not isinstance(value, str) or value not in METRICS:
        raise MetricLearnError(f"{where}: unknown component family {value!r}; expected one of {constant}")
    if METRICS[value].conditional:
        raise MetricLearnError(
            f"{where}: a {value!r} component (M depending on the start) is not available in a mixture; "
            f"expected one of {constant}"
        )
    return value


def _pinned_beta(beta: object, dof: int, where: str) -> torch.Tensor:
    number = isinstance(beta, (int, float)) and not isinstance(beta, bool)
    if not number or not math.isfinite(beta) or beta < 0:
        raise MetricLearnError(f"{where}: beta={beta!r}; expected a finite number >= 0 (0: answers at random)")
    return float(beta) * torch.eye(dof, dtype=torch.float64) / dof**0.5


def _pinned_matrix(family: str, matrix: object, dof: int, where: str) -> torch.Tensor:
    try:
        m = torch.as_tensor(matrix, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        raise MetricLearnError(f"{where}: matrix={matrix!r}; expected a {dof} x {dof} list of numbers") from None
    if m.shape != (dof, dof):
        raise MetricLearnError(f"{where}: matrix of shape {tuple(m.shape)}; expected {dof} x {dof}")
    try:
        METRICS[family].from_matrix(m, normalization="free")  # SPD, of the family, representable
    except MetricLearnError as exc:
        raise MetricLearnError(f"{where}: {exc}") from None
    return m


def _entry(entry: object, dof: int, where: str) -> Component:
    if isinstance(entry, str):
        return Component(_family(entry, where))
    if not isinstance(entry, Mapping) or "family" not in entry or set(entry) - set(_KEYS):
        raise MetricLearnError(
            f"{where} = {entry!r}; expected a family name or a mapping with 'family' and at most one of "
            "'beta' (a pinned Euclidean scale) or 'matrix' (a pinned M)"
        )
    family = _family(entry["family"], where)
    if "beta" in entry and "matrix" in entry:
        raise MetricLearnError(f"{where} = {entry!r}: pin a component by 'beta' or by 'matrix', not both")
    if "beta" in entry:
        if family != "euclidean":
            raise MetricLearnError(
                f"{where} = {entry!r}: 'beta' pins a Euclidean component; pin a {family!r} one by its 'matrix'"
            )
        matrix = _pinned_beta(entry["beta"], dof, where)
    elif "matrix" in entry:
        matrix = _pinned_matrix(family, entry["matrix"], dof, where)
    else:
        return Component(family)
    return Component(family, tuple(tuple(row) for row in matrix.tolist()))


def parse_components(components: int | Sequence, dof: int, family: str = "full") -> tuple[Component, ...]:
    """The components that `components` specifies (an int K of `family`, or a list of entries; module doc).

    MetricLearnError, quoting the input, for K < 1, an unknown family, a malformed entry, a
    negative or non-finite pinned beta, or two pinned components with the same matrix (no data
    can tell them apart).
    """
    if isinstance(components, int) and not isinstance(components, bool):
        if components < 1:
            raise MetricLearnError(f"components={components!r}; expected K >= 1 components (an int or a list)")
        return (Component(_family(family, f"components={components} of family")),) * components
    if isinstance(components, (str, Mapping)) or not isinstance(components, Sequence):
        raise MetricLearnError(f"components={components!r}; expected an int K or a list such as ['full', 'euclidean']")
    if len(components) == 0:
        raise MetricLearnError("components=[] has no component; expected K >= 1 components (an int or a list)")
    parsed = tuple(_entry(entry, dof, f"components[{i}]") for i, entry in enumerate(components))
    for i, first in enumerate(parsed):
        for j in range(i + 1, len(parsed)):
            if not first.free and first == parsed[j]:
                raise MetricLearnError(
                    f"components[{i}] and components[{j}] are the same pinned component {components[i]!r}: "
                    "no answers can tell them apart; keep one"
                )
    return parsed
