"""The core loads without Lightning, Hydra or metriclearn's figures; the data layer, the question generator, the
simulation and the analysis without matplotlib or pytorch-kinematics either; load_metric without Lightning."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import pytest
import torch

import metriclearn
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner

REPO = Path(__file__).resolve().parents[1]
FRAMEWORKS = (
    "lightning",
    "pytorch_lightning",
    "hydra",
    "omegaconf",
    "metriclearn.plots",
    "metriclearn.learning.lightning.learner",
)

USE_THE_CORE = """
import json, sys, torch, metriclearn
from metriclearn import data, questions, robots
from metriclearn.simulation import simulate
from metriclearn.constraints import EndEffectorPosition
robot = robots.load("planar3")
metric = torch.eye(3, dtype=torch.float64) / 3**0.5
goal = metriclearn.project(robot, metric, torch.tensor([0.3, 2.0, 3.5], dtype=torch.float64),
                           EndEffectorPosition(torch.tensor([0.6, 0.9], dtype=torch.float64)))
assert bool(goal.feasible)
assert data.load_dataset("datasets/planar3_sim").robot == "planar3"
table = questions.generate(robot, n_contraction=1, n_expansion=1, m=4, seed=0, progress=False)
from metriclearn.geometry.scene import SCENES
questions.generate(robots.load("jaco7"), 1, 1, m=4, seed=0, progress=False, scene=SCENES["bookshelf"]())
population = (torch.ones(3, dtype=torch.float64), torch.eye(3, dtype=torch.float64))
simulation = simulate.simulate_responses(robot, table, {"naturalness": {"contraction": population, "expansion": population}},
                                         n_participants=2, beta=1.0, lapse=0.0, variation=simulate.ParticipantVariation())
assert len(simulation.responses) == 4
"""


IMPORT_AND_PROJECT = """
import json, sys, torch, metriclearn
from metriclearn.constraints import EndEffectorHeight, EndEffectorPosition
for name, target in (("planar3", [0.6, 0.9]), ("jaco7", [0.3, 0.2, 0.5])):
    robot = metriclearn.robots.load(name)
    metric = torch.eye(robot.dof, dtype=torch.float64)
    start = robot.sample(2, torch.Generator().manual_seed(0))
    for constraint in (EndEffectorPosition(torch.tensor(target, dtype=torch.float64)), EndEffectorHeight(0.4)):
        assert bool(metriclearn.project(robot, metric, start, constraint).feasible.all())
"""


LOAD_AND_SIMULATE = """
import pandas as pd
from metriclearn import robots
from metriclearn.simulation import ground_truth
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.simulation.simulate import ParticipantVariation, simulate_responses
for name in ("planar3_sim", "jaco7_sim"):
    data = load_dataset(f"datasets/{name}")
    PreferenceDataset(data, data.criteria[0], "contraction").batch()
