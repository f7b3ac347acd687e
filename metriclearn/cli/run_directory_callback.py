"""`RunDirectoryCallback`: the Hydra callback (conf/config.yaml ``hydra.callbacks``) that claims a run's folder.

`metriclearn-train` and `metriclearn-evaluate` share it; it imports neither Lightning nor the
runs themselves.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from metriclearn.cli.run_config import check_run_config
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.learning.run_directory import claim, hold, runs_under, take_held

__all__ = ["RunDirectoryCallback"]


class RunDirectoryCallback(Callback):
    """Hydra callback (conf/config.yaml ``hydra.callbacks``): what must happen before Hydra writes into a run folder.

    A single run's config is checked and its folder claimed before Hydra writes ``.hydra/`` and
    its log there, so a refused run changes nothing in a folder that holds another; `run` takes
    the claim over. A sweep (``-m``) into a folder that already holds runs is refused before its
    first job, unless ``overwrite=true``; each job still claims its own folder.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        with command_line_errors():
            check_run_config(config)
            hold(
                claim(
                    str(OmegaConf.select(config, "hydra.run.dir")),
                    overwrite=config.overwrite,
                    resume=bool(config.get("resume", False)),
                )
            )

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        left = take_held(str(OmegaConf.select(config, "hydra.run.dir")))  # the job never ran to take it
        if left is not None:
            left.release()

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        with command_line_errors():
            sweep = Path(str(OmegaConf.select(config, "hydra.sweep.dir")))
            held = runs_under(sweep)
            if held and not config.overwrite:
                raise MetricLearnError(
                    f"sweep directory {str(sweep)!r} already holds {len(held)} run(s) (e.g. {str(held[0])!r}); "
                    "pass overwrite=true to replace them, or choose another hydra.sweep.dir"
                )
