"""The effect of the metric (the paper's Section III), measured and written to a folder: effects, draws, claims, record.

`write_effect_tables` measures every named metric (``FAMILY[:VALUE]``, `metriclearn.analysis.families`;
default: every family at its default value, factor 10 and strength 0.9), each checkpoint's learned
metric and always the Euclidean one over the settings' seeded draws (`metriclearn.analysis.effects`),
and writes

- ``effects.csv``: one row per (robot, metric, task). Columns: ``robot``, ``metric`` (the
  name: ``cheap_elbow:10``, ``learned:<path>``, ``euclidean``), ``family`` (``given`` for a
  checkpoint), ``task``, ``draws``, then for each quantity its mean over the draws and ``_lo``/``_hi``,
  the 95% Student-t interval of that mean (mean +- t * sd / sqrt(draws)). The quantities:
  ``displacement_<joint>`` and ``euclidean_displacement_<joint>`` (mean |joint change| from the
  start, rad, for the metric's and Euclidean's solutions; joints as ``robot.joint_names``),
  ``joint_distance_to_euclidean`` (rad), ``workspace_distance_to_euclidean`` (mean link-point
  distance, m), ``branch_change_share`` and ``euclidean_branch_change_share`` (elbow across pi),
  ``near_tie_share`` (runner-up minimum within the tie tolerance of the best cost),
  ``jump_share`` (solution moves more than the jump threshold when the start moves by the
  perturbation), ``distinct_per_start`` (collapse: distinct solutions within the distinct
  tolerance of one target's starts, per start), ``feasible_share``;
- ``effects_draws.csv``: the same quantities per draw (column ``draw``), without intervals;
- ``claims.csv``: columns ``robot``, ``claim``, ``paper`` (the paper's sentence), ``measurement``
  (the numbers), ``rule`` and ``verdict`` (holds / partly: ... / does not hold / not measured),
  computed by `metriclearn.analysis.paper_claims`;
- ``effects.json``: the command, the settings (counts, seeds of every draw, tolerances, the
  projection options), the metric matrices (a conditional checkpoint's: ``matrix`` null,
  ``conditional`` true and ``at_starts``, its M at the starts of
  `metriclearn.evaluation.reference_starts`), the joint roles and the running time.

`effect_settings` fills the counts a robot needs by default (`ROBOT_DEFAULTS`: jaco7's multistart
projection costs far more per problem than planar3's). Bad input (an unknown metric, a bad factor,
a missing checkpoint or one for another robot, a count out of range) is a MetricLearnError before
anything is measured or written. ``scripts/metric_effects.py`` is its command line.

>>> effect_settings("jaco7", draws=3).n_starts, effect_settings("jaco7").projection
(50, {'n_starts': 16})
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from metriclearn import robots
from metriclearn.analysis.conditional_tiles import start_tiles
from metriclearn.analysis.effects import EffectSettings, measure_effects, summarize
from metriclearn.analysis.families import JOINT_ROLES, NamedMetric, family_names, from_checkpoint, named_metric
from metriclearn.analysis.paper_claims import BARELY, COLLAPSE_RATIO, judge_claims
from metriclearn.evaluation.reference_starts import reference_starts

__all__ = [
    "CLAIMS",
    "DRAWS",
    "EFFECTS",
    "RECORD",
    "TILES",
    "ROBOT_DEFAULTS",
    "EffectTables",
    "effect_settings",
    "write_effect_tables",
]

EFFECTS, DRAWS, CLAIMS, RECORD = "effects.csv", "effects_draws.csv", "claims.csv", "effects.json"
#: The figure of the conditional checkpoints' M at a few starts (``scripts/metric_effects.py`` draws it, the report shows it).
TILES = "conditional_tiles.png"
#: Per robot: starts, targets, draws and the projection's own starts (None: `metriclearn.project`'s default).
ROBOT_DEFAULTS: dict[str, dict[str, int | None]] = {
    "planar3": {"starts": 200, "targets": 5, "draws": 5, "projection_starts": None},
    "jaco7": {"starts": 50, "targets": 2, "draws": 4, "projection_starts": 16},
}


def effect_settings(
    robot: str,
    starts: int | None = None,
    targets: int | None = None,
    draws: int | None = None,
    projection_starts: int | None = None,
    **given: Any,
) -> EffectSettings:
    """`EffectSettings` with `robot`'s defaults for the counts not given; `given`: the other fields (seed, tolerances,
    threads)."""
    defaults = ROBOT_DEFAULTS[robot]
    projection = projection_starts if projection_starts is not None else defaults["projection_starts"]
    return EffectSettings(
        n_starts=starts if starts is not None else defaults["starts"],
        n_targets=targets if targets is not None else defaults["targets"],
        draws=draws if draws is not None else defaults["draws"],
        projection={} if projection is None else {"n_starts": projection},
        **given,
    )


@dataclass(frozen=True)
class EffectTables:
    """What `write_effect_tables` measured: effects (the means with intervals), claims (judged), per_draw (the
    quantities of every draw) and the seconds the measurement took."""

    effects: pd.DataFrame
    claims: pd.DataFrame
    per_draw: pd.DataFrame
    seconds: float


def _metric_record(robot: robots.Robot, metric: NamedMetric) -> dict[str, Any]:
    """A metric's family and matrix; a conditional one's matrix is null and its M at the reference starts listed."""
    if metric.conditional is None:
        return {"family": metric.family, "matrix": metric.matrix.tolist()}
    starts = reference_starts(robot, metric.conditional.joints)
    tiles = [
        {"label": label, "start": start.tolist(), "matrix": m.tolist()}
        for (label, start), (_, m) in zip(starts.items(), start_tiles(robot, metric))
    ]
    return {"family": metric.family, "conditional": True, "matrix": None, "at_starts": tiles}


def _record(
    robot: robots.Robot, settings: EffectSettings, metrics: Sequence[NamedMetric], command: str, seconds: float
) -> dict[str, Any]:
    """effects.json's content: what was measured, how, and how long it took."""
    measured = {m.name: m for m in [named_metric(robot, "euclidean"), *metrics]}
    return {
        "command": command,
        "robot": robot.name,
        "joint_names": list(robot.joint_names),
        "joint_roles": JOINT_ROLES[robot.name],
        "settings": settings.record(),
        "claim_rules": {"barely": BARELY, "collapse_ratio": COLLAPSE_RATIO},
        "metrics": {name: _metric_record(robot, m) for name, m in measured.items()},
        "seconds": round(seconds, 1),
    }


def write_effect_tables(
    robot: str | robots.Robot,
    settings: EffectSettings,
    out: str | Path,
    metrics: Sequence[str] | None = None,
    checkpoints: Sequence[str | Path] = (),
    command: str = "",
    progress: bool = True,
) -> EffectTables:
    """Measure `metrics` (names; default every family) and `checkpoints`' metrics, write the four files into `out`.

    `command` is recorded in effects.json as what produced them.
    """
    robot = robots.load(robot) if isinstance(robot, str) else robot
    settings.check()
    named = [named_metric(robot, spec) for spec in (metrics or family_names())]
    named += [from_checkpoint(robot, path) for path in checkpoints]
    begin = time.perf_counter()
    per_draw = measure_effects(robot, named, settings, progress=progress)
    seconds = time.perf_counter() - begin
    result = EffectTables(
        summarize(per_draw, settings.confidence), judge_claims(per_draw, settings.confidence), per_draw, seconds
    )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result.effects.to_csv(out / EFFECTS, index=False)
    per_draw.to_csv(out / DRAWS, index=False)
    result.claims.to_csv(out / CLAIMS, index=False)
    (out / RECORD).write_text(json.dumps(_record(robot, settings, named, command, seconds), indent=2) + "\n")
    return result
