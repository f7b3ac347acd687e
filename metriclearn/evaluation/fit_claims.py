"""Qualitative claims about a metric ("the elbow is the most expensive joint"), checked on many fits.

A claim is a short sentence over the named quantities of `metriclearn.evaluation.quantities`
(``cost[elbow]``, ``corr[shoulder,wrist]``, ``M[elbow,wrist]``) and of the evaluation
(``kl_gap_heldout``: the held-out KL of the paper's Euclidean minus the learned metric's):

- ``<quantity> <op> <number>`` or ``<quantity> <op> <quantity>``, op one of < <= > >=;
- ``<quantity> is largest`` / ``is smallest``: against every other quantity of its kind
  (a cost among the costs, a correlation among the correlations).

`PAPER_CLAIMS` holds the paper's findings for each (robot, task, criterion).

>>> import torch
>>> claim = Claim.parse("cost[elbow] is largest")
>>> claim.holds({"cost[shoulder]": torch.tensor([1.0, 3.0]), "cost[elbow]": torch.tensor([2.0, 2.0])}).tolist()
[True, False]
"""

from __future__ import annotations

import operator
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.quantities import KINDS

__all__ = ["Claim", "PAPER_CLAIMS", "paper_claims"]

_OPERATORS: dict[str, Callable[[torch.Tensor, torch.Tensor], torch.Tensor]] = {
    "<=": operator.le,
    ">=": operator.ge,
    "<": operator.lt,
    ">": operator.gt,
}
_QUANTITY = r"[A-Za-z_]+(?:\[[^\]\s]+\])?"
_COMPARE = re.compile(rf"^\s*({_QUANTITY})\s*(<=|>=|<|>)\s*(\S+)\s*$")
_EXTREME = re.compile(rf"^\s*({_QUANTITY})\s+is\s+(largest|smallest)\s*$")
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
_FORMS = "'<quantity> <op> <number or quantity>' (op: < <= > >=) or '<quantity> is largest|smallest'"


