"""`fit_learner`: a `MetricLearner` fitted under a quiet CPU Lightning Trainer, for the tests that train one."""

from __future__ import annotations

import warnings

import lightning as L
from lightning.pytorch.loggers import Logger

from metriclearn.learning.lightning.learner import MetricLearner

from simulated_datasets import single_thread


def fit_learner(
    learner: MetricLearner, data, max_epochs: int = 50, logger: Logger | bool = False, **trainer_args
) -> L.Trainer:
    """Fit on a data module or a DataLoader of training batches (one solver iteration per epoch), one thread; no
    logger unless `logger` is given."""
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=max_epochs,
        logger=logger,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
        deterministic=True,
        **trainer_args,
    )
    with warnings.catch_warnings(), single_thread():
        warnings.filterwarnings("ignore", message=".*LeafSpec.*")
        trainer.fit(
            learner,
            **({"datamodule": data} if isinstance(data, L.LightningDataModule) else {"train_dataloaders": data}),
        )
    return trainer
