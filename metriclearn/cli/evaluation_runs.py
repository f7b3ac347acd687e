"""The evaluations of `metriclearn-evaluate` by name: `EVALUATIONS` maps ``evaluation.name`` to its runner.

A runner is ``(data, settings, folder, seed, progress, writer) -> summary`` (writer: a
TensorBoard ``SummaryWriter`` or None); it writes its files into the run folder:

- ``cv`` (`metriclearn.cli.cv_run.run_cv`): ``cv.json``;
- ``bootstrap`` (`metriclearn.cli.bootstrap_run.run_bootstrap`): ``bootstrap.json``,
  ``replicates.csv`` (appended, resumable), ``intervals.csv``, ``claims.csv``, ``intervals.png``;
- ``recovery`` (`metriclearn.cli.recovery_run.run_recovery`): ``recovery.csv`` (appended),
  ``recovery.png``.

The evaluations that model participants in groups are `metriclearn.cli.mixture_runs`'.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from metriclearn.cli.bootstrap_run import run_bootstrap
from metriclearn.cli.cv_run import run_cv
from metriclearn.cli.recovery_run import run_recovery

__all__ = ["EVALUATIONS"]

EVALUATIONS: dict[str, Callable[..., dict[str, Any]]] = {
    "cv": run_cv,
    "bootstrap": run_bootstrap,
    "recovery": run_recovery,
}
