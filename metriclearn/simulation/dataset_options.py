"""`DatasetOptions`: what `metriclearn.simulation.dataset_build.make_dataset` builds, with the robots' defaults.

>>> DatasetOptions("jaco7", Path("out")).with_robot_defaults().participants
20
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pandas as pd

__all__ = ["ROBOT_DEFAULTS", "DatasetOptions", "Designed"]

#: Per-robot defaults: the paper's participant counts; jaco7's metrics stay diagonal, as in the paper.
ROBOT_DEFAULTS: dict[str, dict[str, Any]] = {
    "planar3": {"participants": 23, "cost_log_sd": 0.25, "correlation_df": 50},
    "jaco7": {"participants": 20, "cost_log_sd": 0.25, "correlation_df": None},
}
#: Designed questions (the questions.csv schema) and the design's record for metadata.yaml.
Designed = tuple[pd.DataFrame, dict[str, Any]]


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
