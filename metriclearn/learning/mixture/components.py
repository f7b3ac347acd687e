"""A mixture's components: what each one is (a metric family, free or pinned) and the checks on a specification.

A component is either free, a metric of its family with a free scale beta (normalization
"free": its d(d+1)/2, d or 1 matrix entries are the free parameters), or pinned, a fixed matrix
M with no free parameter. `parse_components` reads a specification:

- an int K: K free components of `family`;
- a list of entries, each a family name (``"full"``, ``"diagonal"``, ``"euclidean"``, ``"conditional"``:
  free; a conditional component, M(q_s) depending on the start, takes the family options `options`) or a
  mapping ``{"family": ..., "beta": b}`` (a Euclidean component pinned at M = b I / sqrt(d);
  b = 0 answers at random) or ``{"family": ..., "matrix": M}`` (pinned at M, of the family).

>>> [c.label for c in parse_components(["full", {"family": "euclidean", "beta": 0.0}], dof=3)]
['full', 'euclidean (pinned, beta=0)']
>>> parse_components(2, dof=3, family="diagonal")[1].free_parameters(3)
3
>>> [c.free_parameters(3, lapse=True) for c in parse_components(["full", {"family": "euclidean", "beta": 0.0}], dof=3)]
[7, 0]
>>> parse_components(["conditional"], dof=3, options={"joints": [0]})[0].free_parameters(3)   # 3 + 3 + scale + W (6 x 2) - 1 - 2
16
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.fit_checks import family_basis
from metriclearn.model.metrics import METRICS, MetricOptionError, build_metric

__all__ = ["Component", "parse_components"]

_KEYS = ("family", "beta", "matrix")


@dataclass(frozen=True)
class Component:
    """One component: its metric `family`, when pinned its matrix `pinned` (d rows of d floats; None: free), and a
    conditional family's `options` (its basis, frequencies, joints, hidden, strength, lkj_eta, seed as sorted
    (name, value) pairs, lists as tuples; empty for a constant family)."""

    family: str
    pinned: tuple[tuple[float, ...], ...] | None = None
    options: tuple[tuple[str, object], ...] = ()

    @property
    def conditional(self) -> bool:
        """Whether M depends on the start (one M per question)."""
        return METRICS[self.family].conditional

    def metric_options(self) -> dict[str, object]:
        """`options` as the family's keyword arguments."""
        return {name: list(value) if isinstance(value, tuple) else value for name, value in self.options}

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
        one more, the component's lapse, unless it answers at random.
        A conditional component counts its raw parameters less one per basis function and one for the constant
        (the joint costs' softmax is blind to a common shift of each), as the participant folds count it."""
        if not self.free:
            entries = 0
        elif self.conditional:
            metric = build_metric(self.family, dof, None, "free", **self.metric_options())
            entries = sum(p.numel() for p in metric.parameters()) - 1 - metric.size
        else:
            entries = family_basis(self.family, dof).shape[0]
        return entries + int(lapse and not self.random)


def _family(value: object, where: str) -> str:
    if not isinstance(value, str) or value not in METRICS:
        raise MetricLearnError(f"{where}: unknown component family {value!r}; expected one of {sorted(METRICS)}")
    return value


def _options(family: str, options: Mapping[str, object] | None, dof: int) -> tuple[tuple[str, object], ...]:
    """A conditional family's options, checked by building the metric, as sorted pairs; () for a constant family."""
    if not METRICS[family].conditional:
        return ()
    options = dict(options or {})
    if options.get("strength") == "auto":
        raise MetricOptionError(
            "strength",
            "='auto' (chosen by held-out KL within one fit) is not available for a mixture component; give a "
            "number, e.g. strength: 1.0",
        )
    build_metric(family, dof, None, "free", **options)  # a refused option: MetricOptionError naming it
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in options.items()))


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


def _entry(entry: object, dof: int, where: str, options: Mapping[str, object] | None) -> Component:
    if isinstance(entry, str):
        family = _family(entry, where)
        return Component(family, options=_options(family, options, dof))
    if not isinstance(entry, Mapping) or "family" not in entry or set(entry) - set(_KEYS):
        raise MetricLearnError(
            f"{where} = {entry!r}; expected a family name or a mapping with 'family' and at most one of "
            "'beta' (a pinned Euclidean scale) or 'matrix' (a pinned M)"
        )
    family = _family(entry["family"], where)
    if METRICS[family].conditional and set(entry) != {"family"}:
        raise MetricLearnError(f"{where} = {entry!r}: a conditional component cannot be pinned; give it as {family!r}")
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
        return Component(family, options=_options(family, options, dof))
    return Component(family, tuple(tuple(row) for row in matrix.tolist()))


def parse_components(
    components: int | Sequence, dof: int, family: str = "full", options: Mapping[str, object] | None = None
) -> tuple[Component, ...]:
    """The components that `components` specifies (an int K of `family`, or a list of entries; module doc);
    `options` the conditional components' family options (`metriclearn.model.metrics.Conditional`'s).

    MetricLearnError, quoting the input, for K < 1, an unknown family, a malformed entry, a
    negative or non-finite pinned beta, a pinned conditional component, or two pinned components with the same
    matrix (no data can tell them apart); MetricOptionError, naming the option, for bad conditional options.
    """
    if isinstance(components, int) and not isinstance(components, bool):
        if components < 1:
            raise MetricLearnError(f"components={components!r}; expected K >= 1 components (an int or a list)")
        name = _family(family, f"components={components} of family")
        return (Component(name, options=_options(name, options, dof)),) * components
    if isinstance(components, (str, Mapping)) or not isinstance(components, Sequence):
        raise MetricLearnError(f"components={components!r}; expected an int K or a list such as ['full', 'euclidean']")
    if len(components) == 0:
        raise MetricLearnError("components=[] has no component; expected K >= 1 components (an int or a list)")
    parsed = tuple(_entry(entry, dof, f"components[{i}]", options) for i, entry in enumerate(components))
    for i, first in enumerate(parsed):
        for j in range(i + 1, len(parsed)):
            if not first.free and first == parsed[j]:
                raise MetricLearnError(
                    f"components[{i}] and components[{j}] are the same pinned component {components[i]!r}: "
                    "no answers can tell them apart; keep one"
                )
    return parsed
