"""Build a simulated preference dataset folder, deterministically from a seed.

Questions come from the paper's generator (`metriclearn.questions.generator.generate`), answers from
Boltzmann-rational simulated participants (`metriclearn.simulation.simulate`) whose population metrics
follow the paper's findings (`metriclearn.simulation.ground_truth`). `make_dataset` writes
questions.csv, responses.csv, metadata.yaml (with the command, seeds and the full ground truth) and
a README (`metriclearn.simulation.dataset_readme`) with the KL table of the paper's model on the data
(`kl_table`), next to the paper's Tables I/II.

With ``calibrate``, beta and the share of Euclidean-minded participants are chosen per
(criterion, task) so that the expected Euclidean and learned KL match the paper's tables
(`metriclearn.simulation.calibration`), and the answers' seed is the first of seed + 1, seed + 2, ... whose
study lies within ``tolerance`` of every cell (how many were tried is recorded). With a ``scene``
(`metriclearn.geometry.scene.SCENES`), starts, targets and choices are clear of it and metadata.yaml
stores it. ``scripts/make_dataset.py`` is its command line.

>>> DatasetOptions("jaco7", Path("out")).with_robot_defaults().participants
20
"""

from __future__ import annotations

import dataclasses
import datetime
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.data import TASKS, PreferenceData, PreferenceDataset, write_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.choice_model import kl_divergence
from metriclearn.questions.generator import QUERY_SETTINGS, generate
from metriclearn.simulation import ground_truth
from metriclearn.simulation.calibration import BETAS, PRIOR_WEIGHT, SHARES, calibrate, euclidean_kl, within
from metriclearn.simulation.dataset_readme import readme
from metriclearn.simulation.expected_answers import expected_answer_probabilities
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL
from metriclearn.simulation.simulate import (
    ParticipantVariation,
    Simulation,
    check_settings,
    per_cell,
    simulate_responses,
)

__all__ = ["ROBOT_DEFAULTS", "DatasetOptions", "Designed", "KLTable", "kl_table", "make_dataset"]

#: Per-robot defaults: the paper's participant counts; jaco7's metrics stay diagonal, as in the paper.
ROBOT_DEFAULTS: dict[str, dict[str, Any]] = {
    "planar3": {"participants": 23, "cost_log_sd": 0.25, "correlation_df": 50},
    "jaco7": {"participants": 20, "cost_log_sd": 0.25, "correlation_df": None},
}
#: Designed questions (the questions.csv schema) and the design's record for metadata.yaml.
Designed = tuple[pd.DataFrame, dict[str, Any]]
#: (criterion, task) -> (Euclidean KL, learned KL, truth KL), each summed over the task's questions.
KLTable = dict[tuple[str, str], tuple[float, float, float]]


@dataclasses.dataclass(frozen=True)
class DatasetOptions:
    """What `make_dataset` builds. participants, cost_log_sd, correlation_df None: the robot's defaults
    (`with_robot_defaults`); seed: the questions' (answers from seed + 1 on); m: choices per question; beta, lapse:
    the participants' rationality and random-answer probability (beta not with calibrate); calibrate with its
    tolerance (largest relative miss per cell), studies (per grid point) and answer_seeds (to try at most); scene:
    a `SCENES` name starts, targets and choices stay clear of (None: the robot's own)."""

    robot: str
    out: Path
    seed: int = 0
    contraction: int = 18
    expansion: int = 18
    m: int = 4
    participants: int | None = None
    beta: float = 1.0
    lapse: float = 0.05
    cost_log_sd: float | None = None
    correlation_df: int | None = None
    calibrate: bool = False
    tolerance: float = 0.3
    studies: int = 16
    answer_seeds: int = 50
    scene: str | None = None
    overwrite: bool = False

    def with_robot_defaults(self) -> DatasetOptions:
        """These options with the robot's defaults (`ROBOT_DEFAULTS`) where participants, cost_log_sd or
        correlation_df is None."""
        given = {k: v for k, v in ROBOT_DEFAULTS[self.robot].items() if getattr(self, k) is None}
        return dataclasses.replace(self, **given)


def kl_table(data: PreferenceData, robot: robots.Robot, beta, lapse: float, variation) -> KLTable:
    """Per (criterion, task), KL(answer frequencies || model) summed over the questions: the paper's
    Euclidean model (I/sqrt(d), beta = 1, no lapse), the learned metric of the paper's model
    (Frobenius-normalised, `PAPER_FAMILY`, fitted by `fit_batched`) and the truth: the simulation's own
    answer model (`expected_answer_probabilities`: the Euclidean-minded and own-metric groups in the
    cell's share, its beta and lapse, the participants' variation averaged)."""
    populations = ground_truth.populations(data.robot)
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
            truth = expected_answer_probabilities(
                *populations[criterion][task],
                batch["start"],
                batch["choices"],
                robot.continuous,
                per_cell(beta, criterion, task, "beta"),
                lapse,
                per_cell(variation, criterion, task, "variation"),
            )
            table[criterion, task] = (
                euclidean_kl(batch["probs"], batch["start"], batch["choices"], robot.continuous).item(),
                learned[k].item(),
                kl_divergence(batch["probs"], truth.log()).sum().item(),
            )
    return table


