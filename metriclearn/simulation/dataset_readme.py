"""The README.md of a simulated dataset folder: what the answers are, how to regenerate them, the paper's model on them.

`readme` states that the answers are simulated, who the simulated participants are, the robot's
conventions (`CONVENTIONS`), the command that regenerates the folder, the KL table of the paper's
model on the data next to the paper's Tables I/II (`metriclearn.simulation.study_kl.kl_table`)
and, for a calibrated dataset, the calibration's grid, cells and answer seeds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from metriclearn.data import PreferenceData
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL

if TYPE_CHECKING:
    from metriclearn.simulation.dataset_options import DatasetOptions
    from metriclearn.simulation.study_kl import KLTable

__all__ = ["CONVENTIONS", "readme"]

#: Robot conventions the README states.
CONVENTIONS = {
    "planar3": "the default `planar3` (no `robot_options`): the shoulder is continuous (a full turn), the elbow "
    "and wrist limited, pi meaning straight; differences of the continuous shoulder are wrapped to "
    "(-pi, pi] in every distance. The paper's arm appears to have a limited shoulder; "
    "`robot_options: {shoulder_limits: [lower, upper]}` builds that variant (docs/robots.md).",
    "jaco7": "the default `jaco7` (Kinova Jaco2, table-mounted): joints 1, 3, 5 and 7 are continuous and their "
    "differences wrapped to (-pi, pi] in every distance; joints 2, 4 and 6 are limited.",
}


def _calibration_text(options: DatasetOptions, metadata: dict, table: KLTable) -> str:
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
{calibration["studies"]} studies of {options.participants} participants were simulated (lapse
{options.lapse}, log-cost sd {options.cost_log_sd}, correlation dof {options.correlation_df}), the paper's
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
{options.participants} people varies around these expectations, so the answers' seed is the first of
seed + 1, seed + 2, ... whose study lies within ±{calibration["tolerance"]:.0%} of every cell of the
paper's table: {calibration["answer_seeds_tried"]} seed(s) tried, seed {metadata["ground_truth"]["seed"]} kept."""


def _repaired_text(data: PreferenceData) -> str:
    """Which stated correlation matrices were not positive definite and replaced by the nearest valid one."""
    repaired = [
        f"{c} {t}"
        for c, per_task in data.metadata["ground_truth"]["populations"].items()
        for t, entry in per_task.items()
        if entry["repaired"]
    ]
    if not repaired:
        return "Every stated correlation matrix is positive definite and used as stated."
    return (
        f"The paper's stated correlations are not positive definite for {', '.join(repaired)}; the "
        "nearest valid correlation matrix is used, and `metadata.yaml` records both (`stated_correlations`, "
        "`correlations`, `stated_min_eigenvalue`)."
    )


def _scene_text(options: DatasetOptions, metadata: dict) -> str:
    """A paragraph on the scene the questions stay clear of, with its targets (the bookshelf's books) the tasks they
    set; none for the robot's own scene."""
    if options.scene is None:
        return ""
    scene = metadata["scene"]
    text = (
        f"Scene: `{options.scene}` (`metriclearn.geometry.scene.SCENES`, stored under `scene` in `metadata.yaml`): "
        f"every start and choice is clear of its {len(scene['obstacles'])} obstacles"
        + (" and keeps the collision proxy above the table" if scene.get("floor") else "")
        + "."
    )
    if scene.get("targets"):
        text += (
            f" Its {len(scene['targets'])} targets (the books) are what the questions are about: an expansion question "
            "reaches for one far enough for the task (the target is the book), a contraction question brings one "
            "closer to the base (the start holds it)."
        )
    return text + "\n\n"


def readme(options: DatasetOptions, command: str, data: PreferenceData, table: KLTable) -> str:
    """The dataset folder's README.md: what the data are, how to regenerate them, the KL table beside the paper's
    and, for a calibrated dataset, the calibration."""
    paper = PAPER_KL[options.robot]
    rows = "\n".join(
        f"| {c} | {t} | {paper[c][t][0]:.2f} | {e:.2f} | {e / paper[c][t][0]:.2f} | {paper[c][t][1]:.2f} | {learned:.2f} | "
        f"{learned / paper[c][t][1]:.2f} | {g:.2f} |"
        for (c, t), (e, learned, g) in table.items()
    )
    ratios = [r for (c, t), (e, learned, _) in table.items() for r in (e / paper[c][t][0], learned / paper[c][t][1])]
    worst = max(abs(r - 1) for r in ratios)
    n_people = data.responses["participant_id"].nunique()
    return f"""# {options.out.name}: simulated preference data for {options.robot}

**The answers in this folder are simulated, not the paper's human data.** {n_people} simulated
participants answered {len(data.questions)} questions ({options.contraction} contraction,
{options.expansion} expansion; m = {data.m} choices) for the criteria {", ".join(data.criteria)}.
Each is a Boltzmann-rational chooser (lapse = {options.lapse}) with their own metric around a
population metric that follows the paper's findings (`metriclearn.simulation.ground_truth`), or, in a share
of participants per cell, the Euclidean metric; the exact population metrics, beta, the
per-participant variation, the seeds and who judged each cell by the Euclidean metric
(`euclidean_minded`) are in `metadata.yaml` under `ground_truth`. The
questions come from the paper's generator (`metriclearn.questions.generator`). The format is described in
`datasets/README.md`.

Robot: {CONVENTIONS[options.robot]}

{_scene_text(options, data.metadata)}{_repaired_text(data)}

Regenerate (deterministic; the files come out identical apart from `created.date`):

    {command}

## The paper's model on these answers, next to the paper's table

KL(answer frequencies || model), summed over a task's questions. "Euclidean" is the paper's model
with M = I / sqrt(d), beta = 1; "learned" is the paper's learned model (Frobenius-normalised,
{PAPER_FAMILY[options.robot]}), fitted by `metriclearn.learning.batched_fit.fit_batched` (the optimum of
`metriclearn-train metric={PAPER_FAMILY[options.robot]}`); "truth" is the simulation's own answer
model (`metriclearn.simulation.expected_answers`: the Euclidean-minded and the other participants
in the cell's share, with its beta and the lapse, the participants' own variation averaged; the
answer frequencies of {n_people} people are noisy, so it is not 0). "ratio" is this dataset's
number over the paper's.

| criterion | task | paper Euclidean | Euclidean | ratio | paper learned | learned | ratio | truth |
|---|---|---:|---:|---:|---:|---:|---:|---:|
{rows}

Largest relative mismatch over the 16 numbers: {worst:.1%}. `tests/test_shipped_datasets.py`
recomputes this table from the files.

{_calibration_text(options, data.metadata, table)}
"""
