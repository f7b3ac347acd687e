"""Build a simulated preference dataset folder, deterministically from a seed.

Questions come from the paper's generator (`metriclearn.queries.generate`), answers from
Boltzmann-rational simulated participants (`metriclearn.simulate`) whose population metrics
follow the paper's findings (`metriclearn.ground_truth`). The folder gets questions.csv,
responses.csv, metadata.yaml (with the command, seeds and the full ground truth) and a README.

    python scripts/make_dataset.py --robot planar3 --out datasets/planar3_sim --seed 0
    python scripts/make_dataset.py --robot jaco7 --out datasets/jaco7_sim --seed 0
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import shlex
import sys
from pathlib import Path

import torch

from metriclearn import ground_truth, robots
from metriclearn.choice_model import choice_probabilities, kl_divergence
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset, write_dataset
from metriclearn.queries import QUERY_SETTINGS, generate
from metriclearn.simulate import ParticipantVariation, metric_from, simulate_responses

#: Per-robot defaults: the paper's participant counts; jaco7's metrics stay diagonal, as in the paper.
DEFAULTS = {
    "planar3": {"participants": 23, "cost_log_sd": 0.25, "correlation_df": 50},
    "jaco7": {"participants": 20, "cost_log_sd": 0.25, "correlation_df": None},
}
#: The paper's tables (Euclidean and learned KL, summed over 18 questions), for the README.
PAPER_KL = {
    "planar3": {"contraction": ((6.77, 13.22), (1.59, 2.52)), "expansion": ((2.32, 3.84), (1.66, 1.97))},
    "jaco7": {"contraction": ((4.73, 5.61), (2.65, 3.55)), "expansion": ((11.26, 12.06), (2.22, 3.22))},
}


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True, choices=sorted(DEFAULTS))
    parser.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    parser.add_argument("--seed", type=int, default=0, help="questions use seed, answers seed + 1")
    parser.add_argument("--contraction", type=int, default=18, help="number of contraction questions")
    parser.add_argument("--expansion", type=int, default=18, help="number of expansion questions")
    parser.add_argument("--m", type=int, default=4, help="choices per question")
    parser.add_argument("--participants", type=int, help="default: 23 (planar3), 20 (jaco7)")
    parser.add_argument("--beta", type=float, default=1.0, help="rationality; 1 matches the paper's model")
    parser.add_argument("--lapse", type=float, default=0.05, help="probability of a uniformly random answer")
    parser.add_argument("--cost-log-sd", type=float, help="per-participant sd of log joint costs")
    parser.add_argument("--correlation-df", type=int, help="Wishart dof of per-participant correlations")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    for key, value in DEFAULTS[args.robot].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    return args


def kl_table(
    data: PreferenceData, robot: robots.Robot, beta: float, lapse: float
) -> dict[tuple[str, str], tuple[float, float]]:
    """Per (criterion, task): sum over questions of KL(answer frequencies || model), for the
    Euclidean metric in the paper's model (I/sqrt(d), beta = 1, no lapse) and for the
    population metric with the simulation's beta and lapse."""
    truth = ground_truth.populations(data.robot)
    euclidean = torch.eye(data.dof, dtype=torch.float64) / data.dof**0.5
    table = {}
    for criterion in data.criteria:
        for task in TASKS:
            batch = PreferenceDataset(data, criterion, task).batch()

            def kl(metric: torch.Tensor, beta: float, lapse: float) -> float:
                p = choice_probabilities(metric, batch["start"], batch["choices"], robot.continuous, beta, lapse)
                return kl_divergence(batch["probs"], p.log()).sum().item()

            table[criterion, task] = (kl(euclidean, 1.0, 0.0), kl(metric_from(*truth[criterion][task]), beta, lapse))
    return table


