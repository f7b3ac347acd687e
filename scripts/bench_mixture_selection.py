"""Benchmark the mixture's evaluation: held-out likelihood on the shipped cells, selection on homogeneous studies,
the bootstrap's time.

    python scripts/bench_mixture_selection.py cells [--dataset datasets/planar3_sim] [--folds 5] [--restarts 4]
    python scripts/bench_mixture_selection.py homogeneous [--studies 40] [--participants 23] [--models paper,free,mixture_2,full+euclidean]
    python scripts/bench_mixture_selection.py bootstrap [--replicates 1000] [--criterion naturalness] [--task contraction]

- ``cells``: every (criterion, task) of the dataset, leave-participants-out
  (`metriclearn.evaluation.participant_cv.participant_cross_validate`, seed 0): the held-out
  log-likelihood per answer of the free-scale single model and of [full, euclidean], beside the
  cell's recorded Euclidean share (``ground_truth.euclidean_minded``).
- ``homogeneous``: `--studies` simulated studies of `--participants` new participants answering
  the cell's questions with the dataset's recorded simulation (beta, lapse, variation) but a
  Euclidean-minded share of 0 (study s seeded by s); each study's chosen model by held-out
  likelihood (`ParticipantCrossValidation.chosen`, the one-standard-error rule) and the best, and the share of studies where it is a single model (K = 1: paper or free).
- ``bootstrap``: the time of `--replicates` mixture bootstrap replicates of one cell
  (`metriclearn.evaluation.mixture_bootstrap.MixtureBootstrap`, [full, euclidean], seed 0),
  the full fit excluded.

Every part runs on `--threads` torch threads (default 1).
"""

from __future__ import annotations

import argparse
import time

import torch

from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.data.format import TASKS
from metriclearn.data.simulated_groups import euclidean_minded
from metriclearn.evaluation.mixture_bootstrap import MixtureBootstrap
from metriclearn.evaluation.participant_cv import candidates, participant_cross_validate
from metriclearn.evaluation.recovery import recorded_simulation
from metriclearn.learning.mixture import MixtureData, fit_mixture, parse_components
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.simulation.simulate import ParticipantVariation, participant_metrics


def _models(names: str) -> list:
    offered = {c.name: c for c in candidates("full")}
    return [offered[name] for name in names.split(",")]


def cells(args: argparse.Namespace) -> None:
    data = load_dataset(args.dataset)
    models = _models("free,full+euclidean")
    print(f"{args.dataset}: {args.folds} participant folds, {args.restarts} restarts, seed 0")
    print("| cell | recorded Euclidean share | free | [full, euclidean] | mixture better |")
    for task in TASKS:
        for criterion in data.criteria:
            selection = PreferenceDataset(data, criterion, task)
            participants = MixtureData.of(selection)
            minded = euclidean_minded(data, criterion, task)
            share = len(minded) / len(participants.participant_ids)
            began = time.perf_counter()
            result = participant_cross_validate(participants, models, "full", args.folds, 0, args.restarts)
            free, mixture = result.per_answer("free"), result.per_answer("full+euclidean")
            print(
                f"| {criterion} {task} | {share:.2f} | {free:.4f} | {mixture:.4f} | {'yes' if mixture > free else 'no'} |"
                f"  ({time.perf_counter() - began:.0f} s)"
            )


def _homogeneous_study(data, criterion: str, task: str, participants: int, seed: int) -> MixtureData:
    """A study of new participants answering the cell's questions with the recorded simulation, no Euclidean share."""
    selection = PreferenceDataset(data, criterion, task)
    batch = selection.batch()
    population = data.metadata["ground_truth"]["populations"][criterion][task]
    settings = recorded_simulation(data.metadata, criterion, task, euclidean_share=0.0)
    variation = ParticipantVariation(settings["cost_log_sd"], settings["correlation_df"], 0.0)
    continuous = MixtureData.of(selection).continuous
    generator = torch.Generator().manual_seed(seed)
    costs = torch.tensor(population["costs"], dtype=torch.float64)
    correlations = torch.tensor(population["correlations"], dtype=torch.float64)
    metrics = participant_metrics(costs, correlations, variation, participants, generator)
    start, choices = batch["start"], batch["choices"]
    probs = choice_probabilities(metrics[:, None], start, choices, continuous, settings["beta"], settings["lapse"])
    m = choices.shape[-2]
    picks = torch.multinomial(probs.reshape(-1, m), 1, generator=generator).reshape(participants, -1)
    counts = torch.nn.functional.one_hot(picks, m).to(torch.float64)
    ids = tuple(f"s{p:03d}" for p in range(participants))
    return MixtureData(start, choices, counts, torch.ones(participants, dtype=torch.float64), ids, continuous)


def homogeneous(args: argparse.Namespace) -> None:
    data = load_dataset(args.dataset)
    models = _models(args.models)
    single = 0
    print(f"{args.studies} studies of {args.participants} participants, share 0, {args.criterion} {args.task}")
    for study in range(args.studies):
        participants = _homogeneous_study(data, args.criterion, args.task, args.participants, study)
        began = time.perf_counter()
        result = participant_cross_validate(participants, models, "full", args.folds, 0, args.restarts)
        single += result.chosen in ("paper", "free")
        scores = "  ".join(f"{c.name} {result.per_answer(c.name):.4f}" for c in models)
        print(
            f"study {study:2d}: chosen {result.chosen:>15} (best {result.best})  {scores}  ({time.perf_counter() - began:.0f} s)"
        )
    print(f"K = 1 chosen in {single} of {args.studies} studies ({single / args.studies:.0%})")


def bootstrap(args: argparse.Namespace) -> None:
    selection = PreferenceDataset(load_dataset(args.dataset), args.criterion, args.task)
    participants = MixtureData.of(selection)
    fit = fit_mixture(participants, ["full", "euclidean"], seed=0)
    specs = parse_components(["full", "euclidean"], participants.dof)
    replicates = MixtureBootstrap(participants, specs, fit, [f"q{i}" for i in range(participants.dof)])
    began = time.perf_counter()
    rows = replicates.rows(list(range(args.replicates)), 0)
    seconds = time.perf_counter() - began
    print(
        f"{args.replicates} replicates of {args.criterion} {args.task}: {seconds:.1f} s "
        f"({seconds / args.replicates * 1000:.0f} ms each), converged {rows['converged'].mean():.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=["cells", "homogeneous", "bootstrap"])
    parser.add_argument("--dataset", default="datasets/planar3_sim")
    parser.add_argument("--criterion", default="naturalness")
    parser.add_argument("--task", default="contraction")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--restarts", type=int, default=4)
    parser.add_argument("--studies", type=int, default=40)
    parser.add_argument("--participants", type=int, default=23)
    parser.add_argument("--models", default="paper,free,mixture_2,full+euclidean")
    parser.add_argument("--replicates", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    {"cells": cells, "homogeneous": homogeneous, "bootstrap": bootstrap}[args.part](args)


if __name__ == "__main__":
    main()
