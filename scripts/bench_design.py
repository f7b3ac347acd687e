"""Selection time per question from a pool of the generator's candidates, on this machine's threads.

For each criterion, `choose(pool, criterion, 1)` (the pool's filter check, the scores of every
candidate at the prior, the best one) is timed --repeats times: median and p95 in ms. The pool
is drawn by the paper's generator (half of each task, --seed), or read from --pool, a
questions.csv a previous run wrote with --save-pool (drawing 2,000 planar3 candidates takes minutes).
With --sequential N it times instead N steps of the sequential design (`SequentialDesign`: the
estimate updated from every answer so far, then the next question of the task in turn; each
answer drawn from the Euclidean metric's choice probabilities): median and p95 of the update, of
the choice (what a served survey's request does: it scores with the estimate its worker thread
last published) and of both together, per question.

    OMP_NUM_THREADS=1 python scripts/bench_design.py --robot planar3 --size 2000 --save-pool /tmp/pool.csv
    OMP_NUM_THREADS=1 python scripts/bench_design.py --robot planar3 --pool /tmp/pool.csv --sequential 100
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.design import Pool, choose, draw_pool
from metriclearn.design.sequential import SequentialDesign
from metriclearn.model.choice_model import choice_probabilities

CRITERIA = ("random", "d_optimal", "information_gain")


def _sequential_times(pool: Pool, family: str, steps: int) -> np.ndarray:
    """Seconds per step of the sequential design, (steps, 2): the update from the answers so far, the choice."""
    design = SequentialDesign(pool, family)
    generator = torch.Generator().manual_seed(0)
    tasks, times = list(dict.fromkeys(pool.tasks)), []
    euclidean = torch.eye(pool.robot.dof, dtype=torch.float64) / pool.robot.dof**0.5
    for step in range(steps):
        begin = time.perf_counter()
        design.update()
        updated = time.perf_counter()
        row = design.next_question(tasks[step % len(tasks)], generator)
        times.append((updated - begin, time.perf_counter() - updated))
        probs = choice_probabilities(euclidean, design.start[row], design.choices[row], design.continuous)
        design.add(row, int(torch.multinomial(probs, 1, generator=generator)))
    return np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="planar3", choices=["planar3", "jaco7"])
    parser.add_argument("--size", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--prior", default="full", help="a metric family prior")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--pool", type=Path, help="read the pool from this questions.csv instead of drawing it")
    parser.add_argument("--save-pool", type=Path, help="write the drawn pool here")
    parser.add_argument("--sequential", type=int, help="time this many sequential information_gain steps instead")
    args = parser.parse_args()
    robot = robots.load(args.robot)
    if args.pool:
        pool = Pool(robot, pd.read_csv(args.pool), seed=args.seed)
    else:
        half = args.size // 2
        pool = draw_pool(robot, args.size - half, half, seed=args.seed, progress=True)
        if args.save_pool:
            pool.questions.to_csv(args.save_pool, index=False)
    print(f"{args.robot}: pool of {len(pool)}, prior {args.prior!r}, torch threads {torch.get_num_threads()}")
    if args.sequential:
        ms = 1e3 * _sequential_times(pool, args.prior, args.sequential)
        for label, column in (("update", ms[:, 0]), ("choice", ms[:, 1]), ("update + choice", ms.sum(1))):
            print(f"sequential {label:15s} median {np.median(column):8.1f} ms  p95 {np.percentile(column, 95):8.1f} ms")
        return
    for criterion in CRITERIA:
        times = []
        for repeat in range(args.repeats):
            begin = time.perf_counter()
            choose(pool, criterion, 1, prior=args.prior, seed=repeat)
            times.append(time.perf_counter() - begin)
        ms = 1e3 * np.array(times)
        print(f"{criterion:17s} median {np.median(ms):8.1f} ms  p95 {np.percentile(ms, 95):8.1f} ms")


if __name__ == "__main__":
    main()
