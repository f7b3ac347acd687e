"""Benchmark `fit_conditional` on one jaco7 start-dependence cell at the paper's size, on one thread.

    python scripts/bench_conditional.py [--strengths 10,auto] [--profile N]

The cell of docs/benchmarks.md ("A conditional fit of one start-dependence cell"): 3 shoulder-yaw
bands x 150 questions (m = 4, step 0.6, visual similarity at beta = 2, seed 0), fitted to the
training half of every band (225 questions), ``normalization="free"``, the Fourier basis of
joint_3 (``joints=[2]``, one frequency: 85 parameters), warm-started from the constant full fit.
For each of --strengths (a number, or ``auto``: `choose_strength` over 5 question folds and
`STRENGTHS`): the process CPU and wall seconds (the constant fit it starts from included), the
final fit's iterations, converged, its training KL and corr[joint_2, joint_4] at the first start
of each band. Before them: a tiny warm-up fit (9 questions; it pays the one-time cost of a
process' first `torch.func` transforms) and the CPU of one evaluation of the objective's value,
gradient and exact Hessian (`ConditionalObjective.derivatives`, the bulk of an iteration). --profile N prints cProfile's N costliest calls of the first fit.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import torch

from metriclearn import robots
from metriclearn.analysis.start_dependence import REGIONS, region_questions, visual_probabilities
from metriclearn.learning.conditional_fit import fit_conditional
from metriclearn.learning.conditional_objective import ConditionalObjective


def cell() -> tuple[robots.Robot, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(robot, start (450, 7), choices (450, 4, 7), probs (450, 4), training weights (450,))."""
    robot, g = robots.load("jaco7"), torch.Generator().manual_seed(0)
    made = [region_questions(robot, REGIONS[name], 150, 4, 0.6, g) for name in REGIONS]
    start, choices = torch.cat([s for s, _ in made]), torch.cat([c for _, c in made])
    probs = visual_probabilities(robot, start, choices, 2.0)
    return robot, start, choices, probs, ((torch.arange(450) % 150) < 75).double()


def timed(call, *args):
    """(result, CPU seconds, wall seconds) of call(*args)."""
    cpu, wall = time.process_time(), time.perf_counter()
    result = call(*args)
    return result, time.process_time() - cpu, time.perf_counter() - wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--strengths", default="10,auto", help="comma-separated numbers or 'auto'")
    parser.add_argument("--profile", type=int, default=0, help="print the N costliest calls of the first fit")
    args = parser.parse_args()
    torch.set_num_threads(1)
    robot, start, choices, probs, train = cell()
    continuous = robot.continuous.tolist()

    def fit(strength, questions=slice(None)):
        return fit_conditional(
            7, start[questions], choices[questions], probs[questions], continuous=continuous,
            normalization="free", weights=train[questions], strength=strength, joints=[2],
        )  # fmt: skip

    _, cpu, wall = timed(fit, 10.0, slice(0, 450, 50))
    print(f"warm-up (9 questions, the first derivatives of the process): {cpu:.1f} s CPU, {wall:.1f} s wall")
    objective = ConditionalObjective(
        7, start, choices, probs[None], train[None], continuous, "free", {"joints": [2], "strength": 10.0}
    )
    theta = objective.initial()[None]
    objective.derivatives(theta, torch.arange(1))  # the first call at these shapes traces more
    _, cpu, _ = timed(lambda: [objective.derivatives(theta, torch.arange(1)) for _ in range(5)])
    print(f"one evaluation of the derivatives (value, gradient, exact Hessian): {cpu / 5:.3f} s CPU")
    for index, text in enumerate(args.strengths.split(",")):
        strength = text.strip() if text.strip() == "auto" else float(text)
        profile = cProfile.Profile() if args.profile and index == 0 else None
        result, cpu, wall = timed(profile.runcall, fit, strength) if profile else timed(fit, strength)
        corr = [float(c[1, 3]) for c in result.metric.correlations(start[::150])]
        chosen = f" (chose {result.strength:g})" if strength == "auto" else ""
        print(
            f"strength {text}{chosen}: {cpu:.1f} s CPU, {wall:.1f} s wall; final fit {result.iterations} iterations, "
            f"converged {result.converged}, training KL {result.kl:.6f}; "
            f"corr[joint_2, joint_4] at yaw 0, pi/2, pi: {', '.join(f'{c:+.4f}' for c in corr)}"
        )
        if profile:
            pstats.Stats(profile).sort_stats("cumulative").print_stats(args.profile)


if __name__ == "__main__":
    main()
