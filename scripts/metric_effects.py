"""The effect of the metric (the paper's Section III), measured: effects per (robot, metric, task) and the claims.

    python scripts/metric_effects.py --robot planar3 --out effects/planar3
    python scripts/metric_effects.py --robot jaco7 --out effects/jaco7
    python scripts/metric_effects.py --robot planar3 --metrics cheap_wrist:100 expensive_elbow:100 \\
        --checkpoint outputs/run/metric.ckpt --starts 300 --targets 5 --draws 10 --seed 1 --out effects/strong

measures every metric of ``--metrics`` (``FAMILY[:VALUE]``, `metriclearn.analysis.families`;
default: every family at its default value, factor 10 and strength 0.9), each ``--checkpoint``'s
learned metric and always the Euclidean one over ``--draws`` seeded draws of ``--starts``
contraction and expansion problems each (and ``--targets`` collapse targets with ``--starts``
starts each; `metriclearn.analysis.effects`), and writes

- DIR/effects.csv: one row per (robot, metric, task). Columns: ``robot``, ``metric`` (the
  name: ``cheap_elbow:10``, ``learned:<path>``, ``euclidean``), ``family`` (``given`` for a
  checkpoint), ``task``, ``draws``, then for each quantity its mean over the draws and ``_lo``/``_hi``,
  the 95% Student-t interval of that mean (mean +- t * sd / sqrt(draws)). The quantities:
  ``displacement_<joint>`` and ``euclidean_displacement_<joint>`` (mean |joint change| from the
  start, rad, for the metric's and Euclidean's solutions; joints as ``robot.joint_names``),
  ``joint_distance_to_euclidean`` (rad), ``workspace_distance_to_euclidean`` (mean link-point
  distance, m), ``branch_change_share`` and ``euclidean_branch_change_share`` (elbow across pi),
  ``near_tie_share`` (runner-up minimum within --tie-tolerance of the best cost),
  ``jump_share`` (solution moves more than --jump-threshold rad when the start moves
  --perturbation rad), ``distinct_per_start`` (collapse: distinct solutions within
  --distinct-tolerance rad of one target's starts, per start), ``feasible_share``;
- DIR/effects_draws.csv: the same quantities per draw (column ``draw``), without intervals;
- DIR/claims.csv: columns ``robot``, ``claim``, ``paper`` (the paper's sentence), ``measurement``
  (the numbers), ``rule`` and ``verdict`` (holds / partly: ... / does not hold / not measured),
  computed by `metriclearn.analysis.paper_claims`;
- DIR/effects.json: the command, the settings (counts, seeds of every draw, tolerances, the
  projection options), the metric matrices, the joint roles and the running time.

Bad input (an unknown metric, a bad factor, a missing checkpoint or one for another robot, a
count out of range) is one line on stderr and exit code 2.

Times (the shared two-core machine, one torch thread): planar3 with the defaults (13 metrics,
200 starts, 5 targets, 5 draws) 50 s lightly loaded, 196 s with both cores busy; jaco7 with its
defaults (50 starts, 2 targets, 4 draws, the projection's 16 starts) 297 s with both cores busy
(docs/analysis.md).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import pandas as pd

from metriclearn import robots
from metriclearn.analysis.effects import EffectSettings, measure_effects, summarize
from metriclearn.analysis.families import JOINT_ROLES, family_names, from_checkpoint, named_metric
from metriclearn.analysis.paper_claims import BARELY, COLLAPSE_RATIO, judge_claims
from metriclearn.errors import command_line_errors

EFFECTS, DRAWS, CLAIMS, RECORD = "effects.csv", "effects_draws.csv", "claims.csv", "effects.json"
#: Per robot: --starts, --targets, --draws and the projection's own starts (jaco7's multistart is ~60x slower).
DEFAULTS = {
    "planar3": {"starts": 200, "targets": 5, "draws": 5, "projection_starts": None},
    "jaco7": {"starts": 50, "targets": 2, "draws": 4, "projection_starts": 16},
}


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="planar3", choices=sorted(JOINT_ROLES))
    parser.add_argument("--out", type=Path, required=True, help="folder for effects.csv, claims.csv, effects.json")
    parser.add_argument(
        "--metrics",
        nargs="+",
        default=None,
        metavar="NAME[:VALUE]",
        help=f"metric families (default: all at their default value): {', '.join(family_names())}",
    )
    parser.add_argument("--checkpoint", type=Path, action="append", default=[], help="a learned metric (repeatable)")
    parser.add_argument(
        "--starts",
        type=int,
        help="problems per draw and task, and starts per collapse target (default: planar3 200, jaco7 50)",
    )
    parser.add_argument("--targets", type=int, help="collapse targets per draw and task (default: planar3 5, jaco7 2)")
    parser.add_argument("--draws", type=int, help="independent seeded draws, >= 2 (default: planar3 5, jaco7 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tie-tolerance", type=float, default=EffectSettings.tie_tolerance)
    parser.add_argument("--perturbation", type=float, default=EffectSettings.perturbation)
    parser.add_argument("--jump-threshold", type=float, default=EffectSettings.jump_threshold)
    parser.add_argument("--distinct-tolerance", type=float, default=EffectSettings.distinct_tolerance)
    parser.add_argument(
        "--projection-starts",
        type=int,
        help="metriclearn.project's n_starts for multistart robots "
        "(default: jaco7 16; project's own default 24 elsewhere)",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the projection")
    parser.add_argument("--no-progress", action="store_true")
    return parser.parse_args(argv)


def settings_from(args: argparse.Namespace) -> EffectSettings:
    defaults = DEFAULTS[args.robot]
    starts = args.projection_starts if args.projection_starts is not None else defaults["projection_starts"]
    return EffectSettings(
        n_starts=args.starts if args.starts is not None else defaults["starts"],
        n_targets=args.targets if args.targets is not None else defaults["targets"],
        draws=args.draws if args.draws is not None else defaults["draws"],
        seed=args.seed,
        tie_tolerance=args.tie_tolerance,
        perturbation=args.perturbation,
        jump_threshold=args.jump_threshold,
        distinct_tolerance=args.distinct_tolerance,
        threads=args.threads,
        projection={} if starts is None else {"n_starts": starts},
    )


def main(argv: list[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Measure, write the files, print the claims; returns (effects, claims). MetricLearnError for bad input."""
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    robot = robots.load(args.robot)
    settings = settings_from(args)
    settings.check()
    metrics = [named_metric(robot, spec) for spec in (args.metrics or family_names())]
    metrics += [from_checkpoint(robot, path) for path in args.checkpoint]
    begin = time.perf_counter()
    per_draw = measure_effects(robot, metrics, settings, progress=not args.no_progress)
    seconds = time.perf_counter() - begin
    effects = summarize(per_draw, settings.confidence)
    claims = judge_claims(per_draw, settings.confidence)
    args.out.mkdir(parents=True, exist_ok=True)
    effects.to_csv(args.out / EFFECTS, index=False)
    per_draw.to_csv(args.out / DRAWS, index=False)
    claims.to_csv(args.out / CLAIMS, index=False)
    measured = {m.name: m for m in [named_metric(robot, "euclidean"), *metrics]}
    (args.out / RECORD).write_text(
        json.dumps(
            {
                "command": shlex.join(["python", "scripts/metric_effects.py", *argv]),
                "robot": robot.name,
                "joint_names": list(robot.joint_names),
                "joint_roles": JOINT_ROLES[robot.name],
                "settings": settings.record(),
                "claim_rules": {"barely": BARELY, "collapse_ratio": COLLAPSE_RATIO},
                "metrics": {name: {"family": m.family, "matrix": m.matrix.tolist()} for name, m in measured.items()},
                "seconds": round(seconds, 1),
            },
            indent=2,
        )
        + "\n"
    )
    for _, row in claims.iterrows():
        print(f"{row['claim']}: {row['verdict']}")
    print(f"wrote {args.out / EFFECTS}, {args.out / DRAWS}, {args.out / CLAIMS}, {args.out / RECORD} ({seconds:.0f} s)")
    return effects, claims


if __name__ == "__main__":
    with command_line_errors():
        main()
