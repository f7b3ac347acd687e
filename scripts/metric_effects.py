"""The effect of the metric (the paper's Section III), measured: effects per (robot, metric, task) and the claims.

    python scripts/metric_effects.py --robot planar3 --out effects/planar3
    python scripts/metric_effects.py --robot jaco7 --out effects/jaco7
    python scripts/metric_effects.py --robot planar3 --metrics cheap_wrist:100 expensive_elbow:100 \\
        --checkpoint outputs/run/metric.ckpt --starts 300 --targets 5 --draws 10 --seed 1 --out effects/strong

measures every metric of ``--metrics`` (``FAMILY[:VALUE]``; default: every family at its default
value), each ``--checkpoint``'s learned metric and always the Euclidean one over ``--draws`` seeded
draws of ``--starts`` contraction and expansion problems each (and ``--targets`` collapse targets
with ``--starts`` starts each), and writes DIR/effects.csv, DIR/effects_draws.csv, DIR/claims.csv
and DIR/effects.json (`metriclearn.analysis.effect_tables`, which describes their columns); prints
each claim's verdict. A conditional checkpoint (``metric=conditional``, M(q_s)) projects every
problem with the M of its own start, and DIR/conditional_tiles.png shows its M at a few starts
(`metriclearn.analysis.conditional_tiles`: jaco7's shoulder yaw at 0, pi/2, pi).

Bad input (an unknown metric, a bad factor, a missing checkpoint or one for another robot, a
count out of range) is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from metriclearn import robots
from metriclearn.analysis.conditional_tiles import start_tiles
from metriclearn.analysis.effect_tables import (
    CLAIMS,
    DRAWS,
    EFFECTS,
    RECORD,
    TILES,
    effect_settings,
    write_effect_tables,
)
from metriclearn.analysis.effects import EffectSettings
from metriclearn.analysis.families import JOINT_ROLES, family_names, from_checkpoint
from metriclearn.errors import command_line_errors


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


def main() -> None:
    argv = sys.argv[1:]
    args = parse_args(argv)
    settings = effect_settings(
        args.robot,
        args.starts,
        args.targets,
        args.draws,
        args.projection_starts,
        seed=args.seed,
        tie_tolerance=args.tie_tolerance,
        perturbation=args.perturbation,
        jump_threshold=args.jump_threshold,
        distinct_tolerance=args.distinct_tolerance,
        threads=args.threads,
    )
    command = shlex.join(["python", "scripts/metric_effects.py", *argv])
    result = write_effect_tables(
        args.robot, settings, args.out, args.metrics, args.checkpoint, command, progress=not args.no_progress
    )
    for _, row in result.claims.iterrows():
        print(f"{row['claim']}: {row['verdict']}")
    out = args.out
    print(f"wrote {out / EFFECTS}, {out / DRAWS}, {out / CLAIMS}, {out / RECORD} ({result.seconds:.0f} s)")
    if write_tiles(args.robot, args.checkpoint, out / TILES):
        print(f"wrote {out / TILES}")


def write_tiles(robot_name: str, checkpoints: list[Path], path: Path) -> bool:
    """The conditional checkpoints' M at a few starts, one row each, as a PNG at `path`; False when there is none."""
    robot = robots.load(robot_name)
    conditional = [m for m in (from_checkpoint(robot, c) for c in checkpoints) if m.conditional is not None]
    if not conditional:
        return False
    from metriclearn.plots import metric_grid, save_png

    tiles = [tile for metric in conditional for tile in start_tiles(robot, metric)]
    save_png(metric_grid(tiles, robot.joint_names, columns=len(tiles) // len(conditional)), path, dpi=100)
    return True


if __name__ == "__main__":
    with command_line_errors():
        main()
