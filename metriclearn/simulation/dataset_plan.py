"""`DatasetPlan`: a simulated dataset in the making, before its answer seed is chosen.

`DatasetPlan.prepare` checks the options, generates the questions (or takes designed ones) and,
with ``calibrate``, calibrates beta and the Euclidean-minded share per (criterion, task)
(`metriclearn.simulation.calibration`); `answers` simulates the study of one answer seed and
`metadata` writes what metadata.yaml records of it. `metriclearn.simulation.dataset_build` runs it.
"""

from __future__ import annotations

import dataclasses
import datetime
from typing import Any

import pandas as pd

from metriclearn import robots
from metriclearn.geometry.scene import SCENES
from metriclearn.questions.generator import QUERY_SETTINGS, generate
from metriclearn.simulation import ground_truth
from metriclearn.simulation.calibration import BETAS, PRIOR_WEIGHT, SHARES, calibrate
from metriclearn.simulation.dataset_options import DatasetOptions, Designed
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL
from metriclearn.simulation.simulate import ParticipantVariation, Simulation, check_settings, simulate_responses

__all__ = ["DatasetPlan"]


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


@dataclasses.dataclass(frozen=True)
class DatasetPlan:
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
    def prepare(cls, options: DatasetOptions, command: str, design: Designed | None = None) -> DatasetPlan:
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