def _calibrated(
    options: DatasetOptions, robot: robots.Robot, questions: pd.DataFrame, populations
) -> tuple[dict, dict, dict]:
    """beta and variation per criterion -> task, and the calibration record."""
    shared = ParticipantVariation(options.cost_log_sd, options.correlation_df)
    cells = calibrate(
        robot,
        questions,
        populations,
        PAPER_KL[options.robot],
        family=PAPER_FAMILY[options.robot],
        participants=options.participants,
        lapse=options.lapse,
        variation=shared,
        studies=options.studies,
        seed=options.seed,
    )
    beta, variation, record = {}, {}, {}
    for (criterion, task), cell in cells.items():
        beta.setdefault(criterion, {})[task] = cell.beta
        variation.setdefault(criterion, {})[task] = dataclasses.replace(shared, euclidean_share=cell.euclidean_share)
        record.setdefault(criterion, {})[task] = cell.record()
    calibration = {
        "procedure": "metriclearn.simulation.calibration.calibrate",
        "targets": "metriclearn.simulation.paper_tables.PAPER_KL",
        "tolerance": options.tolerance,
        "studies": options.studies,
        "seed": options.seed,
        "prior_weight": PRIOR_WEIGHT,
        "grid": {"betas": list(BETAS), "shares": list(SHARES)},
        "cells": record,
    }
    return beta, variation, calibration


def _answers_within(table: KLTable, robot_name: str, tolerance: float) -> bool:
    paper = PAPER_KL[robot_name]
    return all(
        within(e, paper[c][t][0], tolerance) and within(learned, paper[c][t][1], tolerance)
        for (c, t), (e, learned, _) in table.items()
    )


def _euclidean_within(data: PreferenceData, robot: robots.Robot, tolerance: float) -> bool:
    """Whether every cell's Euclidean KL (as `kl_table` computes it) is within `tolerance` of the paper's: a study
    that misses there misses `_answers_within` too, without the fits of its learned KLs."""
    paper = PAPER_KL[data.robot]
    for criterion in data.criteria:
        for task in TASKS:
            batch = PreferenceDataset(data, criterion, task).batch()
            euclidean = euclidean_kl(batch["probs"], batch["start"], batch["choices"], robot.continuous).item()
            if not within(euclidean, paper[criterion][task][0], tolerance):
                return False
    return True


