"""Build a simulated preference dataset folder, deterministically from a seed.

Questions come from the paper's generator (`metriclearn.questions.generator.generate`), answers from
Boltzmann-rational simulated participants (`metriclearn.simulation.simulate`) whose population metrics
follow the paper's findings (`metriclearn.simulation.ground_truth`); `metriclearn.simulation.dataset_plan`
prepares them. `make_dataset` writes questions.csv, responses.csv, metadata.yaml (with the command,
seeds and the full ground truth) and a README (`metriclearn.simulation.dataset_readme`) with the KL
table of the paper's model on the data (`metriclearn.simulation.study_kl.kl_table`), next to the
paper's Tables I/II.

With ``calibrate``, beta and the share of Euclidean-minded participants are chosen per
(criterion, task) so that the expected Euclidean and learned KL match the paper's tables
(`metriclearn.simulation.calibration`), and the answers' seed is the first of seed + 1, seed + 2, ... whose
study lies within ``tolerance`` of every cell (how many were tried is recorded). With a ``scene``
(`metriclearn.geometry.scene.SCENES`), starts, targets and choices are clear of it and metadata.yaml
stores it. ``scripts/make_dataset.py`` is its command line. The options (`DatasetOptions`) and the KL
table (`kl_table`) are importable from here too.
"""

from __future__ import annotations

import dataclasses

from tqdm.auto import tqdm

from metriclearn.data import PreferenceData, write_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.simulation.dataset_options import ROBOT_DEFAULTS, DatasetOptions, Designed
from metriclearn.simulation.dataset_plan import DatasetPlan
from metriclearn.simulation.dataset_readme import readme
from metriclearn.simulation.simulate import Simulation
from metriclearn.simulation.study_kl import KLTable, answers_within, euclidean_within, kl_table

__all__ = ["ROBOT_DEFAULTS", "DatasetOptions", "Designed", "KLTable", "kl_table", "make_dataset"]


def _first_within(
    plan: DatasetPlan, data: PreferenceData, study: Simulation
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
        if plan.calibration is not None and not euclidean_within(candidate, plan.robot, options.tolerance):
            continue
        table = kl_table(candidate, plan.robot, plan.beta, options.lapse, plan.variation)
        if plan.calibration is None or answers_within(table, options.robot, options.tolerance):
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
    plan = DatasetPlan.prepare(options, command, design)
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
