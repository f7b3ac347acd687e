"""Benchmark `fit_mixture`: the time of a K = 2 [full, euclidean] fit of each (criterion, task) cell of a dataset.

    python scripts/bench_mixture.py [--dataset datasets/planar3_sim] [--restarts 4] [--seed 0] [--threads 1]

Each cell's fit is `metriclearn.learning.fit_mixture(PreferenceDataset(data, criterion, task),
["full", "euclidean"], seed, restarts)`, timed from the dataset selection to the result. Printed
per cell: the seconds, the weights (full, euclidean), the Euclidean component's beta, EM's
iterations and convergence, the log-likelihood per answer and every restart's log-likelihood;
last, the slowest cell's seconds.
"""

from __future__ import annotations

import argparse
import time

import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.data.format import TASKS
from metriclearn.learning import fit_mixture


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="datasets/planar3_sim")
    parser.add_argument("--restarts", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = load_dataset(args.dataset)
    print(f"{args.dataset}: [full, euclidean], {args.restarts} restarts, seed {args.seed}, {args.threads} thread(s)")
    slowest = 0.0
    for task in TASKS:
        for criterion in data.criteria:
            began = time.perf_counter()
            fit = fit_mixture(
                PreferenceDataset(data, criterion, task), ["full", "euclidean"], seed=args.seed, restarts=args.restarts
            )
            seconds = time.perf_counter() - began
            slowest = max(slowest, seconds)
            restarts = ", ".join(f"{value:.4f}" for value in fit.restart_log_likelihoods)
            print(
                f"{criterion:>14} {task:<11} {seconds:6.2f} s  weights {fit.weights[0]:.3f} {fit.weights[1]:.3f}  "
                f"euclidean beta {fit.components[1].beta:.3f}  iterations {fit.iterations:3d}  "
                f"converged {fit.converged}  LL/answer {fit.log_likelihood_per_answer:.4f}  restarts [{restarts}]"
            )
    print(f"slowest cell: {slowest:.2f} s")


if __name__ == "__main__":
    main()