@dataclasses.dataclass(frozen=True)
class _Plan:
    """A dataset in the making: its options and command, the robot and scene, the questions, the population metrics,
    the participants' beta and variation (per criterion -> task when calibrated), the calibration record, the answer
    seeds to try and the Euclidean-minded shares metadata.yaml records."""

    options: DatasetOptions
    command: str
    robot: robots.Robot
    scene: Any
    questions: pd.DataFrame
    populations: dict
    beta: Any
    variation: Any
    calibration: dict | None
    seeds: range
    shares: Any
    design: dict | None

    @classmethod
    def prepare(cls, options: DatasetOptions, command: str, design: Designed | None = None) -> _Plan:
        """Check the settings, generate the questions (or take the designed ones) and, with calibrate, calibrate the
        participants."""
        check_settings(options.participants, options.beta, options.lapse)  # before the questions are generated
        robot = robots.load(options.robot)
        scene = SCENES[options.scene]() if options.scene else None
        if design is None:
            questions = generate(
                robot, options.contraction, options.expansion, m=options.m, seed=options.seed, scene=scene
            )
        else:
            questions = design[0]
        populations = ground_truth.populations(options.robot)
        if options.calibrate:
            beta, variation, calibration = _calibrated(options, robot, questions, populations)
            seeds = range(options.seed + 1, options.seed + 1 + options.answer_seeds)
            shares = {c: {t: v.euclidean_share for t, v in per_task.items()} for c, per_task in variation.items()}
        else:
            beta, calibration = options.beta, None
            variation = ParticipantVariation(options.cost_log_sd, options.correlation_df)
            seeds, shares = range(options.seed + 1, options.seed + 2), 0.0
        record = None if design is None else design[1]
        return cls(
            options, command, robot, scene, questions, populations, beta, variation, calibration, seeds, shares, record
        )

    def answers(self, answer_seed: int) -> Simulation:
        """The simulated study of `answer_seed`: its answers and who was Euclidean-minded in each cell."""
        o = self.options
        return simulate_responses(
            self.robot,
            self.questions,
            self.populations,
            o.participants,
            self.beta,
            o.lapse,
            self.variation,
            answer_seed,
        )

    def _ground_truth(self, study: Simulation, answer_seed: int, tried: int) -> dict[str, Any]:
        o = self.options
        return {
            "simulator": "metriclearn.simulation.simulate.simulate_responses",
            "seed": answer_seed,
            "participants": o.participants,
            "beta": self.beta,
            "lapse": o.lapse,
            "normalisation": "every metric scaled to unit Frobenius norm",
            "variation": {
                "cost_log_sd": o.cost_log_sd,
                "correlation_df": o.correlation_df,
                "euclidean_share": self.shares,
            },
            "euclidean_minded": study.euclidean_minded_record(),
            "cost_levels": {
                "neutral": 1.0,
                "expensive": ground_truth.EXPENSIVE,
                "cheap": ground_truth.CHEAP,
                "very_cheap": ground_truth.VERY_CHEAP,
            },
            "eigenvalue_floor": ground_truth.EIGENVALUE_FLOOR,
            "populations": ground_truth.describe(self.robot.name),
        } | ({"calibration": self.calibration | {"answer_seeds_tried": tried}} if self.calibration else {})

    def metadata(self, study: Simulation, answer_seed: int, tried: int) -> dict[str, Any]:
        """metadata.yaml's content for the `study` of `answer_seed`, the `tried`-th seed tried."""
        o, robot = self.options, self.robot
        return ({"scene": self.scene.to_dict()} if self.scene is not None else {}) | {
            "robot": robot.name,
            "dof": robot.dof,
            "m": o.m,
            "criteria": list(ground_truth.CRITERIA),
            "joint_names": list(robot.joint_names),
            "created": {"command": self.command, "seed": o.seed, "date": datetime.date.today().isoformat()},
            "simulated": True,
            "questions": {
                "generator": "metriclearn.questions.generator.generate",
                "seed": o.seed,
                "n_contraction": o.contraction,
                "n_expansion": o.expansion,
                "settings": {
                    k: list(v) if isinstance(v, tuple) else v
                    for k, v in dataclasses.asdict(QUERY_SETTINGS[robot.name]).items()
                },
            }
            | ({} if self.design is None else {"design": self.design}),
            "ground_truth": self._ground_truth(study, answer_seed, tried),
        }


def _first_within(
    plan: _Plan, data: PreferenceData, study: Simulation
) -> tuple[PreferenceData, Simulation, int, int, KLTable]:
    """The answers of the first seed whose study is within the tolerance of the paper's table (the first seed, without
    calibration; `data` and `study` are the first seed's): those data, their study, the seed, how many were tried and
    their KL table."""
    options = plan.options
    seeds = plan.seeds
    for tried, answer_seed in enumerate(tqdm(seeds, desc="answer seeds", disable=len(seeds) == 1), start=1):
        if tried > 1:
            study = plan.answers(answer_seed)
        candidate = data if tried == 1 else dataclasses.replace(data, responses=study.responses)
        if plan.calibration is not None and not _euclidean_within(candidate, plan.robot, options.tolerance):
            continue
        table = kl_table(candidate, plan.robot, plan.beta, options.lapse, plan.variation)
        if plan.calibration is None or _answers_within(table, options.robot, options.tolerance):
            return candidate, study, answer_seed, tried, table
    raise MetricLearnError(
        f"no answer seed in {seeds.start}..{seeds.stop - 1} gives a study within "
        f"±{options.tolerance:.0%} of every cell of the paper's table; raise --answer-seeds or --tolerance"
    )


def make_dataset(
    options: DatasetOptions, command: str, design: Designed | None = None
) -> tuple[PreferenceData, KLTable]:
    """Generate the questions, simulate (and with calibrate, calibrate) the answers, write the folder and README.

    `command` is recorded in metadata.yaml and the README as how to regenerate the folder. `design`: designed
    questions and their record (`metriclearn.design.static_design.design_questions`) in place of the generator's
    draw; metadata.yaml's ``questions.design`` holds the record. Returns the data as written and their KL table.
    """
    options = options.with_robot_defaults()
    plan = _Plan.prepare(options, command, design)
    first = plan.seeds[0]
    study = plan.answers(first)
    # The first seed's files are written (and validated); later seeds are scored in memory on the same questions.
    metadata = plan.metadata(study, first, 1)
    data = write_dataset(options.out, plan.questions, study.responses, metadata, options.overwrite)
    candidate, study, answer_seed, tried, table = _first_within(plan, data, study)
    if plan.calibration is not None:
        metadata = plan.metadata(study, answer_seed, tried)
        data = write_dataset(options.out, plan.questions, candidate.responses, metadata, overwrite=True)
    (options.out / "README.md").write_text(readme(options, command, data, table))
    return data, table
