"""Answers needed to reach a planted metric under random, d_optimal and sequential information_gain designs.

For each shipped dataset (planar3: family full, target alignment 0.95; jaco7: diagonal, 0.90) the
planted metric is its naturalness contraction population metric; each scenario
(`metriclearn.evaluation.active_summary.recorded_scenarios`: the recorded, mixed simulation fitted
with the mixture, and the paper's model as a control fitted with it) simulates --studies studies
per design (`metriclearn.evaluation.active_study.run_study`) of --participants x --questions
answers (the paper's budget 23 x 36) from a contraction pool of --pool candidates of the
generator's (drawn once per robot and seed, kept in --pool-dir: a 2,000-candidate jaco7 pool takes
long to draw). It prints, per (robot, scenario, design), the mean answers to the target (--target:
one for every robot) and the alignment at the budget with 95% intervals over the studies, each
study's answers to the target (and, as each study ends, its alignment at every checkpoint), the sequential design's time per question (estimate update and
choice, median, p95 and max; the mixture estimate's refits, once a round, apart: a survey runs them off the
request path), and last the ratios of random's answers to d_optimal's and to
information_gain's, pooled over the cells, first to the sustained crossing (the first checkpoint from which
the fit stays at the target), last, the headline, to the first crossing (--scenarios picks recorded, control or both; --designs
which designs, random among them for the ratios). d_optimal chooses --stage rounds at a time, the
first at the Euclidean prior, each later stage at the fit of the answers so far (--stage equal to
--questions: the static design at the prior); in a mixed scenario the sequential design's
estimate is the mixture's (--single-estimate: one metric), scoring I(Y; M) or with --component-gain I(Y; M, z),
the component each participant answers by included:

    OMP_NUM_THREADS=1 python scripts/bench_active.py --studies 20 --pool 2000
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import load_dataset
from metriclearn.design import Pool, draw_pool
from metriclearn.design.design_problem import DesignOptions
from metriclearn.evaluation.active_study import StudyShape, answers_to_sustained_target, answers_to_target, run_study
from metriclearn.evaluation.active_summary import ratio, recorded_scenarios, summarize

CELLS = {"planar3": ("full", 0.95), "jaco7": ("diagonal", 0.90)}
DESIGNS = ("random", "d_optimal", "information_gain")
RATIO_NAMES = {"d_optimal": "d_optimal", "information_gain": "active"}


def _pool(robot: robots.Robot, size: int, seed: int, folder: Path) -> Pool:
    path = folder / f"{robot.name}_contraction_{size}_seed{seed}.csv"
    if path.exists():
        return Pool(robot, pd.read_csv(path), seed=seed)
    pool = draw_pool(robot, size, 0, seed=seed, progress=True)
    folder.mkdir(parents=True, exist_ok=True)
    pool.questions.to_csv(path, index=False)
    return pool


def _cell(args, name: str, pool: Pool, shape: StudyShape) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per design, the answers each study needed (NaN: not reached), the cells' scenarios concatenated: to the
    first crossing of the target, and to the crossing after which the fit stays at it."""
    family, target = CELLS[name]
    target = args.target or target
    metadata = load_dataset(Path("datasets") / f"{name}_sim").metadata
    planted = torch.tensor(
        metadata["ground_truth"]["populations"]["naturalness"]["contraction"]["metric"], dtype=torch.float64
    )
    budget = shape.participants * shape.questions
    needed, sustained = {}, {}
    for scenario in recorded_scenarios(metadata, "naturalness", "contraction"):
        if scenario.name not in args.scenarios.split(","):
            continue
        for design in args.designs:
            traces = []
            for seed in range(args.seed, args.seed + args.studies):
                traces.append(run_study(pool, planted, scenario, design, shape, family, seed=seed))
                curve = " ".join(f"{a:.3f}" for a in traces[-1].alignment)
                print(f"{name} {scenario.name} {design} study {seed} alignment by checkpoint: {curve}", flush=True)
            reached = np.array([answers_to_target(t, target) for t in traces])
            needed[scenario.name, design] = reached
            sustained[scenario.name, design] = np.array([answers_to_sustained_target(t, target) for t in traces])
            s = summarize(reached, np.array([t.alignment[-1] for t in traces]), budget)
            timing = ""
            if design == "information_gain":
                ms = 1e3 * np.concatenate([t.selection_seconds for t in traces])
                timing = f"  per question median {np.median(ms):.1f} ms p95 {np.percentile(ms, 95):.1f} ms max {ms.max():.1f} ms"
                cpu = 1e3 * np.concatenate([t.selection_cpu_seconds for t in traces])
                timing += f" (CPU median {np.median(cpu):.1f} ms p95 {np.percentile(cpu, 95):.1f} ms)"
                refits = np.concatenate([t.refit_seconds for t in traces])
                if len(refits):
                    timing += f"; mixture refit median {np.median(refits):.2f} s max {refits.max():.2f} s"
            print(
                f"{name} {family} {scenario.name:8s} {design:16s} answers to {target}: {s['answers_mean']:.0f} "
                f"[{s['answers_low']:.0f}, {s['answers_high']:.0f}] ({s['censored']}/{args.studies} not reached "
                f"by {budget}); alignment at {budget}: {s['alignment_mean']:.4f} "
                f"[{s['alignment_low']:.4f}, {s['alignment_high']:.4f}]{timing}; per study {reached.tolist()}; "
                f"sustained from {sustained[scenario.name, design].tolist()}",
                flush=True,
            )
    scenarios = list(dict.fromkeys(k[0] for k in needed))
    return tuple(
        {design: np.concatenate([found[s, design] for s in scenarios]) for design in args.designs}
        for found in (needed, sustained)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="planar3,jaco7")
    parser.add_argument("--studies", type=int, default=20)
    parser.add_argument("--participants", type=int, default=23)
    parser.add_argument("--questions", type=int, default=36, help="questions per participant (the budget's 36)")
    parser.add_argument("--pool", type=int, default=2000, help="contraction candidates in the pool")
    parser.add_argument("--every", type=int, default=1, help="rounds between the fits scored")
    parser.add_argument("--samples", type=int, default=128, help="posterior samples per information gain")
    parser.add_argument("--restarts", type=int, default=1, help="mixture restarts per fit")
    parser.add_argument("--seed", type=int, default=0, help="study s's seed: --seed + s")
    parser.add_argument("--pool-seed", type=int, help="the pool's generator seed (default: --seed)")
    parser.add_argument("--target", type=float, help="the alignment target for every robot (default: the cell's)")
    parser.add_argument("--scenarios", default="recorded,control", help="which of recorded,control to simulate")
    parser.add_argument("--designs", default=",".join(DESIGNS), help="which designs (ratios: with random among them)")
    parser.add_argument("--stage", type=int, default=1, help="d_optimal's rounds per estimate (--questions: static)")
    parser.add_argument(
        "--single-estimate", action="store_true", help="sequential design's estimate one metric even where mixed"
    )
    parser.add_argument(
        "--component-gain", action="store_true", help="mixture estimate's gain I(Y; M, z): the component included"
    )
    parser.add_argument("--pool-dir", type=Path, default=Path("outputs/pools"))
    args = parser.parse_args()
    requested = set(args.designs.split(","))
    if requested - set(DESIGNS):
        parser.error(f"--designs {sorted(requested - set(DESIGNS))}; expected names among {list(DESIGNS)}")
    args.designs = [d for d in DESIGNS if d in requested]
    print(f"torch threads {torch.get_num_threads()}; {vars(args)}", flush=True)
    shape = StudyShape(
        args.participants,
        args.questions,
        args.every,
        args.restarts,
        DesignOptions(samples=args.samples),
        args.stage,
        not args.single_estimate,
        args.component_gain,
    )
    pool_seed = args.seed if args.pool_seed is None else args.pool_seed
    cells = [
        _cell(args, name, _pool(robots.load(name), args.pool, pool_seed, args.pool_dir), shape)
        for name in args.robots.split(",")
    ]
    budget = shape.participants * shape.questions
    compared = args.designs[1:] if "random" in args.designs else []
    for which, label in ((1, " (sustained: the fit at the target from there on)"), (0, "")):
        pooled = {design: np.concatenate([cell[which][design] for cell in cells]) for design in args.designs}
        for design in compared:
            value, low, high = ratio(pooled["random"], pooled[design], budget)
            print(f"{RATIO_NAMES[design]} vs random answers to alignment{label}: {value:.2f}x [{low:.2f}, {high:.2f}]")


if __name__ == "__main__":
    main()
