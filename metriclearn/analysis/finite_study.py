"""Finite studies of the start-dependence experiment: visual-similarity questions answered by N sampled participants.

`metriclearn.analysis.start_dependence` gives the exact choice probabilities of participants
who judge visual similarity by how far the arm's link points move (infinitely many of them).
A real study has few: here each question is answered by `participants` people, each picking
one choice from the exact probabilities (a multinomial draw per question, seeded), so the answer
frequencies carry the sampling noise of a study of that size.

A study's size is the paper's jaco7 study (20 participants, each answering 36 questions per
criterion: `PAPER_PARTICIPANTS`, `PAPER_QUESTIONS`) times a factor k, grown one of two ways
(`Growth`):

- ``participants``: the same 36 questions, each answered by 20 k participants;
- ``questions``: k groups of 20 participants, each group answering its own 36 questions
  (36 k questions, each answered by 20), the same number of answers as above.

The questions' starts are spread evenly over the bands of shoulder yaw (`REGIONS`).

>>> study = finite_study(StudySize(6, 5), seed=0)
>>> study.start.shape, study.counts.sum(-1).tolist(), study.band.tolist()
(torch.Size([6, 7]), [5.0, 5.0, 5.0, 5.0, 5.0, 5.0], [0, 0, 1, 1, 2, 2])
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

import torch

from metriclearn import robots
from metriclearn.analysis.start_dependence import REGIONS, region_questions, visual_probabilities
from metriclearn.errors import MetricLearnError
from metriclearn.robots import Robot

__all__ = [
    "PAPER_PARTICIPANTS",
    "PAPER_QUESTIONS",
    "FiniteStudy",
    "Growth",
    "StudySize",
    "finite_study",
    "sample_counts",
    "study_size",
]

#: The paper's 7-DOF study: 20 participants, each answering 36 questions (18 contractions, 18 expansions) per criterion.
PAPER_PARTICIPANTS, PAPER_QUESTIONS = 20, 36


class Growth(enum.Enum):
    """How a study k times the paper's is made: k times the participants per question, or k times the questions."""

    PARTICIPANTS = "participants"
    QUESTIONS = "questions"


@dataclass(frozen=True)
class StudySize:
    """questions (spread over the bands) and participants answering each."""

    questions: int
    participants: int


def study_size(factor: int, growth: Growth) -> StudySize:
    """The paper's study (`PAPER_QUESTIONS` x `PAPER_PARTICIPANTS`) times `factor` (>= 1), grown by `growth`.

    >>> study_size(3, Growth.QUESTIONS), study_size(3, Growth.PARTICIPANTS)
    (StudySize(questions=108, participants=20), StudySize(questions=36, participants=60))
    """
    if factor < 1 or int(factor) != factor:
        raise MetricLearnError(f"study size factor {factor!r}; expected an integer >= 1 (1: the paper's study)")
    if growth is Growth.PARTICIPANTS:
        return StudySize(PAPER_QUESTIONS, PAPER_PARTICIPANTS * factor)
    return StudySize(PAPER_QUESTIONS * factor, PAPER_PARTICIPANTS)


def sample_counts(probs: torch.Tensor, participants: int, generator: torch.Generator) -> torch.Tensor:
    """How many of `participants` people picked each choice, each picking from probs (n, m): counts (n, m) float64.

    >>> p = torch.tensor([[1.0, 0.0], [0.0, 1.0]], dtype=torch.float64)
    >>> sample_counts(p, 3, torch.Generator().manual_seed(0)).tolist()
    [[3.0, 0.0], [0.0, 3.0]]
    """
    if participants < 1:
        raise MetricLearnError(f"participants={participants!r}; expected at least 1 per question")
    picks = torch.multinomial(probs, participants, replacement=True, generator=generator)  # (n, participants)
    return torch.nn.functional.one_hot(picks, probs.shape[-1]).sum(-2).to(torch.float64)


@dataclass(frozen=True)
class FiniteStudy:
    """start (n, d), choices (n, m, d), exact (n, m) the exact choice probabilities, counts (n, m) the sampled
    answers, band (n,) int64 the index of each start's band in `regions` (its names), continuous (d,) bool the
    robot's wrapped joints."""

    start: torch.Tensor
    choices: torch.Tensor
    exact: torch.Tensor
    counts: torch.Tensor
    band: torch.Tensor
    regions: tuple[str, ...]
    continuous: torch.Tensor

    @property
    def frequencies(self) -> torch.Tensor:
        """The answer frequencies (n, m): counts over the participants."""
        return self.counts / self.counts.sum(-1, keepdim=True)


def finite_study(
    size: StudySize,
    robot: Robot | str = "jaco7",
    regions: Mapping[str, tuple[int, float, float]] = REGIONS,
    m: int = 4,
    beta: float = 2.0,
    step: float = 0.6,
    seed: int = 0,
) -> FiniteStudy:
    """`size.questions` questions spread evenly over `regions` (the first bands take the remainder), answered by
    `size.participants` visual-similarity participants each (beta in 1/m^2, step in rad); seeded by `seed`."""
    robot = robots.load(robot) if isinstance(robot, str) else robot
    if size.questions < len(regions):
        raise MetricLearnError(f"questions={size.questions}; expected at least one per band ({len(regions)} bands)")
    generator = torch.Generator().manual_seed(seed)
    per_band = [size.questions // len(regions) + (k < size.questions % len(regions)) for k in range(len(regions))]
    made = [region_questions(robot, region, n, m, step, generator) for region, n in zip(regions.values(), per_band)]
    start = torch.cat([s for s, _ in made])
    choices = torch.cat([c for _, c in made])
    exact = visual_probabilities(robot, start, choices, beta)
    counts = sample_counts(exact, size.participants, generator)
    band = torch.arange(len(regions)).repeat_interleave(torch.tensor(per_band))
    return FiniteStudy(start, choices, exact, counts, band, tuple(regions), robot.continuous)
