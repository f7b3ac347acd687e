"""`PreferenceDataModule`: a dataset folder as seeded question splits and full-batch loaders.

The paper fits the metric on all questions of a (criterion, task) at once, so every loader
yields a single batch holding its whole split.

>>> dm = PreferenceDataModule("datasets/planar3_sim", "naturalness", "contraction", folds=6, fold=0)
>>> len(dm.train_questions), len(dm.val_questions)
(15, 3)
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
from torch.utils.data import DataLoader

from metriclearn.data.dataset import PreferenceDataset, collate_questions
from metriclearn.data.io import load_dataset
from metriclearn.data.split import split_questions
from metriclearn.errors import MetricLearnError

__all__ = ["PreferenceDataModule"]


class PreferenceDataModule(L.LightningDataModule):
    """Train/validation splits of one criterion (and task) of a dataset folder, by question.

    Args:
        path: the dataset folder.
        criterion, task: as for `PreferenceDataset`.
        val_fraction, folds, fold, seed: as for `split_questions`.

    Attributes: `data` (PreferenceData), `robot_name`, `train_questions`, `val_questions`,
    `train_dataset`, `val_dataset` (None without validation questions).
    """

    def __init__(
        self,
        path: str | Path,
        criterion: str,
        task: str | None = None,
        val_fraction: float = 0.0,
        folds: int | None = None,
        fold: int | None = None,
        seed: int = 0,
    ):
        path = str(path)  # plain types in hparams keep checkpoints loadable with weights_only=True
        super().__init__()
        self.save_hyperparameters()
        self.data = load_dataset(path)
        self.robot_name = self.data.robot
        every = PreferenceDataset(self.data, criterion, task)
        if not len(every):
            present = sorted(set(self.data.questions["task"]))
            raise MetricLearnError(f"{path} has no {task} questions; expected task in {present}")
        self.train_questions, self.val_questions = split_questions(every.question_ids, val_fraction, folds, fold, seed)
        self.train_dataset = PreferenceDataset(self.data, criterion, task, self.train_questions)
        self.val_dataset = None
        if self.val_questions:
            self.val_dataset = PreferenceDataset(self.data, criterion, task, self.val_questions)

    @staticmethod
    def _loader(dataset: PreferenceDataset) -> DataLoader:
        return DataLoader(dataset, batch_size=len(dataset), shuffle=False, collate_fn=collate_questions)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_dataset)

    def val_dataloader(self) -> DataLoader | list:
        # Lightning skips validation for an empty list of loaders.
        return [] if self.val_dataset is None else self._loader(self.val_dataset)
