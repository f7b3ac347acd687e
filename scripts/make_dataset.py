"""Build a simulated preference dataset folder, deterministically from a seed.

Questions come from the paper's generator (`metriclearn.questions.generator.generate`), answers from
Boltzmann-rational simulated participants (`metriclearn.simulation.simulate`) whose population metrics
follow the paper's findings (`metriclearn.simulation.ground_truth`). The folder gets questions.csv,
responses.csv, metadata.yaml (with the command, seeds and the full ground truth) and a README
with the KL table of the paper's model on the data, next to the paper's Tables I/II.

With --calibrate, beta and the share of Euclidean-minded participants are chosen per
(criterion, task) so that the expected Euclidean and learned KL match the paper's tables
(`metriclearn.simulation.calibration`), and the answers' seed is the first of seed + 1, seed + 2, ... whose
study lies within --tolerance of every cell (how many were tried is recorded). The shipped
datasets:

    python scripts/make_dataset.py --robot planar3 --out datasets/planar3_sim --seed 0 --calibrate
    python scripts/make_dataset.py --robot jaco7 --out datasets/jaco7_sim --seed 0 --calibrate

`--scene bookshelf` generates questions whose starts, targets and choices are clear of the
paper's bookshelf (`metriclearn.geometry.scene`) and stores the scene in metadata.yaml.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import shlex
import sys
from pathlib import Path

import torch
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset, write_dataset
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import choice_probabilities, kl_divergence
from metriclearn.questions.generator import QUERY_SETTINGS, generate
from metriclearn.simulation import ground_truth
from metriclearn.simulation.calibration import BETAS, PRIOR_WEIGHT, SHARES, calibrate, euclidean_kl, within
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL
from metriclearn.simulation.simulate import (
    ParticipantVariation,
    check_settings,
    metric_from,
    per_cell,
    simulate_responses,
)

#: Per-robot defaults: the paper's participant counts; jaco7's metrics stay diagonal, as in the paper.
DEFAULTS = {
    "planar3": {"participants": 23, "cost_log_sd": 0.25, "correlation_df": 50},
    "jaco7": {"participants": 20, "cost_log_sd": 0.25, "correlation_df": None},
}
#: Robot conventions the README states.
CONVENTIONS = {
    "planar3": "the default `planar3` (no `robot_options`): the shoulder is continuous (a full turn), the elbow "
    "and wrist limited, pi meaning straight; differences of the continuous shoulder are wrapped to "
    "(-pi, pi] in every distance. The paper's arm appears to have a limited shoulder; "
    "`robot_options: {shoulder_limits: [lower, upper]}` builds that variant (docs/robots.md).",
    "jaco7": "the default `jaco7` (Kinova Jaco2, table-mounted): joints 1, 3, 5 and 7 are continuous and their "
    "differences wrapped to (-pi, pi] in every distance; joints 2, 4 and 6 are limited.",
}


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True, choices=sorted(DEFAULTS))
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
    args = parser.parse_args(argv)
    for key, value in DEFAULTS[args.robot].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    return args


def kl_table(
    data: PreferenceData, robot: robots.Robot, beta, lapse: float, variation
) -> dict[tuple[str, str], tuple[float, float, float]]:
    """Per (criterion, task), KL(answer frequencies || model) summed over the questions: the paper's
    Euclidean model (I/sqrt(d), beta = 1, no lapse), the learned metric of the paper's model
    (Frobenius-normalised, `PAPER_FAMILY`, fitted by `fit_batched`) and the truth: the population
    metric with the cell's beta and lapse, mixed with the Euclidean metric in the share of
    Euclidean-minded participants."""
    truth = ground_truth.populations(data.robot)
    euclidean = torch.eye(data.dof, dtype=torch.float64) / data.dof**0.5
    table = {}
    for task in TASKS:
        batches = {c: PreferenceDataset(data, c, task).batch() for c in data.criteria}
        first = next(iter(batches.values()))
        probs = torch.stack([b["probs"] for b in batches.values()])
        learned = fit_batched(
            PAPER_FAMILY[data.robot],
            data.dof,
            first["start"],
            first["choices"],
            probs,
            continuous=robot.continuous.tolist(),
        ).kl
        for k, (criterion, batch) in enumerate(batches.items()):
            b, share = (
                per_cell(beta, criterion, task, "beta"),
                per_cell(variation, criterion, task, "variation").euclidean_share,
            )

            def model(metric: torch.Tensor, batch: dict = batch, b: float = b) -> torch.Tensor:
                return choice_probabilities(metric, batch["start"], batch["choices"], robot.continuous, b, lapse)

            mixture = (1 - share) * model(metric_from(*truth[criterion][task])) + share * model(euclidean)
            table[criterion, task] = (
                euclidean_kl(batch["probs"], batch["start"], batch["choices"], robot.continuous).item(),
                learned[k].item(),
                kl_divergence(batch["probs"], mixture.log()).sum().item(),
            )
    return table


def _calibration_text(args: argparse.Namespace, metadata: dict, table: dict) -> str:
    calibration = metadata["ground_truth"].get("calibration")
    if calibration is None:
        return (
            "The simulation is not calibrated (no `--calibrate`): one beta for every cell, no Euclidean-minded "
            "participants."
        )
    cells = calibration["cells"]
    misses = {
        (c, t): max(
            abs(cells[c][t]["euclidean"] / cells[c][t]["target_euclidean"] - 1),
            abs(cells[c][t]["learned"] / cells[c][t]["target_learned"] - 1),
        )
        for (c, t) in table
    }
    worst = max(misses, key=misses.get)
    rows = "\n".join(
        f"| {c} | {t} | {cells[c][t]['beta']:g} | {cells[c][t]['euclidean_share']:g} | "
        f"{cells[c][t]['euclidean']:.2f} ± {cells[c][t]['euclidean_se']:.2f} | "
        f"{cells[c][t]['learned']:.2f} ± {cells[c][t]['learned_se']:.2f} |"
        for (c, t) in table
    )
    return f"""### Calibration

