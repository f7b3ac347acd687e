"""Benchmark `fit_mixture`: the time of a K = 2 [full, euclidean] fit of each (criterion, task) cell of a dataset.

    python scripts/bench_mixture.py [--dataset datasets/planar3_sim] [--restarts 4] [--seed 0] [--threads 1]
                                    [--targets] [--lapse]

Each cell's fit is `metriclearn.learning.fit_mixture(PreferenceDataset(data, criterion, task),
["full", "euclidean"], seed, restarts, lapse)`, timed from the dataset selection to the result. Printed
per cell: the seconds, the weights (full, euclidean), the components' betas, EM's
iterations and convergence, the log-likelihood per answer and every restart's log-likelihood
(with --lapse, each component answering with a lapse of its own: also the lapses); last, the
slowest cell's seconds.

--targets (a simulated dataset that records its groups): then a second table, per cell the
comparison with the oracle (`metriclearn.evaluation.group_recovery.compare_groups` of the same
fits): the share of participants classified as recorded by the oracle classifier and by the
mixture, the recorded, set and estimated Euclidean shares, the alignments of the oracle fit, the
mixture's free component and the single model, and whether each target holds; then the fit's
log-likelihood beside that of its EM started from the recorded groups
(`metriclearn.evaluation.group_recovery.recorded_start`) and the share that start classifies as
recorded; last, how many cells meet each target.
"""

from __future__ import annotations

import argparse
import time

import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.data.format import TASKS
from metriclearn.evaluation.group_recovery import GroupRecovery, RecordedGroups, compare_groups
from metriclearn.learning import MixtureData, fit_mixture


def _yes(holds: bool) -> str:
    return "yes" if holds else "NO"


def print_targets(rows: list[tuple[str, str, GroupRecovery]]) -> None:
    """The per-cell comparison with the oracle, and how many cells meet each target."""
    print(
        "cell | correct oracle, mixture, holds | share recorded, set, estimated, holds | "
        "alignment oracle, mixture, single, holds | LL fit, recorded start, its correct"
    )
    for criterion, task, r in rows:
        print(
            f"{criterion:>14} {task:<11} | {r.oracle_correct:.3f} {r.mixture_correct:.3f} {_yes(r.classification_holds):>3} | "
            f"{r.recorded_share:.3f} {r.share_setting:.2f} {r.estimated_share:.3f} {_yes(r.share_holds):>3} | "
            f"{r.oracle_alignment:.4f} {r.mixture_alignment:.4f} {r.single_alignment:.4f} {_yes(r.alignment_holds):>3} | "
            f"{r.log_likelihood:.4f} {r.recorded_start_log_likelihood:.4f} {r.recorded_start_correct:.3f}"
        )
    for name in ("classification_holds", "share_holds", "alignment_holds"):
        print(f"{name}: {sum(getattr(r, name) for _, _, r in rows)} of {len(rows)} cells")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="datasets/planar3_sim")
    parser.add_argument("--restarts", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--targets", action="store_true", help="compare each fit with the oracle (simulated data)")
    parser.add_argument("--lapse", action="store_true", help="each component with a lapse of its own (fit_mixture)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = load_dataset(args.dataset)
    lapses = ", lapses" if args.lapse else ""
    print(
        f"{args.dataset}: [full, euclidean]{lapses}, {args.restarts} restarts, seed {args.seed}, {args.threads} thread(s)"
    )
    slowest, targets = 0.0, []
    for task in TASKS:
        for criterion in data.criteria:
            began = time.perf_counter()
            dataset = PreferenceDataset(data, criterion, task)
            fit = fit_mixture(dataset, ["full", "euclidean"], seed=args.seed, restarts=args.restarts, lapse=args.lapse)
            seconds = time.perf_counter() - began
            if args.targets:
                truth = RecordedGroups.of(data, criterion, task, fit.participant_ids)
                targets.append((criterion, task, compare_groups(MixtureData.of(dataset), truth, fit)))
            slowest = max(slowest, seconds)
            restarts = ", ".join(f"{value:.4f}" for value in fit.restart_log_likelihoods)
            lapsed = f"  lapses {fit.components[0].lapse:.4f} {fit.components[1].lapse:.4f}" if args.lapse else ""
            print(
                f"{criterion:>14} {task:<11} {seconds:6.2f} s  weights {fit.weights[0]:.3f} {fit.weights[1]:.3f}  "
                f"betas {fit.components[0].beta:.3f} {fit.components[1].beta:.3f}{lapsed}  iterations {fit.iterations:3d}  "
                f"converged {fit.converged}  LL/answer {fit.log_likelihood_per_answer:.4f}  restarts [{restarts}]"
            )
    print(f"slowest cell: {slowest:.2f} s")
    if args.targets:
        print_targets(targets)


if __name__ == "__main__":
    main()
