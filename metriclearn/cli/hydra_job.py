"""The Hydra command line that `metriclearn-train` and `metriclearn-evaluate` share.

`hydra_command` checks the command line's overrides against a config (one line and exit code 2
before Hydra starts, `check_overrides`) and runs a task function under Hydra over the installed
configs (`CONFIG_PACKAGE`); `run_job` is a task function's body: the command's ``run`` on the
composed config, the job's output folder and its overrides.

Hydra names a job (``hydra.job.name``: its log file ``<name>.log``) after the module of the task
function it is given (``__main__``: the file), so each command keeps a small task function in its
own module that calls `run_job`: ``train`` and ``evaluate``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from metriclearn.cli.config_overrides import CONFIG_PACKAGE, check_overrides
from metriclearn.errors import command_line_errors

__all__ = ["hydra_command", "run_job"]


def run_job(run: Callable[[DictConfig, str | Path, Sequence[str]], Any], cfg: DictConfig) -> None:
    """``run(cfg, output folder, overrides)`` of the Hydra job in progress; a MetricLearnError is one line, exit 2."""
    with command_line_errors():
        hydra_cfg = HydraConfig.get()
        run(cfg, hydra_cfg.runtime.output_dir, list(hydra_cfg.overrides.task))


def hydra_command(config_name: str, task: Callable[[DictConfig], None]) -> None:
    """Hydra's command line over the installed configs' `config_name`, running `task` once per job."""
    with command_line_errors():  # a wrong override: one line and exit 2, before Hydra starts
        check_overrides(config_name, sys.argv[1:])
    hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_PACKAGE}", config_name=config_name)(task)()
