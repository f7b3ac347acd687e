"""An adaptive survey's candidate pool as a dataset folder: drawn by the paper's generator, or any dataset's questions.

The pool is fixed when the server starts. `draw_pool_folder(folder, robot, size, seed)` draws
`size` candidates with `metriclearn.design.pool.draw_pool` (half contraction, the rest
expansion; the generator's filters) and writes them as a dataset without answers (questions.csv
ids 0..size-1, the pool's row order; metadata.yaml's `questions` records the generator, size per
task and seed), so that the pictures are rendered once by `metriclearn.survey.stimuli` and the
answer store keeps the pool's questions.csv as it keeps any survey's. `dataset_pool(data)` is a
dataset's questions as a `Pool` (row r the dataset's r-th question, its scene the dataset's);
`SequentialDesign` checks it against the generator's filters before anything is served.

>>> import shutil, tempfile
>>> folder = tempfile.mkdtemp() + "/pool"
>>> data = draw_pool_folder(folder, "planar3", size=3, seed=0)
>>> data.questions["question_id"].tolist(), data.questions["task"].tolist(), len(data.responses)
([0, 1, 2], ['contraction', 'expansion', 'expansion'], 0)
>>> shutil.rmtree(folder)
"""

from __future__ import annotations

import datetime
from pathlib import Path

import pandas as pd

from metriclearn import robots
from metriclearn.data import PreferenceData, write_dataset
from metriclearn.data.format import RESPONSE_COLUMNS
from metriclearn.design.pool import Pool, draw_pool
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene
from metriclearn.simulation.ground_truth import CRITERIA

__all__ = ["dataset_pool", "draw_pool_folder"]


def draw_pool_folder(
    folder: str | Path, robot_name: str, size: int, seed: int, progress: bool = False
) -> PreferenceData:
    """Draw `size` candidates (size // 2 contraction, the rest expansion) and write them into the new `folder`."""
    if isinstance(size, bool) or not isinstance(size, int) or size < 2:
        raise MetricLearnError(f"--pool {size!r}: expected at least 2 candidates (one per task)")
    folder = Path(folder)
    if folder.exists() and any(folder.iterdir()):
        raise MetricLearnError(
            f"{folder}: already holds files; --pool draws a new pool into a new folder (serve a folder that holds a "
            "pool or dataset without --pool)"
        )
    robot = robots.load(robot_name)
    pool = draw_pool(robot, size // 2, size - size // 2, seed=seed, progress=progress)
    metadata = {
        "robot": robot.name,
        "dof": robot.dof,
        "m": pool.m,
        "criteria": list(CRITERIA),
        "joint_names": list(robot.joint_names),
        "created": {
            "command": f"metriclearn-survey serve --pool {size} --pool-seed {seed}",
            "seed": seed,
            "date": datetime.date.today().isoformat(),
        },
        "simulated": False,
        "questions": pool.record(),
    }
    return write_dataset(folder, pool.questions, pd.DataFrame(columns=list(RESPONSE_COLUMNS)), metadata)


def dataset_pool(data: PreferenceData) -> Pool:
    """A dataset's questions as the pool (row r: its r-th question), in its scene where metadata.yaml names one."""
    robot = robots.load(data.robot, **data.metadata.get("robot_options", {}))
    scene = Scene.from_dict(data.metadata["scene"], "metadata.yaml: scene") if "scene" in data.metadata else None
    seed = (data.metadata.get("questions") or {}).get("seed")
    return Pool(robot, data.questions.reset_index(drop=True), scene, seed)