@dataclass(frozen=True)
class Claim:
    """One parsed claim: `text` as given; `holds(values)` says where it is true."""

    text: str
    left: str
    relation: str  # an operator, or "largest" / "smallest"
    right: str | float | None

    @classmethod
    def parse(cls, text: str) -> Claim:
        """The claim of `text`; MetricLearnError quoting it when it has neither form."""
        if not isinstance(text, str):
            raise MetricLearnError(f"claim {text!r} is not text; expected {_FORMS}")
        if match := _EXTREME.match(text):
            return cls(text, match[1], match[2], None)
        if match := _COMPARE.match(text):
            right = match[3]
            if _NUMBER.match(right):
                return cls(text, match[1], match[2], float(right))
            if re.fullmatch(_QUANTITY, right):
                return cls(text, match[1], match[2], right)
        raise MetricLearnError(
            f"claim {text!r} is not understood; expected {_FORMS}, e.g. 'cost[elbow] is largest' "
            "or 'corr[shoulder,wrist] > 0.5'"
        )

    def quantities(self) -> list[str]:
        return [self.left] + ([self.right] if isinstance(self.right, str) else [])

    def check(self, names: list[str]) -> None:
        """MetricLearnError when the claim names a quantity not in `names` (or 'is largest' of a quantity without a kind)."""
        unknown = [q for q in self.quantities() if q not in names]
        if unknown:
            raise MetricLearnError(
                f"claim {self.text!r} names unknown quantity {unknown[0]!r}; the quantities are {', '.join(names)}"
            )
        if self.right is None and self._kind(self.left) is None:
            raise MetricLearnError(
                f"claim {self.text!r}: 'is {self.relation}' needs a quantity of a kind ({', '.join(KINDS)}), "
                f"got {self.left!r}"
            )

    @staticmethod
    def _kind(name: str) -> str | None:
        kind = name.split("[")[0]
        return kind if "[" in name and kind in KINDS else None

    def holds(self, values: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Where the claim is true: values name -> (B,) gives (B,) bool."""
        self.check(list(values))
        left = values[self.left]
        if self.right is None:
            kind = self._kind(self.left)
            others = [v for name, v in values.items() if name != self.left and self._kind(name) == kind]
            if kind == "M":  # an entry among the entries of its own part: the diagonal or the off-diagonal
                diagonal = self._diagonal(self.left)
                others = [
                    v
                    for name, v in values.items()
                    if name != self.left and self._kind(name) == "M" and self._diagonal(name) == diagonal
                ]
            if not others:
                return torch.ones_like(left, dtype=torch.bool)
            stacked = torch.stack(others)
            return left > stacked.amax(0) if self.relation == "largest" else left < stacked.amin(0)
        right = values[self.right] if isinstance(self.right, str) else torch.full_like(left, self.right)
        return _OPERATORS[self.relation](left, right)

    @staticmethod
    def _diagonal(name: str) -> bool:
        a, b = name[name.index("[") + 1 : -1].split(",")
        return a == b


# The paper's findings (Section IV), by robot and task, then criterion (None: every criterion).
# Jaco7 joints: joint_1 shoulder roll, joint_2 shoulder pitch, joint_3 shoulder yaw, joint_4 elbow, joint_5 wrist roll.
PAPER_CLAIMS: dict[str, dict[str, dict[str | None, tuple[str, ...]]]] = {
    "planar3": {
        "contraction": {
            None: (
                "cost[elbow] is largest",  # "expensive elbow joint"
                "corr[shoulder,wrist] > 0.5",  # "very strong (~.99) positive correlation of shoulder and wrist"
                "corr[shoulder,wrist] > corr[shoulder,elbow]",  # "the strongest being shoulder-wrist", not consecutive joints
                "corr[shoulder,wrist] > corr[elbow,wrist]",
                "corr[shoulder,elbow] > 0",  # "moderate (~.50)" positive correlations
                "corr[elbow,wrist] > 0",
                "kl_gap_heldout > 0",  # Euclidean is not the best fit for contraction
            )
        },
        "expansion": {
            "naturalness": (
                "corr[shoulder,elbow] > 0",
                "corr[elbow,wrist] > 0",
                "corr[shoulder,wrist] < 0",
                "cost[elbow] is largest",
                "cost[wrist] is smallest",
            ),
            "similarity": ("corr[shoulder,elbow] > 0.5", "corr[shoulder,wrist] > 0", "cost[shoulder] is smallest"),
            "closeness": ("corr[shoulder,elbow] > 0.5", "corr[shoulder,wrist] > 0", "cost[shoulder] is smallest"),
            "predictability": (
                "corr[shoulder,elbow] > 0.5",
                "corr[shoulder,wrist] < -0.5",
                "cost[elbow] is largest",
                "cost[wrist] is smallest",
            ),
        },
    },
    "jaco7": {
        "contraction": {
            None: (
                "cost[joint_2] > cost[joint_4]",  # "expensive shoulder pitch and yaw"
                "cost[joint_3] > cost[joint_4]",
            )
        },
        "expansion": {
            None: (
                "cost[joint_4] is largest",  # "an expensive joint 3 (elbow)"
                "cost[joint_1] < cost[joint_4]",  # "shoulder roll, shoulder yaw, and wrist roll were all very cheap"
                "cost[joint_3] < cost[joint_4]",
                "cost[joint_5] < cost[joint_4]",
                "kl_gap_heldout > 0",  # "7DOF expansion tasks needed learning"
            )
        },
    },
}


def paper_claims(robot: str, task: str | None, criterion: str) -> list[str]:
    """The paper's claims for one (robot, task, criterion); [] where it states none (task None: both tasks')."""
    tasks = PAPER_CLAIMS.get(robot, {})
    found: list[str] = []
    for name in tasks if task is None else [task]:
        by_criterion = tasks.get(name, {})
        for claim in (*by_criterion.get(None, ()), *by_criterion.get(criterion, ())):
            if claim not in found:
                found.append(claim)
    return found
