"""Preference data: the on-disk format, its validation and PyTorch Datasets.

Inside: `load_dataset` / `write_dataset` (a dataset folder of questions.csv, responses.csv and
metadata.yaml, validated both ways, as a `PreferenceData`), the format's names (`TASKS`,
`TARGET_TOLERANCE`, `question_columns`, `questions_frame`), `PreferenceDataset` (one item per
question: start, choices, answer frequencies for one criterion) with `collate_questions`,
and `split_questions` (seeded train/validation splits by question). The LightningDataModule over
them is `metriclearn.learning.lightning.PreferenceDataModule`: this package needs no Lightning.

>>> from metriclearn.data import load_dataset, PreferenceDataset
>>> data = load_dataset("datasets/planar3_sim")
>>> PreferenceDataset(data, "closeness", "expansion").batch()["choices"].shape
torch.Size([18, 4, 3])
"""

from metriclearn.data.dataset import PreferenceDataset, collate_questions
from metriclearn.data.format import TARGET_TOLERANCE, TASKS, question_columns, questions_frame
from metriclearn.data.io import PreferenceData, load_dataset, write_dataset
from metriclearn.data.split import split_questions

__all__ = [
    "PreferenceData",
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