robot = robots.load("planar3")
questions = pd.read_csv("datasets/planar3_sim/questions.csv")
simulate_responses(robot, questions, ground_truth.populations("planar3"), 3, 1.0, 0.05, ParticipantVariation(0.1, 10), seed=0)
"""


def _modules_after_each(stages: dict[str, str]) -> dict[str, set[str]]:
    """One fresh interpreter running each stage's code in turn: the modules loaded by the end of each stage (that
    stage's and every earlier one's, a superset of what the stage alone loads)."""
    program = "".join(f"{code}\nprint(json.dumps([{name!r}, sorted(sys.modules)]))\n" for name, code in stages.items())
    result = subprocess.run([sys.executable, "-c", program], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    printed = [json.loads(line) for line in result.stdout.splitlines() if line.startswith('["')]
    assert [name for name, _ in printed] == list(stages)
    return {name: set(modules) for name, modules in printed}


@dataclass(frozen=True)
class Stages:
    """What one interpreter loaded by the end of each stage, and the checkpoint and matrix of its load_metric stage."""

    loaded: dict[str, set[str]]
    checkpoint: Path
    matrix_file: Path


@pytest.fixture(scope="module")
def stages(planar3_dataset, tmp_path_factory) -> Stages:
    """The core's stages first (the package's import; projection; reading datasets and simulating answers; the
    analysis; then data, questions and simulation with the generator), then load_metric on a Lightning
    route's checkpoint, then the command-line module last: every stage's check holds for all the stages before it
    too."""
    learner = MetricLearner(metric="full", dof=3, continuous=[True, False, False], metric_options={"lkj_eta": 2.0})
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=3,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
    )
    with warnings.catch_warnings():
        warnings.simplefilter(
            "ignore"
        )  # Lightning's notices; not converged within 3 epochs on purpose (any fit will do)
        trainer.fit(learner, datamodule=PreferenceDataModule(planar3_dataset, "naturalness", "contraction"))
    folder = tmp_path_factory.mktemp("stages")
    checkpoint, matrix_file = folder / "metric.ckpt", folder / "matrix.pt"
    trainer.save_checkpoint(checkpoint, weights_only=True)
    load_metric = f"torch.save(metriclearn.load_metric({str(checkpoint)!r}).matrix(), {str(matrix_file)!r})"
    loaded = _modules_after_each(
        {
            "metriclearn": "import json, sys, metriclearn",
            "projection": IMPORT_AND_PROJECT,
            "load_and_simulate": LOAD_AND_SIMULATE,
            "analysis": "import metriclearn.analysis",
            "core": USE_THE_CORE,
            "load_metric": load_metric,
            "command_line": "import metriclearn.cli.train",
        }
    )
    return Stages(loaded, checkpoint, matrix_file)


def _under(modules: set[str], package: str) -> set[str]:
    return {m for m in modules if m == package or m.startswith(package + ".")}


def test_import_and_projection_load_neither_frameworks_nor_matplotlib_nor_the_kinematics_chain(stages):
    """Goals come from the closed-form kinematics: pytorch-kinematics (which imports pyplot) stays unloaded, and
    so does SymPy (torch's symbolic shapes, behind torch.broadcast_shapes: 0.6 s on a first call)."""
    loaded = stages.loaded["projection"]
    assert "metriclearn.projection.sqp" in loaded and "metriclearn.projection.planar_curve" in loaded
    assert not set().union(*(_under(loaded, f) for f in (*FRAMEWORKS, "matplotlib", "pytorch_kinematics", "sympy")))


def test_loading_and_simulating_answers_import_no_training_or_plotting_stack(stages):
    """Reading both shipped datasets and simulating answers: no Lightning, Hydra, matplotlib or pytorch-kinematics
    (which imports matplotlib's pyplot)."""
    heavy = ("lightning", "hydra", "matplotlib", "pytorch_kinematics")
    assert sorted(m for m in heavy if m in stages.loaded["load_and_simulate"]) == []


def test_importing_the_analysis_loads_no_framework_nor_matplotlib(stages):
    heavy = (
        "lightning",
        "pytorch_lightning",
        "hydra",
        "omegaconf",
        "matplotlib",
        "metriclearn.plots",
        "metriclearn.learning.lightning.learner",
    )
    loaded = stages.loaded["analysis"]
    assert "metriclearn.analysis" in loaded
    assert not {m for m in loaded if m.split(".")[0] in heavy or m.startswith(heavy)}
    assert "metriclearn.analysis" not in stages.loaded["metriclearn"]


def test_robots_projection_data_queries_and_simulation_import_no_framework(stages):
    loaded = stages.loaded["core"]
    assert {
        "metriclearn.projection",
        "metriclearn.questions.generator",
        "metriclearn.simulation.simulate",
        "metriclearn.data.io",
    } <= loaded
    # the generator checks its goals with the closed-form kinematics: pytorch-kinematics (which imports pyplot) unloaded
    assert not set().union(*(_under(loaded, f) for f in (*FRAMEWORKS, "matplotlib", "pytorch_kinematics")))


def test_the_lightning_parts_load_on_first_use():
    assert set(metriclearn.__all__) <= set(dir(metriclearn))
    assert metriclearn.MetricLearner is MetricLearner
    assert metriclearn.plots.metric_heatmap.__module__ == "metriclearn.plots.metric_heatmap"


def test_load_metric_needs_no_lightning_and_gives_the_lightning_routes_matrix(stages):
    loaded = stages.loaded["load_metric"]
    assert not _under(loaded, "lightning") and "metriclearn.learning.checkpoint" in loaded
    expected = MetricLearner.load_from_checkpoint(stages.checkpoint, weights_only=True).metric.matrix()
    assert torch.equal(torch.load(stages.matrix_file, weights_only=True), expected)


def test_the_command_line_module_reports_config_errors_before_importing_lightning(stages):
    """metriclearn.cli.train (Hydra's app and its run-folder callback) imports Lightning only once a run starts."""
    loaded = stages.loaded["command_line"]
    assert "hydra" in loaded and not _under(loaded, "lightning")