`--calibrate` (`metriclearn.simulation.calibration.calibrate`) chose, per criterion and task, how decisive the
participants are (beta) and the share of them who judge by the Euclidean metric I/sqrt(d) rather
than their own (`euclidean_share`): on these questions, for every point of the grid beta in
{list(calibration["grid"]["betas"])} x share in {list(calibration["grid"]["shares"])},
{calibration["studies"]} studies of {args.participants} participants were simulated (lapse
{args.lapse}, log-cost sd {args.cost_log_sd}, correlation dof {args.correlation_df}), the paper's
model fitted to each, and the point kept whose mean Euclidean and learned KL (E, L) minimise
(log E/E*)^2 + (log L/L*)^2 + {calibration["prior_weight"]} ((log beta)^2 + share^2) against the
paper's cell (E*, L*). The rest of the ground truth (joint costs, correlations, lapse, variation)
is the paper's findings as before; joint-limit aversion was not needed.

| criterion | task | beta | euclidean_share | expected Euclidean KL | expected learned KL |
|---|---|---:|---:|---:|---:|
{rows}

(± one standard error over the {calibration["studies"]} studies.) The remaining mismatch in
expectation is at most {misses[worst]:.0%} ({worst[0]} {worst[1]}): the grid's resolution, and
cells where no grid point matches both numbers at once. A single study of
{args.participants} people varies around these expectations, so the answers' seed is the first of
seed + 1, seed + 2, ... whose study lies within ±{calibration["tolerance"]:.0%} of every cell of the
paper's table: {calibration["answer_seeds_tried"]} seed(s) tried, seed {metadata["ground_truth"]["seed"]} kept."""


