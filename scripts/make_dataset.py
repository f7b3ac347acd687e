"""Build a simulated preference dataset folder, deterministically from a seed.

Questions come from the paper's generator, answers from Boltzmann-rational simulated participants
whose population metrics follow the paper's findings (`metriclearn.simulation.dataset_build`). The
folder gets questions.csv, responses.csv, metadata.yaml (with this command, seeds and the full
ground truth) and a README with the KL table of the paper's model on the data, next to the
paper's Tables I/II; the table is printed.

With --calibrate, beta and the share of Euclidean-minded participants are chosen per
(criterion, task) so that the expected Euclidean and learned KL match the paper's tables, and the
answers' seed is the first of seed + 1, seed + 2, ... whose study lies within --tolerance of every
cell. The shipped datasets:

    python scripts/make_dataset.py --robot planar3 --out datasets/planar3_sim --seed 0 --calibrate
    python scripts/make_dataset.py --robot jaco7 --out datasets/jaco7_sim --seed 0 --calibrate

`--design d_optimal --pilot DATASET` (or `--prior FAMILY`; criteria `metriclearn.design.CRITERIA`) draws a pool
of --pool-size candidates by the same generator (half of each task, seed --pool-seed) and chooses --contraction and
--expansion questions from it (`metriclearn.design.static_design.design_questions`); metadata.yaml's
`questions.design` records the criterion, the pool's size and seed, the prior and the chosen pool rows:

    python scripts/make_dataset.py --robot planar3 --out designed --design d_optimal --prior euclidean

`--scene bookshelf` generates questions whose starts, targets and choices are clear of the
paper's bookshelf (`metriclearn.geometry.scene`) and stores the scene in metadata.yaml. Settings
out of range are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from metriclearn import robots
from metriclearn.data import load_dataset
from metriclearn.design import CRITERIA, draw_pool
from metriclearn.design.static_design import design_questions
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.model.metrics import METRICS
from metriclearn.simulation.dataset_build import ROBOT_DEFAULTS, DatasetOptions, Designed, make_dataset


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True, choices=sorted(ROBOT_DEFAULTS))
    parser.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    parser.add_argument(
        "--seed", type=int, default=0, help="questions use seed, answers seed + 1 (or later, --calibrate)"
    )
    parser.add_argument("--contraction", type=int, default=18, help="number of contraction questions")
    parser.add_argument("--expansion", type=int, default=18, help="number of expansion questions")
    parser.add_argument("--m", type=int, default=4, help="choices per question")
    parser.add_argument("--participants", type=int, help="default: 23 (planar3), 20 (jaco7)")
    parser.add_argument(
        "--beta", type=float, default=1.0, help="rationality; 1 matches the paper's model (not with --calibrate)"
    )
    parser.add_argument("--lapse", type=float, default=0.05, help="probability of a uniformly random answer")
    parser.add_argument("--cost-log-sd", type=float, help="per-participant sd of log joint costs")
    parser.add_argument("--correlation-df", type=int, help="Wishart dof of per-participant correlations")
    parser.add_argument(
        "--calibrate",
        action="store_true",
        help="choose beta and the Euclidean-minded share per cell to match the paper's Tables I/II",
    )
    parser.add_argument("--tolerance", type=float, default=0.3, help="--calibrate: largest relative miss per cell")
    parser.add_argument("--studies", type=int, default=16, help="--calibrate: simulated studies per grid point")
    parser.add_argument("--answer-seeds", type=int, default=50, help="--calibrate: answer seeds to try at most")
    parser.add_argument(
        "--scene",
        choices=sorted(SCENES),
        help="what starts, targets and choices stay clear of, stored in metadata.yaml (default: the robot's own)",
    )
    parser.add_argument("--design", choices=sorted(CRITERIA), help="choose the questions from a pool by this criterion")
    prior = parser.add_mutually_exclusive_group()
    prior.add_argument("--pilot", type=Path, help="--design: a pilot dataset whose fit (Laplace) is the prior")
    prior.add_argument("--prior", choices=sorted(METRICS), help="--design: a metric family prior (default euclidean)")
    parser.add_argument("--pool-size", type=int, default=400, help="--design: candidates, half of each task")
    parser.add_argument("--pool-seed", type=int, help="--design: the pool's generator seed (default: --seed)")
    parser.add_argument("--overwrite", action="store_true")
    return parser.parse_args(argv)


DESIGN_ARGS = ("design", "pilot", "prior", "pool_size", "pool_seed")


def designed(args: argparse.Namespace, options: DatasetOptions) -> Designed | None:
    """The designed questions and their record, or None without --design."""
    if args.design is None:
        if args.pilot or args.prior:
            raise MetricLearnError("--pilot and --prior choose a design's prior; they need --design CRITERION")
        return None
    robot = robots.load(options.robot)
    scene = SCENES[options.scene]() if options.scene else None
    half = args.pool_size // 2
    seed = options.seed if args.pool_seed is None else args.pool_seed
    pool = draw_pool(robot, args.pool_size - half, half, m=options.m, seed=seed, scene=scene, progress=True)
    prior = load_dataset(args.pilot) if args.pilot else (args.prior or "euclidean")
    counts = {"contraction": options.contraction, "expansion": options.expansion}
    return design_questions(pool, args.design, counts, prior, seed=options.seed)


def main() -> None:
    argv = sys.argv[1:]
    args = parse_args(argv)
    options = DatasetOptions(**{k: v for k, v in vars(args).items() if k not in DESIGN_ARGS})
    with command_line_errors():
        design = designed(args, options)
        _, table = make_dataset(options, shlex.join(["python", "scripts/make_dataset.py", *argv]), design)
    for (criterion, task), (euclid, learned, truth) in table.items():
        print(f"{criterion:15s} {task:12s} KL Euclidean {euclid:7.2f}  learned {learned:6.2f}  truth {truth:6.2f}")
    print(f"wrote {options.out}")


if __name__ == "__main__":
    main()
