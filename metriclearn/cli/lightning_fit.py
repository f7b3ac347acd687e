"""The Lightning side of a `metriclearn-train` run: the Trainer from the ``trainer`` config, quiet, and the fit.

Lightning is imported by the run (`metriclearn.cli.train`), not here, so a bad config key or
folder is reported without it; the functions take the imported package as ``L``.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from metriclearn.errors import MetricLearnError
from metriclearn.learning.durable_files import write_atomic
from metriclearn.learning.run_directory import CHECKPOINT_FILE

if TYPE_CHECKING:
    from metriclearn.learning.lightning.datamodule import PreferenceDataModule

__all__ = ["fit_with_lightning", "lightning_trainer", "quiet_lightning"]


def fit_with_lightning(
    L: Any, cfg: DictConfig, learner: Any, datamodule: PreferenceDataModule, output_dir: Path
) -> Any:
    """The Lightning fit (`L`: the lightning package) of `learner` to the data, with the configured logger and trainer;
    writes the checkpoint (atomically) and returns the trainer."""
    from metriclearn.cli.tensorboard_summary import TensorBoardSummary

    logger = instantiate(cfg.logger, save_dir=str(output_dir)) if cfg.get("logger") else False
    trainer_args = OmegaConf.to_container(cfg.trainer, resolve=True)
    if datamodule.val_dataset is None:
        trainer_args.setdefault("limit_val_batches", 0)  # no validation questions: skip the (empty) loop
    with quiet_lightning():
        trainer = lightning_trainer(
            L, trainer_args, logger=logger, callbacks=[TensorBoardSummary()], default_root_dir=str(output_dir)
        )
        trainer.fit(learner, datamodule=datamodule)
        write_atomic(output_dir / CHECKPOINT_FILE, lambda path: trainer.save_checkpoint(path, weights_only=True))
    return trainer


@contextlib.contextmanager
def quiet_lightning() -> Iterator[None]:
    """Hide Lightning's per-run banner (accelerator lines, tips) and a deprecation raised inside Lightning
    itself (torch 2.13's pytree LeafSpec), so a 48-run sweep prints results, not boilerplate."""
    banner = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    level = banner.level
    banner.setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
            yield
    finally:
        banner.setLevel(level)


# the trainer keys that choose the hardware: named when Lightning's refusal names no key
_HARDWARE_KEYS = ("accelerator", "devices", "strategy")


def lightning_trainer(L: Any, trainer_args: dict[str, Any], **fixed: Any) -> Any:
    """``L.Trainer(**trainer_args, **fixed)``; a ``trainer`` value that Lightning refuses is a MetricLearnError.

    The Trainer checks its arguments when it is built: an unknown accelerator or strategy, an
    accelerator or devices this machine lacks, a strategy's missing package. Its message says
    what it accepts; the error names the ``trainer`` keys it mentions (the hardware keys when it
    names none), e.g. ``trainer.accelerator='nonsense'; expected values lightning.Trainer accepts
    on this machine (You selected an invalid accelerator name: ...)``.
    """
    from lightning.fabric.utilities.exceptions import MisconfigurationException

    try:
        return L.Trainer(**trainer_args, **fixed)
    except MetricLearnError:
        raise
    except (ValueError, TypeError, ImportError, MisconfigurationException) as exc:
        reason = " ".join(str(exc).split())
        named = [key for key in trainer_args if key in reason.lower()] or [
            key for key in _HARDWARE_KEYS if key in trainer_args
        ]
        values = ", ".join(f"trainer.{key}={trainer_args[key]!r}" for key in named)
        raise MetricLearnError(
            f"{values}; expected values lightning.Trainer accepts on this machine ({reason})"
        ) from exc
