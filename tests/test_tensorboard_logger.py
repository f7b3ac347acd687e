"""TensorBoardLogger writes the scalars of one log_metrics call as one event, as TensorBoard reads Lightning's."""

from __future__ import annotations

import glob

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from metriclearn.learning.lightning.tensorboard_logger import TensorBoardLogger


def test_one_event_per_call_with_every_scalar_prefix_and_step(tmp_path):
    logger = TensorBoardLogger(tmp_path, name="", version="", prefix="fit")
    logger.log_metrics({"train/kl": torch.tensor(2.5, dtype=torch.float64), "epoch": 0}, step=0)
    logger.log_metrics({"train/kl": 1.25, "epoch": 1}, step=7)
    logger.log_metrics({}, step=8)  # nothing to write: no event
    logger.finalize("success")
    [events] = glob.glob(str(tmp_path / "events.out.tfevents.*"))
    accumulator = EventAccumulator(events)
    accumulator.Reload()
    assert sorted(accumulator.Tags()["scalars"]) == ["fit-epoch", "fit-train/kl"]
    assert [(e.step, e.value) for e in accumulator.Scalars("fit-train/kl")] == [(0, 2.5), (7, 1.25)]
    assert [e.value for e in accumulator.Scalars("fit-epoch")] == [0.0, 1.0]
    # one event per call: both tags of a call share its wall time
    assert [e.wall_time for e in accumulator.Scalars("fit-epoch")] == [
        e.wall_time for e in accumulator.Scalars("fit-train/kl")
    ]
    with pytest.raises(ValueError, match="high"):  # a value that is not a number is an error, not dropped
        logger.log_metrics({"train/kl": "high"}, step=9)
