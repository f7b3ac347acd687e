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

`--scene bookshelf` generates questions whose starts, targets and choices are clear of the
paper's bookshelf (`metriclearn.geometry.scene`) and stores the scene in metadata.yaml. Settings
out of range are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from metriclearn.errors import command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.simulation.dataset_build import ROBOT_DEFAULTS, DatasetOptions, make_dataset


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
    parser.add_argument("--overwrite", action="store_true")
    return parser.parse_args(argv)


def main() -> None:
    argv = sys.argv[1:]
    options = DatasetOptions(**vars(parse_args(argv)))
    with command_line_errors():
        _, table = make_dataset(options, shlex.join(["python", "scripts/make_dataset.py", *argv]))
    for (criterion, task), (euclid, learned, truth) in table.items():
        print(f"{criterion:15s} {task:12s} KL Euclidean {euclid:7.2f}  learned {learned:6.2f}  truth {truth:6.2f}")
    print(f"wrote {options.out}")


if __name__ == "__main__":
    main()
