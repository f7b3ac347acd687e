"""What the active-design studies say: answers to the target and alignment at the budget, with 95% intervals.

`recorded_scenarios` gives the two ways a benchmark simulates a shipped dataset's cell: its
recorded simulation (beta, lapse, participant variation and Euclidean-minded share of its
metadata.yaml; fitted with the mixture) and the paper's own model as a control (everyone the
planted metric, beta 1, no lapse; fitted with the paper's model). `summarize` reduces the studies
of one design: the mean answers to the target (censored studies counted at the budget, so the
mean is a lower bound where any is censored) with a percentile-bootstrap 95% interval over the
studies, and the mean alignment at the budget with its interval. `ratio` is random's mean answers
over another design's, with the bootstrap interval of that ratio (studies resampled within each
design).

>>> import numpy as np
>>> ratio(np.array([40.0, 60.0]), np.array([20.0, 30.0]), budget=100, seed=0)[0]
2.0
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from metriclearn.evaluation.active_study import Scenario
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.simulation.simulate import ParticipantVariation

__all__ = ["BOOTSTRAP", "ratio", "recorded_scenarios", "summarize"]

#: Bootstrap resamples of the studies behind each interval.
BOOTSTRAP = 2000


def recorded_scenarios(metadata: Mapping[str, Any], criterion: str, task: str) -> list[Scenario]:
    """[the dataset's recorded simulation (mixture fit), the paper's model as a control (paper's fit)]."""
    settings = recorded_simulation(metadata, criterion, task)
    variation = ParticipantVariation(settings["cost_log_sd"], settings["correlation_df"], settings["euclidean_share"])
    return [
        Scenario("recorded", settings["beta"], settings["lapse"], variation, mixture=True),
        Scenario("control", 1.0, 0.0, ParticipantVariation(), mixture=False),
    ]


def _censored(needed: np.ndarray, budget: int) -> np.ndarray:
    return np.where(np.isnan(needed), float(budget), needed)


def _interval(values: np.ndarray, generator: np.random.Generator) -> tuple[float, float]:
    means = values[generator.integers(0, len(values), (BOOTSTRAP, len(values)))].mean(-1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def summarize(needed: np.ndarray, final: np.ndarray, budget: int, seed: int = 0) -> dict[str, float]:
    """needed (S,) answers to the target per study (NaN: not reached), final (S,) alignment at the budget."""
    generator = np.random.default_rng(seed)
    counted = _censored(needed, budget)
    low, high = _interval(counted, generator)
    final_low, final_high = _interval(final, generator)
    return {
        "answers_mean": float(counted.mean()),
        "answers_low": low,
        "answers_high": high,
        "censored": int(np.isnan(needed).sum()),
        "alignment_mean": float(final.mean()),
        "alignment_low": final_low,
        "alignment_high": final_high,
    }


def ratio(random: np.ndarray, other: np.ndarray, budget: int, seed: int = 0) -> tuple[float, float, float]:
    """(mean answers of random / of other, bootstrap 2.5% and 97.5% percentiles); censored at the budget."""
    a, b = _censored(random, budget), _censored(other, budget)
    generator = np.random.default_rng(seed)
    ra = a[generator.integers(0, len(a), (BOOTSTRAP, len(a)))].mean(-1)
    rb = b[generator.integers(0, len(b), (BOOTSTRAP, len(b)))].mean(-1)
    low, high = np.percentile(ra / rb, [2.5, 97.5])
    return float(a.mean() / b.mean()), float(low), float(high)