def readme(args: argparse.Namespace, command: str, data: PreferenceData, table: dict) -> str:
    paper = PAPER_KL[args.robot]
    rows = "\n".join(
        f"| {c} | {t} | {paper[c][t][0]:.2f} | {e:.2f} | {e / paper[c][t][0]:.2f} | {paper[c][t][1]:.2f} | {learned:.2f} | "
        f"{learned / paper[c][t][1]:.2f} | {g:.2f} |"
        for (c, t), (e, learned, g) in table.items()
    )
    ratios = [r for (c, t), (e, learned, _) in table.items() for r in (e / paper[c][t][0], learned / paper[c][t][1])]
    worst = max(abs(r - 1) for r in ratios)
    n_people = data.responses["participant_id"].nunique()
    repaired = [
        f"{c} {t}"
        for c, per_task in data.metadata["ground_truth"]["populations"].items()
        for t, entry in per_task.items()
        if entry["repaired"]
    ]
    repaired_text = (
        f"The paper's stated correlations are not positive definite for {', '.join(repaired)}; the "
        "nearest valid correlation matrix is used, and `metadata.yaml` records both (`stated_correlations`, "
        "`correlations`, `stated_min_eigenvalue`)."
        if repaired
        else "Every stated correlation matrix is positive definite and used as stated."
    )
    return f"""# {args.out.name}: simulated preference data for {args.robot}

**The answers in this folder are simulated, not the paper's human data.** {n_people} simulated
participants answered {len(data.questions)} questions ({args.contraction} contraction,
{args.expansion} expansion; m = {data.m} choices) for the criteria {", ".join(data.criteria)}.
Each is a Boltzmann-rational chooser (lapse = {args.lapse}) with their own metric around a
population metric that follows the paper's findings (`metriclearn.simulation.ground_truth`), or, in a share
of participants per cell, the Euclidean metric; the exact population metrics, beta, the
per-participant variation and the seeds are in `metadata.yaml` under `ground_truth`. The
questions come from the paper's generator (`metriclearn.questions.generator`). The format is described in
`datasets/README.md`.

Robot: {CONVENTIONS[args.robot]}

{repaired_text}

Regenerate (deterministic; the files come out identical apart from `created.date`):

    {command}

## The paper's model on these answers, next to the paper's table

KL(answer frequencies || model), summed over a task's questions. "Euclidean" is the paper's model
with M = I / sqrt(d), beta = 1; "learned" is the paper's learned model (Frobenius-normalised,
{PAPER_FAMILY[args.robot]}), fitted by `metriclearn.learning.batched_fit.fit_batched` (the optimum of
`metriclearn-train metric={PAPER_FAMILY[args.robot]}`); "truth" is the simulation's own answer
probabilities at the population metric (the participants' own metrics vary around it, and the
answer frequencies of {n_people} people are noisy, so it is not 0). "ratio" is this dataset's
number over the paper's.

| criterion | task | paper Euclidean | Euclidean | ratio | paper learned | learned | ratio | truth |
|---|---|---:|---:|---:|---:|---:|---:|---:|
{rows}

Largest relative mismatch over the 16 numbers: {worst:.1%}. `tests/test_shipped_datasets.py`
recomputes this table from the files.

{_calibration_text(args, data.metadata, table)}
"""


def _calibrated(args: argparse.Namespace, robot: robots.Robot, questions, populations) -> tuple[dict, dict, dict]:
    """beta and variation per criterion -> task, and the calibration record."""
    shared = ParticipantVariation(args.cost_log_sd, args.correlation_df)
    cells = calibrate(
        robot,
        questions,
        populations,
        PAPER_KL[args.robot],
        family=PAPER_FAMILY[args.robot],
        participants=args.participants,
        lapse=args.lapse,
        variation=shared,
        studies=args.studies,
        seed=args.seed,
    )
    beta, variation, record = {}, {}, {}
    for (criterion, task), cell in cells.items():
        beta.setdefault(criterion, {})[task] = cell.beta
        variation.setdefault(criterion, {})[task] = dataclasses.replace(shared, euclidean_share=cell.euclidean_share)
        record.setdefault(criterion, {})[task] = cell.record()
    calibration = {
        "procedure": "metriclearn.simulation.calibration.calibrate",
        "targets": "metriclearn.simulation.paper_tables.PAPER_KL",
        "tolerance": args.tolerance,
        "studies": args.studies,
        "seed": args.seed,
        "prior_weight": PRIOR_WEIGHT,
        "grid": {"betas": list(BETAS), "shares": list(SHARES)},
        "cells": record,
    }
    return beta, variation, calibration


def _answers_within(table: dict, robot_name: str, tolerance: float) -> bool:
    paper = PAPER_KL[robot_name]
    return all(
        within(e, paper[c][t][0], tolerance) and within(learned, paper[c][t][1], tolerance)
        for (c, t), (e, learned, _) in table.items()
    )


def main(argv: list[str] | None = None) -> PreferenceData:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    with command_line_errors():
        return make_dataset(args, shlex.join(["python", "scripts/make_dataset.py", *argv]))


