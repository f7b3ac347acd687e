"""The shipped simulated datasets load, match their metadata and regenerate from it."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch

from metriclearn import robots
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.data.simulated_groups import cell_participants, euclidean_minded
from metriclearn.errors import command_line_errors
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.evaluation.setup import truth_probabilities
from metriclearn.model.choice_model import kl_divergence
from metriclearn.simulation import ground_truth
from metriclearn.simulation.dataset_build import DatasetOptions, kl_table, make_dataset
from metriclearn.simulation.paper_tables import PAPER_KL
from metriclearn.simulation.simulate import ParticipantVariation, simulate_responses

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"planar3": (ROOT / "datasets/planar3_sim", 23), "jaco7": (ROOT / "datasets/jaco7_sim", 20)}


def recorded_args(data) -> list[str]:
    words = shlex.split(data.metadata["created"]["command"])
    assert words[:2] == ["python", "scripts/make_dataset.py"]
    return words[2:]


@pytest.mark.parametrize("robot_name", list(SHIPPED))
def test_shipped_dataset_matches_its_metadata(robot_name):
    folder, participants = SHIPPED[robot_name]
    data = load_dataset(folder)
    meta = data.metadata
    assert (data.robot, data.m, data.criteria) == (robot_name, 4, ground_truth.CRITERIA)
    assert data.questions["task"].value_counts().to_dict() == {"contraction": 18, "expansion": 18}
    assert meta["questions"]["n_contraction"] == meta["questions"]["n_expansion"] == 18
    assert data.responses["participant_id"].nunique() == participants == meta["ground_truth"]["participants"]
    assert len(data.responses) == participants * 36 * 4  # everyone answered everything once
    assert meta["simulated"] is True
    args = recorded_args(data)
    assert (
        args[args.index("--robot") + 1] == robot_name and int(args[args.index("--seed") + 1]) == meta["created"]["seed"]
    )
    # the recorded ground truth is the one the code defines now
    recorded = meta["ground_truth"]["populations"]
    for criterion, per_task in ground_truth.describe(robot_name).items():
        for task, entry in per_task.items():
            for key in ("costs", "correlations", "metric"):
                torch.testing.assert_close(torch.tensor(recorded[criterion][task][key]), torch.tensor(entry[key]))
    readme = (folder / "README.md").read_text()
    assert "simulated, not the paper's human data" in readme and meta["created"]["command"] in readme


def recorded_settings(data) -> tuple[dict, float, dict]:
    """beta and variation per criterion -> task, and the lapse, as metadata.yaml records them."""
    beta, variation, lapse = {}, {}, None
    for criterion in data.criteria:
        for task in ("contraction", "expansion"):
            cell = recorded_simulation(data.metadata, criterion, task)
            beta.setdefault(criterion, {})[task] = cell["beta"]
            variation.setdefault(criterion, {})[task] = ParticipantVariation(
                cell["cost_log_sd"], cell["correlation_df"], cell["euclidean_share"]
            )
            lapse = cell["lapse"]
    return beta, lapse, variation


@pytest.mark.parametrize("robot_name", list(SHIPPED))
def test_shipped_answers_regenerate_from_the_recorded_seed(robot_name):
    data = load_dataset(SHIPPED[robot_name][0])
    truth = data.metadata["ground_truth"]
    beta, lapse, variation = recorded_settings(data)
    sim = simulate_responses(
        robots.load(robot_name),
        data.questions,
        ground_truth.populations(robot_name),
        truth["participants"],
        beta,
        lapse,
        variation,
        seed=truth["seed"],
    )
    pd.testing.assert_frame_equal(sim.responses, data.responses, check_dtype=False)
    # who was Euclidean-minded is recorded as the simulation drew it
    assert data.metadata["ground_truth"]["euclidean_minded"] == sim.euclidean_minded_record()


@pytest.mark.parametrize("robot_name", list(SHIPPED))
def test_shipped_record_of_the_euclidean_minded_covers_every_cell_in_the_recorded_share(robot_name):
    data = load_dataset(SHIPPED[robot_name][0])
    everyone = set(data.responses["participant_id"])
    answered = cell_participants(data.questions, data.responses)
    assert set(answered) == {(c, t) for c in data.criteria for t in ("contraction", "expansion")}
    for (criterion, task), people in answered.items():
        minded = euclidean_minded(data, criterion, task)
        # every participant answered every cell; the Euclidean-minded are distinct ones of them, round(share * n)
        assert people == everyone
        assert len(set(minded)) == len(minded) and set(minded) <= people
        share = recorded_simulation(data.metadata, criterion, task)["euclidean_share"]
        assert len(minded) == round(share * len(people))


def readme_table(folder: Path) -> dict[tuple[str, str], list[float]]:
    rows = {}
    for line in (folder / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 9 and cells[1] in ("contraction", "expansion"):
            rows[cells[0], cells[1]] = [float(x) for x in cells[2:]]
    return rows


@pytest.mark.parametrize("robot_name", list(SHIPPED))
def test_calibrated_datasets_reproduce_their_readme_table_within_the_target(robot_name):
    """The README's table, recomputed from the files; every cell within the calibration's tolerance of the paper."""
    folder = SHIPPED[robot_name][0]
    data = load_dataset(folder)
    beta, lapse, variation = recorded_settings(data)
    robot = robots.load(robot_name)
    table = kl_table(data, robot, beta, lapse, variation)
    continuous = robot.continuous.tolist()
    shown = readme_table(folder)
    assert set(shown) == set(table) and len(shown) == 8
    tolerance = data.metadata["ground_truth"]["calibration"]["tolerance"]
    assert tolerance == 0.3
    for (criterion, task), (euclidean, learned, truth) in table.items():
        # the evaluation's truth is the README's: one quantity under one name
        batch = PreferenceDataset(data, criterion, task).batch()
        tasks = [task] * len(batch["probs"])
        probs = truth_probabilities(data.metadata, criterion, tasks, batch["start"], batch["choices"], continuous, "m")
        assert kl_divergence(batch["probs"], probs.log()).sum().item() == pytest.approx(truth, rel=1e-12)
        paper_e, e, ratio_e, paper_l, shown_learned, ratio_l, shown_truth = shown[criterion, task]
        assert (paper_e, paper_l) == tuple(round(x, 2) for x in PAPER_KL[robot_name][criterion][task])
        assert (e, shown_learned, shown_truth) == (round(euclidean, 2), round(learned, 2), round(truth, 2))
        assert ratio_e == round(euclidean / PAPER_KL[robot_name][criterion][task][0], 2)
        assert abs(euclidean / PAPER_KL[robot_name][criterion][task][0] - 1) <= tolerance
        assert abs(learned / PAPER_KL[robot_name][criterion][task][1] - 1) <= tolerance


@pytest.mark.parametrize("robot_name", list(SHIPPED))
def test_shipped_dataset_regenerates_from_its_recorded_command(robot_name, tmp_path):
    """The recorded command rebuilds the questions (the generator, robots' IK and curve) and the answers.

    Byte for byte on the platform that built them. Elsewhere torch's vectorised kernels (AVX2
    against AVX-512) may round in the last bit: jaco7's configurations, the end of long IK
    iterations, then agree to ~5e-14 rad, so they are compared to 1e-12 and the answers exactly.
    """
    data = load_dataset(SHIPPED[robot_name][0])
    args = recorded_args(data)
    args[args.index("--out") + 1] = str(tmp_path / "again")
    subprocess.run([sys.executable, "scripts/make_dataset.py", *args], cwd=ROOT, check=True, capture_output=True)
    again = load_dataset(tmp_path / "again")
    pd.testing.assert_frame_equal(again.questions, data.questions, check_exact=False, rtol=0, atol=1e-12)
    pd.testing.assert_frame_equal(again.responses, data.responses, check_exact=True)


def test_make_dataset_refuses_a_setting_out_of_range_in_one_stderr_line(tmp_path):
    """The script's own process: exit code 2, one stderr line, no folder written."""
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "make_dataset.py"),
            "--robot",
            "planar3",
            "--out",
            str(out),
            "--beta",
            "nan",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and "beta=nan; expected a finite rationality > 0" in result.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    "setting, message",
    [
        ({"lapse": 1.5}, "lapse=1.5; expected a probability of a random answer in [0, 1]"),
        ({"participants": 0}, "participants=0; expected an integer >= 1"),
    ],
)
def test_make_dataset_refuses_settings_out_of_range_in_one_line(tmp_path, capsys, setting, message):
    """What `scripts/make_dataset.py --lapse 1.5` (--participants 0) prints: its body under `command_line_errors`,
    in-process."""
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info, command_line_errors():
        make_dataset(DatasetOptions(robot="planar3", out=out, **setting), "python scripts/make_dataset.py")
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.splitlines()) == 1 and message in err and "Traceback" not in err
    assert not out.exists()
