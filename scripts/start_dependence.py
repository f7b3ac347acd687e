"""The start-dependence experiment (the paper's Fig. "constantproblems"): one constant metric for every start?

    python scripts/start_dependence.py --out start_dependence/ [--questions 150] [--draws 3] [--beta 2] [--seed 0] [--family full]
    python scripts/start_dependence.py --out sizes/ --sizes 1,3,10,30 [--growth questions] [--draws 5] [--folds 2]
        [--basis-joints yaw] [--frequencies 1] [--strengths 0.1,1,10,100] [--no-conditional]

For jaco7 starts in three bands of the shoulder yaw (joint_3 near 0, pi/2 and pi), participants
who judge visual similarity by how far the arm's points move answer questions of which nearby
configuration looks most like the start (`metriclearn.analysis.start_dependence`).

Without --sizes (infinitely many participants, exact probabilities): a full metric is fitted
per band and one to all bands; each is scored on every band's held-out questions. Writes
heldout.csv, summary.csv, metrics.json and the figures
(`metriclearn.reports.start_dependence_report`) and prints the summary.

With --sizes (finite studies: the paper's 36 questions x 20 participants times each factor,
grown by participants or by questions, `metriclearn.analysis.finite_study`): the constant
metric, per-band constants and the conditional metric are compared on held-out folds of the
questions, paired by draw (`metriclearn.reports.study_size_report`); prints the paired gains
over the constant metric and the verdict. The conditional's Fourier basis reads the shoulder
yaw (--basis-joints yaw) or every joint (all), its strength chosen from --strengths by held-out
likelihood inside each training split (`metriclearn.analysis.conditional_fitter`).

Bad arguments are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from metriclearn import robots
from metriclearn.analysis.conditional_fitter import ConditionalSettings, StrengthSelectedFit
from metriclearn.analysis.finite_study import Growth
from metriclearn.analysis.start_models import YAW
from metriclearn.analysis.study_sizes import SizeSettings
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.reports.start_dependence_report import StartDependenceRun, write_start_dependence
from metriclearn.reports.study_size_report import write_study_sizes


def _numbers(option: str, text: str, kind: type) -> tuple:
    try:
        return tuple(kind(f) for f in text.split(","))
    except ValueError:
        raise MetricLearnError(f"{option} {text!r}; expected comma-separated {kind.__name__}s, e.g. 1,3,10") from None


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="folder to write (created)")
    parser.add_argument("--questions", type=int, default=150, help="questions per band (half train, half held out)")
    parser.add_argument("--draws", type=int, default=None, help="independent draws (3; with --sizes 5)")
    parser.add_argument("--beta", type=float, default=2.0, help="visual-similarity rationality, 1/m^2")
    parser.add_argument("--step", type=float, default=0.6, help="sd of the choices' joint steps, rad")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--family", default="full", help="metric family fitted per band (full, diagonal)")
    parser.add_argument(
        "--sizes", default=None, help="finite studies of these multiples of the paper's, e.g. 1,3,10,30"
    )
    parser.add_argument("--growth", default="questions", help="with --sizes: grow by questions or participants")
    parser.add_argument("--folds", type=int, default=2, help="with --sizes: folds of the questions")
    parser.add_argument("--basis-joints", default="yaw", help="with --sizes: the conditional's basis reads yaw or all")
    parser.add_argument("--frequencies", type=int, default=1, help="with --sizes: the Fourier basis' frequencies")
    parser.add_argument("--strengths", default="0.1,1,10,100", help="with --sizes: strengths to choose from")
    parser.add_argument("--no-conditional", action="store_true", help="with --sizes: compare the constants only")
    return parser


def _sizes(args: argparse.Namespace) -> None:
    try:
        growth = Growth(args.growth)
    except ValueError:
        raise MetricLearnError(f"--growth {args.growth!r}; expected one of {[g.value for g in Growth]}") from None
    joints = {"yaw": (YAW,), "all": None}
    if args.basis_joints not in joints:
        raise MetricLearnError(f"--basis-joints {args.basis_joints!r}; expected one of {list(joints)}")
    draws = 5 if args.draws is None else args.draws
    factors = _numbers("--sizes", args.sizes, int)
    settings = SizeSettings(
        factors, growth, draws, args.folds, args.family, beta=args.beta, step=args.step, seed=args.seed
    )
    basis = ConditionalSettings(
        frequencies=args.frequencies,
        joints=joints[args.basis_joints],
        strengths=_numbers("--strengths", args.strengths, float),
    )
    conditional = None if args.no_conditional else StrengthSelectedFit(robots.load("jaco7").continuous, basis)
    gains, lines = write_study_sizes(settings, args.out, conditional)
    print(gains.to_string(index=False))
    print("\n".join(lines))


def main() -> None:
    args = _parser().parse_args()
    with command_line_errors():
        if args.sizes is not None:
            _sizes(args)
            return
        draws = 3 if args.draws is None else args.draws
        run = StartDependenceRun(args.questions, draws, args.beta, args.step, args.seed, args.family)
        table = write_start_dependence(run, args.out)
        print(table.to_string(index=False))


if __name__ == "__main__":
    main()
