"""What the data layer loads: reading a dataset and simulating answers import no Lightning, Hydra, matplotlib or
pytorch-kinematics (which imports matplotlib's pyplot), checked in a fresh interpreter."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("lightning", "hydra", "matplotlib", "pytorch_kinematics")
PROGRAM = """
import json, sys
import pandas as pd
from metriclearn import robots
from metriclearn.simulation import ground_truth
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.simulation.simulate import ParticipantVariation, simulate_responses
for name in ("planar3_sim", "jaco7_sim"):
    data = load_dataset(f"{REPO}/datasets/{name}")
    PreferenceDataset(data, data.criteria[0], "contraction").batch()
robot = robots.load("planar3")
questions = pd.read_csv(f"{REPO}/datasets/planar3_sim/questions.csv")
simulate_responses(robot, questions, ground_truth.populations("planar3"), 3, 1.0, 0.05, ParticipantVariation(0.1, 10), seed=0)
print(json.dumps(sorted(m for m in HEAVY if m in sys.modules)))
"""


def test_loading_and_simulating_answers_import_no_training_or_plotting_stack():
    program = f"REPO = {str(REPO)!r}\nHEAVY = {HEAVY!r}\n{PROGRAM}"
    result = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []
