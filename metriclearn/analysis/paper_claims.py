"""The paper's Section III claims next to the measurement, each judged by a stated rule.

Every comparison is over the R draws of `effects.measure_effects`: a difference "is above 0"
when the Student-t interval (`t_intervals.mean_interval`, the table's confidence) of its per-draw
values lies above 0. A claim's verdict is "holds" when its rule holds for every case it covers
(metric, task), "does not hold" when it holds for none and none shows even the claimed direction
(a difference of the claimed sign, above 0, without the claimed size), "partly" otherwise (with the
counts and the cases that fail), and "not measured" when no metric the claim speaks of was measured.

- expansion_barely_depends_on_metric: for every non-Euclidean metric, the joint distance between
  its and Euclidean's solutions is larger on contraction than on expansion (difference above 0:
  the direction) and the expansion distance is at most `BARELY` times the contraction one (the size).
- expensive_shoulder_ill_conditions_contraction: a task is ill-conditioned for a metric when its
  near-tie share or its jump share exceeds Euclidean's on that task (difference above 0). Holds:
  contraction ill-conditioned, expansion not; partly: both; does not hold: contraction not.
- cheap_wrist_and_expensive_elbow_collapse: a (metric, task) collapses when its distinct solutions
  per start are fewer than Euclidean's (difference above 0: the direction) and at most
  `COLLAPSE_RATIO` times them (the size); the cases are cheap_wrist and expensive_elbow on both tasks.
- expensive_wrist_keeps_starts_apart: the same collapse rule must fail for expensive_wrist on both tasks.

>>> [claim.name for claim in CLAIMS]
['expansion_barely_depends_on_metric', 'expensive_shoulder_ill_conditions_contraction', 'cheap_wrist_and_expensive_elbow_collapse', 'expensive_wrist_keeps_starts_apart']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from metriclearn.analysis.t_intervals import mean_interval

__all__ = ["BARELY", "COLLAPSE_RATIO", "Claim", "CLAIMS", "judge_claims", "COLUMNS"]

BARELY = 0.5
COLLAPSE_RATIO = 0.5
COLUMNS = ("robot", "claim", "paper", "measurement", "rule", "verdict")


@dataclass(frozen=True)
class _Case:
    """One checked case of a claim: its label (metric, task), what was measured (text), whether the rule holds for it
    and whether at least its direction does (None: the rule has no separate direction)."""

    label: str
    text: str
    holds: bool
    direction: bool | None = None

    @property
    def leans(self) -> bool:
        return self.holds or bool(self.direction)


class _Measured:
    """The per-draw table of one robot, with the comparisons the rules need."""

    def __init__(self, per_draw: pd.DataFrame, confidence: float):
        self.table, self.confidence = per_draw, confidence

    def metrics(self, family: str | None = None) -> list[str]:
        rows = self.table if family is None else self.table[self.table["family"] == family]
        return list(dict.fromkeys(rows["metric"]))

    def values(self, metric: str, task: str, quantity: str) -> pd.Series:
        rows = self.table[(self.table["metric"] == metric) & (self.table["task"] == task)]
        return rows.set_index("draw")[quantity].sort_index()

    def interval(self, values: pd.Series) -> tuple[float, float, float]:
        return mean_interval(values.tolist(), self.confidence)

    def describe(self, metric: str, task: str, quantity: str) -> str:
        mean, low, high = self.interval(self.values(metric, task, quantity))
        return f"{mean:.3f} [{low:.3f}, {high:.3f}]"

    def above_zero(self, difference: pd.Series) -> tuple[bool, str]:
        mean, low, high = self.interval(difference)
        return low > 0, f"{mean:+.3f} [{low:+.3f}, {high:+.3f}]"


@dataclass(frozen=True)
class Claim:
    """A claim: its `name`, the paper's sentence `paper`, its `rule` in words, the metrics it `needs` and the cases it checks."""

    name: str
    paper: str
    rule: str
    needs: str
    cases: Callable[[_Measured], list[_Case]]


def _expansion_cases(m: _Measured) -> list[_Case]:
    cases = []
    for metric in m.metrics():
        if metric == "euclidean":
            continue
        contraction = m.values(metric, "contraction", "joint_distance_to_euclidean")
        expansion = m.values(metric, "expansion", "joint_distance_to_euclidean")
        larger, difference = m.above_zero(contraction - expansion)
        ratio = expansion.mean() / contraction.mean()
        cases.append(
            _Case(
                metric,
                f"{metric}: contraction {m.describe(metric, 'contraction', 'joint_distance_to_euclidean')} "
                f"vs expansion {m.describe(metric, 'expansion', 'joint_distance_to_euclidean')} rad "
                f"(difference {difference}, ratio {ratio:.2f})",
                larger and ratio <= BARELY,
                larger,
            )
        )
    return cases


def _ill_conditioned(m: _Measured, metric: str, task: str) -> tuple[bool, str]:
    verdicts, texts = [], []
    for quantity in ("near_tie_share", "jump_share"):
        above, difference = m.above_zero(m.values(metric, task, quantity) - m.values("euclidean", task, quantity))
        verdicts.append(above)
        texts.append(
            f"{quantity} {m.describe(metric, task, quantity)} vs Euclidean "
            f"{m.describe('euclidean', task, quantity)} (difference {difference})"
        )
    return any(verdicts), f"{metric} {task}: " + "; ".join(texts) + (" -> ill-conditioned" if any(verdicts) else "")


