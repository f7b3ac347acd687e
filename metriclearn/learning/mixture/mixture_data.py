"""`MixtureData`: what a mixture is fitted to, each participant's own answer counts on one set of questions.

>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> data = MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"))
>>> data.counts.shape, data.participants, data.answers
(torch.Size([23, 18, 4]), 23.0, 414.0)
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import torch

from metriclearn import robots
from metriclearn.data import PreferenceDataset
from metriclearn.errors import MetricLearnError

__all__ = ["MixtureData"]


@dataclass(frozen=True)
class MixtureData:
    """Questions start (n, d), choices (n, m, d); `counts` (P, n, m), participant p's answer counts;
    `multiplicity` (P,) how many times each counts (a resample of participants repeats some);
    `participant_ids` (P,); `continuous` (d,) the wrapped joints. Every participant has answers."""

    start: torch.Tensor
    choices: torch.Tensor
    counts: torch.Tensor
    multiplicity: torch.Tensor
    participant_ids: tuple[str, ...]
    continuous: tuple[bool, ...]

    def __post_init__(self) -> None:
        n, m, d = self.choices.shape
        p = len(self.participant_ids)
        if self.start.shape != (n, d) or self.counts.shape != (p, n, m) or self.multiplicity.shape != (p,):
            raise MetricLearnError(
                f"MixtureData: start {tuple(self.start.shape)}, choices {tuple(self.choices.shape)}, counts "
                f"{tuple(self.counts.shape)}, multiplicity {tuple(self.multiplicity.shape)} for {p} participants; "
                f"expected (n, d), (n, m, d), (P, n, m), (P,) with P = {p}"
            )
        silent = [who for who, total in zip(self.participant_ids, self.counts.sum((1, 2)).tolist()) if total <= 0]
        if silent or len(self.continuous) != d or not bool((self.multiplicity > 0).all()):
            raise MetricLearnError(
                f"MixtureData: participants without answers {silent}, multiplicity {self.multiplicity.tolist()}, "
                f"continuous {list(self.continuous)}; expected answers from everyone, multiplicities > 0, {d} flags"
            )

    @classmethod
    def of(cls, dataset: PreferenceDataset) -> MixtureData:
        """The participants of `dataset` with answers on its questions (each as often as its selection lists them)."""
        if not isinstance(dataset, PreferenceDataset):
            raise MetricLearnError(
                f"fit_mixture expects a PreferenceDataset or a MixtureData, got {type(dataset).__name__}; "
                "e.g. PreferenceDataset(load_dataset(path), criterion, task)"
            )
        ids = dataset.participant_ids
        times = Counter(ids if dataset.participants is None else dataset.participants)
        keep = [p for p, who in enumerate(ids) if times[who] > 0 and float(dataset.participant_counts[p].sum()) > 0]
        batch = dataset.batch()
        return cls(
            start=batch["start"],
            choices=batch["choices"],
            counts=dataset.participant_counts[keep],
            multiplicity=torch.tensor([float(times[ids[p]]) for p in keep], dtype=torch.float64),
            participant_ids=tuple(ids[p] for p in keep),
            continuous=tuple(robots.load(dataset.robot_name).continuous.tolist()),
        )

    @property
    def dof(self) -> int:
        return self.start.shape[-1]

    @property
    def participants(self) -> float:
        """The number of participants, repeats counted: sum of `multiplicity`."""
        return float(self.multiplicity.sum())

    @property
    def answers(self) -> float:
        """The number of answers, repeats counted."""
        return float((self.multiplicity * self.counts.sum((1, 2))).sum())
