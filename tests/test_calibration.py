"""Calibration: it finds the settings that produced a table, and reports what it expects there."""

from __future__ import annotations

import pytest
import torch

from metriclearn.data import PreferenceData, PreferenceDataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.questions.generator import generate
from metriclearn.simulation import ground_truth
from metriclearn.simulation.calibration import calibrate, euclidean_kl
from metriclearn.simulation.simulate import ParticipantVariation, simulate_responses

PARTICIPANTS, STUDIES = 23, 12
PLANTED = {"contraction": (2.0, 0.0), "expansion": (0.5, 0.6)}  # (beta, euclidean_share) per task


@pytest.fixture(scope="module")
def questions(planar3):
    return generate(planar3, 8, 8, m=4, seed=2, progress=False)


def studied_table(planar3, questions) -> dict[str, tuple[float, float]]:
    """Mean Euclidean and learned KL of STUDIES studies simulated by `simulate_responses` at the planted settings
    (each study's metric fitted on its own: one problem of a batched fit per study)."""
    pops = {"closeness": ground_truth.populations("planar3")["closeness"]}
    beta = {"closeness": {t: b for t, (b, _) in PLANTED.items()}}
    variation = {"closeness": {t: ParticipantVariation(0.25, 50, s) for t, (_, s) in PLANTED.items()}}
    batches = {t: [] for t in PLANTED}
    for study in range(STUDIES):
        responses = simulate_responses(
            planar3, questions, pops, PARTICIPANTS, beta, 0.05, variation, seed=100 + study
        ).responses
        data = PreferenceData(None, "planar3", 3, 4, ("closeness",), planar3.joint_names, 2, questions, responses, {})
        for task in PLANTED:
            batches[task].append(PreferenceDataset(data, "closeness", task).batch())
    table = {}
    for task, studies in batches.items():
        start, choices = studies[0]["start"], studies[0]["choices"]
        probs = torch.stack([batch["probs"] for batch in studies])
        learned = fit_batched("full", 3, start, choices, probs, continuous=planar3.continuous.tolist()).kl
        euclidean = euclidean_kl(probs, start, choices, planar3.continuous)
        table[task] = (euclidean.mean().item(), learned.mean().item())
    return table


def test_calibration_recovers_the_settings_that_produced_a_table(planar3, questions):
    table = studied_table(planar3, questions)
    cells = calibrate(
        planar3,
        questions,
        {"closeness": ground_truth.populations("planar3")["closeness"]},
        {"closeness": table},
        family="full",
        participants=PARTICIPANTS,
        variation=ParticipantVariation(0.25, 50),
        betas=(0.5, 2.0, 6.0),
        shares=(0.0, 0.6),
        studies=STUDIES,
        seed=7,
        progress=False,
    )
    for task, (beta, share) in PLANTED.items():
        cell = cells["closeness", task]
        assert (cell.beta, cell.euclidean_share) == (beta, share)
        # its own expectation there agrees with the independent studies' within the simulation noise: four standard
        # errors of a difference of two means of STUDIES studies
        assert abs(cell.euclidean - table[task][0]) <= 4 * 2**0.5 * cell.euclidean_se
        assert abs(cell.learned - table[task][1]) <= 4 * 2**0.5 * cell.learned_se
        assert cell.target_euclidean == table[task][0] and cell.euclidean_se > 0


def test_calibration_refuses_bad_grids_and_missing_cells(planar3, questions):
    pops = {"closeness": ground_truth.populations("planar3")["closeness"]}
    with pytest.raises(MetricLearnError, match=r"betas=\[-1.0\].*expected positive betas"):
        calibrate(planar3, questions, pops, {"closeness": {"contraction": (1.0, 1.0)}}, betas=(-1.0,), progress=False)
    with pytest.raises(MetricLearnError, match="no population metric for criterion 'naturalness'"):
        calibrate(planar3, questions, pops, {"naturalness": {"contraction": (1.0, 1.0)}}, studies=1, progress=False)
    with pytest.raises(MetricLearnError, match="studies=0"):
        calibrate(planar3, questions, pops, {"closeness": {"contraction": (1.0, 1.0)}}, studies=0, progress=False)
