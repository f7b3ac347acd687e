"""`PreferenceDataModule`: a dataset folder as seeded question splits and full-batch loaders.

The paper fits the metric on all questions of a (criterion, task) at once, so every loader
yields a single batch holding its whole split.

>>> dm = PreferenceDataModule("datasets/planar3_sim", "naturalness", "contraction", folds=6, fold=0)
>>> len(dm.train_questions), len(dm.val_questions)
(15, 3)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DataLoader

from metriclearn.data.dataset import PreferenceDataset, collate_questions
from metriclearn.data.io import load_dataset
from metriclearn.errors import MetricLearnError

__all__ = ["PreferenceDataModule", "split_questions"]


def split_questions(
    question_ids: Sequence[int],
    val_fraction: float = 0.0,
    folds: int | None = None,
    fold: int | None = None,
    seed: int = 0,
) -> tuple[list[int], list[int]]:
    """Split question ids into (train, val), each sorted, from a seeded permutation.

    With `folds`, the permutation is cut into `folds` near-equal parts and part `fold` is the
    validation set (k-fold; folds = n gives leave-one-question-out). Otherwise the first
    round(val_fraction * n) of the permutation are the validation set (none for 0).

    >>> split_questions(range(10), folds=5, fold=0, seed=0)[1]
    [1, 4]
    """
    ids = [int(q) for q in question_ids]
    n = len(ids)
    if not 0.0 <= val_fraction < 1.0 or not math.isfinite(val_fraction):
        raise MetricLearnError(f"val_fraction={val_fraction!r}; expected a number in [0, 1)")
    if folds is None:
        if fold is not None:
            raise MetricLearnError(f"fold={fold!r} given without folds; set folds=k as well")
        n_val = round(val_fraction * n)
        if val_fraction > 0 and not 1 <= n_val <= n - 1:
            raise MetricLearnError(
                f"val_fraction={val_fraction!r} of {n} questions gives {n_val} validation questions; "
                "expected at least 1 and fewer than all"
            )
    else:
        if val_fraction != 0.0:
            raise MetricLearnError(f"folds={folds!r} and val_fraction={val_fraction!r} both given; use one of them")
        if not isinstance(folds, int) or not 2 <= folds <= n:
            raise MetricLearnError(f"folds={folds!r}; expected an integer in 2..{n} (the number of questions)")
        if not isinstance(fold, int) or not 0 <= fold < folds:
            raise MetricLearnError(f"fold={fold!r}; expected an integer in 0..{folds - 1} with folds={folds}")
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed)).tolist()
    if folds is None:
        val_positions = order[:n_val]
    else:
        val_positions = torch.tensor_split(torch.tensor(order), folds)[fold].tolist()
    val = {ids[p] for p in val_positions}
    return sorted(q for q in ids if q not in val), sorted(val)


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
