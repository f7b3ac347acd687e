"""Preference data: the on-disk format, its validation, PyTorch Datasets and a LightningDataModule.

>>> from metriclearn.data import load_dataset, PreferenceDataset
>>> data = load_dataset("datasets/planar3_sim")
>>> PreferenceDataset(data, "closeness", "expansion").batch()["choices"].shape
torch.Size([18, 4, 3])
"""

from metriclearn.data.datamodule import PreferenceDataModule, split_questions
from metriclearn.data.dataset import PreferenceDataset, collate_questions
from metriclearn.data.format import TARGET_TOLERANCE, TASKS, question_columns, questions_frame
from metriclearn.data.io import PreferenceData, load_dataset, write_dataset

__all__ = [
    "PreferenceData",
    "PreferenceDataModule",
    "PreferenceDataset",
    "TARGET_TOLERANCE",
    "TASKS",
    "collate_questions",
    "load_dataset",
    "question_columns",
    "questions_frame",
    "split_questions",
    "write_dataset",
]
