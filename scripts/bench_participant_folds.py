"""Where the time of participant folds goes: every EM run of one mixture candidate, fold by fold, restart by restart.

    python scripts/bench_participant_folds.py [--dataset datasets/planar3_sim] [--criterion naturalness]
        [--task contraction] [--components 4] [--folds 5] [--restarts 4] [--seed 0] [--threads 1]

The runs are those `metriclearn.evaluation.participant_cv.participant_cross_validate` makes for
the candidate of `--components` free components of the family full (`fit_mixture` on each fold's
training participants, then on everyone): the same folds, starts and seeded restarts
(`pooled_starts`, `restart_parameters`). Printed per run: the seconds, the EM iterations, the
final log-likelihood, whether it converged and the smallest weight; last, the total seconds and
EM iterations, and those of the runs that stopped at the iteration limit.
"""

from __future__ import annotations

import argparse
import time

import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.evaluation.heldout import fold_masks
from metriclearn.evaluation.participant_cv import subset
from metriclearn.learning.mixture import MixtureData, MixtureOptions, parse_components
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization, free_groups
from metriclearn.learning.mixture.mixture_fit import pooled_starts, restart_parameters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="datasets/planar3_sim")
    parser.add_argument("--criterion", default="naturalness")
    parser.add_argument("--task", default="contraction")
    for name, default in (("components", 4), ("folds", 5), ("restarts", 4), ("seed", 0), ("threads", 1)):
        parser.add_argument(f"--{name}", type=int, default=default)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = MixtureData.of(PreferenceDataset(load_dataset(args.dataset), args.criterion, args.task))
    specs = parse_components(args.components, data.dof)
    groups, options = free_groups(specs), MixtureOptions(seed=args.seed)
    masks = fold_masks(len(data.participant_ids), args.folds, args.seed)
    totals = {"all": [0.0, 0], "at the limit": [0.0, 0]}
    for fold, training in enumerate([*(subset(data, ~mask) for mask in masks), data]):
        starts, generator = pooled_starts(training, groups), torch.Generator().manual_seed(args.seed)
        for restart in range(args.restarts):
            began = time.perf_counter()
            em = ExpectationMaximization(
                training, specs, restart_parameters(starts, groups, restart, generator, options.spread)
            )
            em.run(options.max_iter, options.tolerance)
            seconds = time.perf_counter() - began
            for key in ("all", "at the limit") if em.iterations == options.max_iter else ("all",):
                totals[key][0] += seconds
                totals[key][1] += em.iterations
            print(
                f"fit {fold} ({'everyone' if fold == args.folds else f'fold {fold} held out'}) restart {restart}: "
                f"{seconds:6.2f} s, {em.iterations:3d} EM iterations, LL {em.trace[-1]:.4f}, "
                f"converged {em.converged}, smallest weight {float(em.log_weights.exp().min()):.3f}",
                flush=True,
            )
    for key, (seconds, iterations) in totals.items():
        print(f"{key}: {seconds:.1f} s, {iterations} EM iterations")


if __name__ == "__main__":
    main()