def make_dataset(args: argparse.Namespace, command: str) -> PreferenceData:
    """Generate the questions, simulate (and with --calibrate, calibrate) the answers, write the folder and README."""
    check_settings(args.participants, args.beta, args.lapse)  # before the questions are generated
    robot = robots.load(args.robot)
    scene = SCENES[args.scene]() if args.scene else None
    questions = generate(robot, args.contraction, args.expansion, m=args.m, seed=args.seed, scene=scene)
    populations = ground_truth.populations(args.robot)
    if args.calibrate:
        beta, variation, calibration = _calibrated(args, robot, questions, populations)
        seeds = range(args.seed + 1, args.seed + 1 + args.answer_seeds)
        shares = {c: {t: v.euclidean_share for t, v in per_task.items()} for c, per_task in variation.items()}
    else:
        beta, variation, calibration = args.beta, ParticipantVariation(args.cost_log_sd, args.correlation_df), None
        seeds, shares = range(args.seed + 1, args.seed + 2), 0.0

    def metadata_for(answer_seed: int, tried: int) -> dict:
        return ({"scene": scene.to_dict()} if scene is not None else {}) | {
            "robot": robot.name,
            "dof": robot.dof,
            "m": args.m,
            "criteria": list(ground_truth.CRITERIA),
            "joint_names": list(robot.joint_names),
            "created": {"command": command, "seed": args.seed, "date": datetime.date.today().isoformat()},
            "simulated": True,
            "questions": {
                "generator": "metriclearn.questions.generator.generate",
                "seed": args.seed,
                "n_contraction": args.contraction,
                "n_expansion": args.expansion,
                "settings": {
                    k: list(v) if isinstance(v, tuple) else v
                    for k, v in dataclasses.asdict(QUERY_SETTINGS[robot.name]).items()
                },
            },
            "ground_truth": {
                "simulator": "metriclearn.simulation.simulate.simulate_responses",
                "seed": answer_seed,
                "participants": args.participants,
                "beta": beta,
                "lapse": args.lapse,
                "normalisation": "every metric scaled to unit Frobenius norm",
                "variation": {
                    "cost_log_sd": args.cost_log_sd,
                    "correlation_df": args.correlation_df,
                    "euclidean_share": shares,
                },
                "cost_levels": {
                    "neutral": 1.0,
                    "expensive": ground_truth.EXPENSIVE,
                    "cheap": ground_truth.CHEAP,
                    "very_cheap": ground_truth.VERY_CHEAP,
                },
                "eigenvalue_floor": ground_truth.EIGENVALUE_FLOOR,
                "populations": ground_truth.describe(robot.name),
            }
            | ({"calibration": calibration | {"answer_seeds_tried": tried}} if calibration else {}),
        }

    def answers(answer_seed: int):
        return simulate_responses(
            robot, questions, populations, args.participants, beta, args.lapse, variation, seed=answer_seed
        ).responses

    # The first seed's files are written (and validated); later seeds are scored in memory on the same questions.
    data = write_dataset(args.out, questions, answers(seeds[0]), metadata_for(seeds[0], 1), overwrite=args.overwrite)
    for tried, answer_seed in enumerate(tqdm(seeds, desc="answer seeds", disable=len(seeds) == 1), start=1):
        candidate = data if tried == 1 else dataclasses.replace(data, responses=answers(answer_seed))
        table = kl_table(candidate, robot, beta, args.lapse, variation)
        if calibration is None or _answers_within(table, args.robot, args.tolerance):
            break
    else:
        raise MetricLearnError(
            f"no answer seed in {seeds.start}..{seeds.stop - 1} gives a study within "
            f"±{args.tolerance:.0%} of every cell of the paper's table; raise --answer-seeds or --tolerance"
        )
    if calibration is not None:
        data = write_dataset(args.out, questions, candidate.responses, metadata_for(answer_seed, tried), overwrite=True)
    (args.out / "README.md").write_text(readme(args, command, data, table))
    for (criterion, task), (euclid, learned, truth) in table.items():
        print(f"{criterion:15s} {task:12s} KL Euclidean {euclid:7.2f}  learned {learned:6.2f}  truth {truth:6.2f}")
    print(f"wrote {args.out}")
    return data


if __name__ == "__main__":
    main()
