"""Power analysis: how many participants recover a planted metric, per family and number of questions.

    python scripts/power.py --robot planar3 --criterion naturalness --task contraction \\
        --planted ground_truth --families full,diagonal --participants 5,10,20,50,100,200,500,1000 \\
        --questions 18,36,72,200 --replicates 50 --seed 0 --out power/planar3

plants a metric (``ground_truth``: the population metric recorded in the dataset's
metadata.yaml for the criterion and task; or a file: a run's metrics.json, a JSON matrix, a
.npy or a text matrix), simulates `replicates` studies per grid cell with the dataset's recorded
simulation settings (beta, lapse, participant variation; each can be overridden), fits each
family (``mixture``: each study's participants by a mixture of ``--components``, default
full,euclidean, scored by its free metric; the other families fit the pooled answers) and
writes DIR/power.csv (each cell appended as soon as it is fitted), DIR/power.png and
DIR/settings.json (`metriclearn.evaluation.power_study`, `metriclearn.reports.power_report`);
prints the table and the participants needed for alignment 0.95 and 0.99 per family at
``--at-questions`` (default 36), read from the 2.5% percentile (97.5% of studies reach it) and
from the mean.

20 replicates (the default) put the 2.5% percentile near the smallest of 20 studies, so its
"participants needed" comes out up to one grid step more cautious than with 50. Bad input is one
line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from metriclearn import robots
from metriclearn.errors import command_line_errors
from metriclearn.evaluation.power_study import SETTINGS, TABLE, PowerOptions
from metriclearn.reports.power_report import FIGURE, write_power_study


def _ints(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated integers, e.g. 5,10,20") from None


def _names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _df(text: str) -> int | str:
    """An integer, or 'none' (everyone the population correlations); not given: the dataset's."""
    if text.lower() in ("none", "null"):
        return "none"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer or none") from None


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="planar3", choices=sorted(robots.ROBOTS))
    parser.add_argument("--criterion", default="naturalness")
    parser.add_argument("--task", default="contraction", choices=["contraction", "expansion"])
    parser.add_argument(
        "--planted",
        default="ground_truth",
        help="'ground_truth' (the dataset's population metric) or a metrics.json / .json / .npy / text matrix",
    )
    parser.add_argument(
        "--dataset",
        type=Path,
        help="dataset whose metadata.yaml gives the ground truth and the simulation "
        "settings (default: the shipped <robot>_sim)",
    )
    parser.add_argument(
        "--families",
        default="full,diagonal",
        help="comma-separated metric families; 'mixture' fits each study's participants by a mixture (--components)",
    )
    parser.add_argument(
        "--components",
        help="the mixture's comma-separated component families (with --families ...,mixture); default: full,euclidean",
    )
    parser.add_argument("--restarts", type=int, default=2, help="the mixture's EM restarts per study")
    parser.add_argument("--participants", type=_ints, default=[5, 10, 20, 50, 100, 200, 500, 1000])
    parser.add_argument("--questions", type=_ints, default=[18, 36, 72, 200])
    parser.add_argument(
        "--replicates", type=int, default=20, help="studies per cell (the numbers in docs/evaluation.md: 50)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beta", type=float, help="default: the dataset's simulation")
    parser.add_argument("--lapse", type=float, help="default: the dataset's simulation")
    parser.add_argument(
        "--euclidean-share", type=float, help="share of Euclidean-minded participants; default: the dataset's"
    )
    parser.add_argument("--cost-log-sd", type=float, help="default: the dataset's simulation")
    parser.add_argument("--correlation-df", type=_df, help="an integer or none; default: the dataset's")
    parser.add_argument("--claim", action="append", default=[], help="a further claim to check (repeatable)")
    parser.add_argument(
        "--at-questions", type=int, default=36, help="questions at which to answer 'participants needed'"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, required=True, help="folder for power.csv, power.png, settings.json")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing power.csv")
    parser.add_argument("--no-progress", action="store_true")
    return parser.parse_args(argv)


def main() -> None:
    argv = sys.argv[1:]
    args = parse_args(argv)
    options = PowerOptions(
        robot=args.robot,
        criterion=args.criterion,
        task=args.task,
        planted=args.planted,
        dataset=args.dataset,
        families=tuple(_names(args.families)),
        participants=tuple(args.participants),
        questions=tuple(args.questions),
        replicates=args.replicates,
        seed=args.seed,
        simulation={
            "beta": args.beta,
            "lapse": args.lapse,
            "cost_log_sd": args.cost_log_sd,
            "correlation_df": args.correlation_df,
            "euclidean_share": args.euclidean_share,
        },
        claims=tuple(args.claim),
        threads=args.threads,
        components=None if args.components is None else tuple(_names(args.components)),
        restarts=args.restarts,
    )
    command = shlex.join(["python", "scripts/power.py", *argv])
    study = write_power_study(options, args.out, args.overwrite, command, progress=not args.no_progress)
    print(study.text(args.at_questions))
    print(f"\nwrote {args.out / TABLE}, {args.out / FIGURE}, {args.out / SETTINGS}")


if __name__ == "__main__":
    with command_line_errors():
        main()
