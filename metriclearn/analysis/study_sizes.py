"""The start-dependence comparison over study sizes: constant, per-band and conditional metrics on finite studies.

For each study size (the paper's jaco7 study times a factor, grown by participants or by
questions: `metriclearn.analysis.finite_study`) and each of `draws` independent draws (new
questions, new participants' answers, seeded by (seed, factor, draw)), the models of
`metriclearn.analysis.start_models` are fitted and scored on folds of the study's questions.
`SizeComparison.scores` has one row per (factor, draw, model), `correlations` one per
(factor, draw, model, where, yaw); `metriclearn.analysis.size_verdict` turns them into paired
intervals over the draws and the verdict.

>>> run = SizeSettings(factors=(1,), draws=1, family="diagonal")
>>> result = compare_sizes(run, progress=False)
>>> result.scores[["factor", "draw", "model", "questions"]].values.tolist()
[[1, 0, 'constant', 36], [1, 0, 'per-band', 36]]
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.analysis.finite_study import Growth, finite_study, study_size
from metriclearn.analysis.start_models import ConditionalFitter, heldout_scores
from metriclearn.errors import MetricLearnError

__all__ = ["SizeComparison", "SizeSettings", "compare_sizes"]


@dataclass(frozen=True)
class SizeSettings:
    """factors: study sizes as multiples of the paper's; growth: more participants per question or more questions;
    draws: independent studies per size; folds: of the questions; family: of the constants; m, beta (1/m^2),
    step (rad): the questions and participants of `finite_study`; seed."""

    factors: tuple[int, ...] = (1, 3, 10, 30)
    growth: Growth = Growth.QUESTIONS
    draws: int = 5
    folds: int = 2
    family: str = "full"
    m: int = 4
    beta: float = 2.0
    step: float = 0.6
    seed: int = 0


@dataclass(frozen=True)
class SizeComparison:
    """scores: factor, participants, draw and `HeldOut.scores`' columns; correlations: factor, draw and
    `HeldOut.correlations`' columns."""

    scores: pd.DataFrame
    correlations: pd.DataFrame


def compare_sizes(
    settings: SizeSettings, conditional: ConditionalFitter | None = None, progress: bool = True
) -> SizeComparison:
    """Every (factor, draw) of `settings`: a finite study, its models fitted and scored by folds (a tqdm bar)."""
    if settings.draws < 1 or not settings.factors:
        raise MetricLearnError(f"draws={settings.draws}, factors={settings.factors}; expected draws >= 1, a factor")
    robot = robots.load("jaco7")
    scores, correlations = [], []
    cells = [(factor, draw) for factor in settings.factors for draw in range(settings.draws)]
    for factor, draw in tqdm(cells, desc="start dependence by study size", disable=not progress, unit="study"):
        size = study_size(factor, settings.growth)
        seed = settings.seed * 1_000_003 + factor * 1_009 + draw
        study = finite_study(size, robot, m=settings.m, beta=settings.beta, step=settings.step, seed=seed)
        heldout = heldout_scores(study, settings.folds, settings.family, conditional)
        key = {"factor": factor, "participants": size.participants, "draw": draw}
        scores.append(heldout.scores.assign(**key))
        correlations.append(heldout.correlations.assign(factor=factor, draw=draw))
    return SizeComparison(pd.concat(scores, ignore_index=True), pd.concat(correlations, ignore_index=True))