def _shoulder_cases(m: _Measured) -> list[_Case]:
    cases = []
    for metric in m.metrics("expensive_shoulder"):
        contraction, text_c = _ill_conditioned(m, metric, "contraction")
        expansion, text_e = _ill_conditioned(m, metric, "expansion")
        # partly (both ill-conditioned) is one case that holds and one that does not
        cases += [
            _Case(f"{metric} contraction", text_c, contraction),
            _Case(f"{metric} expansion", text_e, contraction and not expansion),
        ]
    return cases


def _collapsed(m: _Measured, metric: str, task: str) -> tuple[bool, bool, str]:
    """Whether (metric, task) collapses, whether it has fewer distinct solutions than Euclidean at all, and the numbers."""
    values, baseline = (m.values(name, task, "distinct_per_start") for name in (metric, "euclidean"))
    fewer, difference = m.above_zero(baseline - values)
    ratio = values.mean() / baseline.mean()
    return (
        fewer and ratio <= COLLAPSE_RATIO,
        fewer,
        (
            f"{metric} {task}: distinct per start {m.describe(metric, task, 'distinct_per_start')} vs Euclidean "
            f"{m.describe('euclidean', task, 'distinct_per_start')} (Euclidean minus metric {difference}, ratio {ratio:.2f})"
        ),
    )


def _collapse_cases(families: tuple[str, ...], expected: bool) -> Callable[[_Measured], list[_Case]]:
    def cases(m: _Measured) -> list[_Case]:
        found = []
        for family in families:
            for metric in m.metrics(family):
                for task in ("contraction", "expansion"):
                    collapsed, fewer, text = _collapsed(m, metric, task)
                    verdict = " -> collapses" if collapsed else " -> fewer, no collapse" if fewer else " -> no collapse"
                    found.append(
                        _Case(f"{metric} {task}", text + verdict, collapsed == expected, fewer if expected else None)
                    )
        return found

    return cases


CLAIMS = (
    Claim(
        "expansion_barely_depends_on_metric",
        "We notice that in the contraction task, the choice of a metric (Euclidean in gray vs. non-Euclidean in "
        "orange) changes the projection point onto the manifold significantly. On the other hand, in the expansion "
        "task, the two metrics return nearly identical solutions.",
        f"per non-Euclidean metric: joint distance to Euclidean's solution, contraction minus expansion, above 0 "
        f"(95% t-interval over draws; the direction) and expansion <= {BARELY} x contraction (the size)",
        "a non-Euclidean metric",
        _expansion_cases,
    ),
    Claim(
        "expensive_shoulder_ill_conditions_contraction",
        "For contraction tasks, when we minimize just over this one dimension, we unfortunately experience "
        "ill-conditioned behavior. [...] Note that ill-conditioning only appears in contraction tasks, and not in "
        "expansion tasks.",
        "ill-conditioned = near-tie share or jump share minus Euclidean's above 0 (95% t-interval over draws); "
        "holds: contraction ill-conditioned and expansion not; partly: both; does not hold: contraction not",
        "expensive_shoulder",
        _shoulder_cases,
    ),
    Claim(
        "cheap_wrist_and_expensive_elbow_collapse",
        "With this metric, the shape of the manifold is such that many starting points end up being projected to "
        "the same two configurations [...] in general, expensive elbow metrics leads to a singularity in the "
        "optimization in both contraction and expansion tasks for the 3DOF robot. We notice that an expensive elbow "
        "metric behaves identically to a cheap wrist metric for these tasks.",
        f"collapse = Euclidean's distinct solutions per start minus the metric's above 0 (95% t-interval over "
        f"draws; the direction) and the metric's at most {COLLAPSE_RATIO} x Euclidean's (the size); cases: "
        "cheap_wrist and expensive_elbow, each task",
        "cheap_wrist or expensive_elbow",
        _collapse_cases(("cheap_wrist", "expensive_elbow"), expected=True),
    ),
    Claim(
        "expensive_wrist_keeps_starts_apart",
        "In general, such a metric is more well-behaved, in the sense that different starting configurations "
        "project to different solutions if they have a different wrist value.",
        "no collapse (the rule above) for expensive_wrist, on either task",
        "expensive_wrist",
        _collapse_cases(("expensive_wrist",), expected=False),
    ),
)


def _verdict(cases: list[_Case]) -> str:
    held = sum(c.holds for c in cases)
    leaning = sum(c.leans and not c.holds for c in cases)
    if held == len(cases):
        return "holds"
    if held + leaning == 0:
        return "does not hold"
    failing = ", ".join(c.label for c in cases if not c.holds)
    direction = f", {leaning} more in direction only" if leaning else ""
    return f"partly: {held} of {len(cases)} cases hold{direction} (not: {failing})"


def judge_claims(per_draw: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """The claims for each robot of a `measure_effects` table: one row per (robot, claim), columns `COLUMNS`."""
    rows = []
    for robot, table in per_draw.groupby("robot", sort=False):
        measured = _Measured(table, confidence)
        for claim in CLAIMS:
            cases = claim.cases(measured)
            if not cases:
                measurement, verdict = f"no {claim.needs} metric measured", f"not measured (needs {claim.needs})"
            else:
                measurement, verdict = " | ".join(c.text for c in cases), _verdict(cases)
            rows.append(
                {
                    "robot": robot,
                    "claim": claim.name,
                    "paper": claim.paper,
                    "measurement": measurement,
                    "rule": claim.rule,
                    "verdict": verdict,
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))