def readme(args: argparse.Namespace, command: str, data: PreferenceData, table: dict) -> str:
    rows = "\n".join(
        f"| {c} | {t} | {e:.2f} | {g:.2f} |" for (c, t), (e, g) in table.items()
    )
    paper = "\n".join(
        f"| {t} | {e[0]}-{e[1]} | {g[0]}-{g[1]} |" for t, (e, g) in PAPER_KL[args.robot].items()
    )
    n_people = data.responses["participant_id"].nunique()
    gap = {t: sum(e - g for (_, task), (e, g) in table.items() if task == t) / len(data.criteria) for t in TASKS}
    paper_gap = {t: sum(e) / 2 - sum(g) / 2 for t, (e, g) in PAPER_KL[args.robot].items()}
    larger, smaller = sorted(TASKS, key=lambda t: -gap[t])
    paper_larger = max(TASKS, key=lambda t: paper_gap[t])
    return f"""# {args.out.name}: simulated preference data for {args.robot}

**The answers in this folder are simulated, not the paper's human data.** {n_people} simulated
participants answered {len(data.questions)} questions ({args.contraction} contraction,
{args.expansion} expansion; m = {data.m} choices) for the criteria {", ".join(data.criteria)}.
Each is a Boltzmann-rational chooser (beta = {args.beta}, lapse = {args.lapse}) with their own
metric around a population metric that follows the paper's findings (`metriclearn.ground_truth`);
the exact population metrics, the per-participant variation and the seeds are in `metadata.yaml`
under `ground_truth`. The questions come from the paper's generator (`metriclearn.queries`).
The format is described in `datasets/README.md`.

Regenerate (deterministic; the files come out identical apart from `created.date`):

    {command}

## Fit of the Euclidean metric and of the ground truth

KL(answer frequencies || model), summed over a task's questions. "Euclidean" is the paper's
model with M = I / sqrt(d), beta = 1; "truth" is the population metric with the simulation's
beta and lapse (the participants' own metrics vary around it, and the answer frequencies of
{n_people} people are noisy, so it is not 0).

| criterion | task | Euclidean | truth |
|---|---|---|---|
{rows}

For comparison, the paper's tables (human data; ranges over the 4 criteria):

| task | Euclidean | learned |
|---|---|---|
{paper}

The Euclidean metric's excess KL over the truth, averaged over the criteria, is
{gap[larger]:.2f} for {larger} and {gap[smaller]:.2f} for {smaller} questions; in the paper the
Euclidean metric's excess over the learned metric was larger for {paper_larger} questions. The
questions and the participants here are simulated, so the absolute numbers need not match.
"""


def main(argv: list[str] | None = None) -> PreferenceData:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    command = shlex.join(["python", "scripts/make_dataset.py", *argv])
    robot = robots.load(args.robot)
    questions = generate(robot, args.contraction, args.expansion, m=args.m, seed=args.seed)
    variation = ParticipantVariation(args.cost_log_sd, args.correlation_df)
    populations = ground_truth.populations(args.robot)
    simulation = simulate_responses(
        robot, questions, populations, args.participants, args.beta, args.lapse, variation, seed=args.seed + 1
    )
    metadata = {
        "robot": robot.name,
        "dof": robot.dof,
        "m": args.m,
        "criteria": list(ground_truth.CRITERIA),
        "joint_names": list(robot.joint_names),
        "created": {"command": command, "seed": args.seed, "date": datetime.date.today().isoformat()},
        "simulated": True,
        "questions": {
            "generator": "metriclearn.queries.generate",
            "seed": args.seed,
            "n_contraction": args.contraction,
            "n_expansion": args.expansion,
            "settings": {
                k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(QUERY_SETTINGS[robot.name]).items()
            },
        },
        "ground_truth": {
            "simulator": "metriclearn.simulate.simulate_responses",
            "seed": args.seed + 1,
            "participants": args.participants,
            "beta": args.beta,
            "lapse": args.lapse,
            "normalisation": "every metric scaled to unit Frobenius norm",
            "variation": {"cost_log_sd": args.cost_log_sd, "correlation_df": args.correlation_df},
            "cost_levels": {"neutral": 1.0, "expensive": ground_truth.EXPENSIVE, "cheap": ground_truth.CHEAP,
                            "very_cheap": ground_truth.VERY_CHEAP},
            "eigenvalue_floor": ground_truth.EIGENVALUE_FLOOR,
            "populations": ground_truth.describe(robot.name),
        },
    }
    data = write_dataset(args.out, questions, simulation.responses, metadata, overwrite=args.overwrite)
    table = kl_table(data, robot, args.beta, args.lapse)
    (args.out / "README.md").write_text(readme(args, command, data, table))
    for (criterion, task), (euclid, truth) in table.items():
        print(f"{criterion:15s} {task:12s} KL Euclidean {euclid:7.2f}  truth {truth:6.2f}")
    print(f"wrote {args.out}")
    return data


if __name__ == "__main__":
    main()
