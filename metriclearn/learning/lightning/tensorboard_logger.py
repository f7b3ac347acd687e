"""`TensorBoardLogger`: Lightning's TensorBoard logger, writing the scalars of one `log_metrics` call as one event.

`MetricLearner` logs about 15 scalars at every solver iteration. Lightning's logger writes
each scalar as an event of its own, which tensorboard's writer frames and checksums in pure
Python, one by one; one event per call holding all of them does that work once. TensorBoard
reads both forms alike: the same tags, steps and float32 values. Everything else (hparams,
images, the run folder) is Lightning's.

>>> import tempfile
>>> from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
>>> with tempfile.TemporaryDirectory() as folder:
...     logger = TensorBoardLogger(folder, name="", version="")
...     logger.log_metrics({"train/kl": 2.5, "epoch": 0}, step=3)
...     logger.finalize("success")
...     events = EventAccumulator(folder)
...     _ = events.Reload()
>>> [(e.step, e.value) for e in events.Scalars("train/kl")], sorted(events.Tags()["scalars"])
([(3, 2.5)], ['epoch', 'train/kl'])
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from lightning.fabric.utilities.logger import _add_prefix
from lightning.pytorch.loggers import TensorBoardLogger as LightningTensorBoardLogger
from lightning.pytorch.utilities import rank_zero_only
from tensorboard.compat.proto.summary_pb2 import Summary

__all__ = ["TensorBoardLogger"]


class TensorBoardLogger(LightningTensorBoardLogger):
    """`lightning.pytorch.loggers.TensorBoardLogger` whose `log_metrics` writes one event per call.

    Metric values are numbers or 0-d tensors (stored as float32, as Lightning's add_scalar does).
    """

    @rank_zero_only
    def log_metrics(self, metrics: Mapping[str, float | torch.Tensor], step: int | None = None) -> None:
        metrics = _add_prefix(metrics, self._prefix, self.LOGGER_JOIN_CHAR)
        if not metrics:
            return
        summary = Summary(value=[Summary.Value(tag=tag, simple_value=float(value)) for tag, value in metrics.items()])
        # the SummaryWriter's own file writer, as Lightning's log_hyperparams uses it
        self.experiment._get_file_writer().add_summary(summary, step)
