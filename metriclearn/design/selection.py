"""`select`: k questions from a candidate pool by a named criterion, in the dataset's question format.

`CRITERIA` maps a name to its criterion's `choose(problem, k, generator)`: ``random`` (the paper's
design), ``d_optimal`` (`metriclearn.design.d_optimal`) and ``information_gain``
(`metriclearn.design.information_gain`). The prior says what is believed about each task's metric
before the answers:

- a metric family name (`metriclearn.model.metrics.METRICS`): the Euclidean metric I/sqrt(d), the
  family's parameters 0, with information_gain's samples N(0, prior_sd^2) in that family's
  parameters (``euclidean`` has none, so it has no samples to tell questions apart);
- a pilot dataset (`PreferenceData` of the same robot): per task, the Laplace approximation at the
  fit of its answers (`metriclearn.design.laplace`);
- a mapping task -> posterior (`metriclearn.design.posterior`), e.g. bootstrap replicates.

Every pool passes the generator's filters again first (`metriclearn.design.pool.check_pool`).

>>> from metriclearn import robots
>>> from metriclearn.design.pool import draw_pool
>>> pool = draw_pool(robots.load("planar3"), n_contraction=3, n_expansion=0, seed=0)
>>> select(pool, "d_optimal", 2, prior="euclidean")["question_id"].tolist()
[0, 1]
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import pandas as pd
import torch

from metriclearn.data import PreferenceData
from metriclearn.design import d_optimal, information_gain, random_design
from metriclearn.design.design_problem import DesignOptions, DesignProblem
from metriclearn.design.laplace import pilot_posteriors
from metriclearn.design.pool import Pool, check_pool
from metriclearn.design.posterior import ParameterGaussian, Posterior
from metriclearn.errors import MetricLearnError
from metriclearn.model.metrics import METRICS
from metriclearn.simulation.paper_tables import PAPER_FAMILY

__all__ = ["CRITERIA", "Prior", "choose", "prior_record", "select"]

CRITERIA: dict[str, Callable[[DesignProblem, int, torch.Generator], list[int]]] = {
    "random": random_design.choose,
    "d_optimal": d_optimal.choose,
    "information_gain": information_gain.choose,
}
DEFAULT_OPTIONS = DesignOptions()
#: A family name, a pilot dataset, or task -> posterior.
Prior = str | PreferenceData | Mapping[str, Posterior]


def _family_posteriors(name: str, dof: int, options: DesignOptions, criterion: str) -> dict[str, Posterior]:
    if name not in METRICS:
        raise MetricLearnError(
            f"prior {name!r} is not a metric family; expected one of {sorted(METRICS)}, a pilot dataset "
            "(load_dataset) or a mapping task -> posterior"
        )
    posterior = ParameterGaussian.around_euclidean(name, dof, options.prior_sd, options.normalization)
    if criterion == "information_gain" and posterior.mean.numel() == 0:
        raise MetricLearnError(
            f"prior {name!r} has no parameters to vary: every sample is I/sqrt(d) and every question's information "
            f"gain is 0; use prior {sorted(set(METRICS) - {name})} or a pilot dataset"
        )
    return {"contraction": posterior, "expansion": posterior}


def _posteriors(pool: Pool, prior: Prior, family: str, options: DesignOptions, criterion: str) -> dict[str, Posterior]:
    """task -> posterior for every task of the pool."""
    robot = pool.robot
    if isinstance(prior, str):
        posteriors = _family_posteriors(prior, robot.dof, options, criterion)
    elif isinstance(prior, PreferenceData):
        if prior.robot != robot.name:
            raise MetricLearnError(
                f"pilot dataset {str(prior.path)!r} is of robot {prior.robot!r}, the pool of robot {robot.name!r}; "
                f"expected a pilot of {robot.name!r}"
            )
        posteriors = pilot_posteriors(prior, family)
    elif isinstance(prior, Mapping):
        posteriors = dict(prior)
    else:
        raise MetricLearnError(
            f"prior {prior!r}; expected a metric family name, a pilot dataset (load_dataset) or task -> posterior"
        )
    missing = sorted(set(pool.tasks) - set(posteriors))
    if missing:
        raise MetricLearnError(
            f"the prior has no posterior for task(s) {missing} of the pool; it has {sorted(posteriors)}"
        )
    return posteriors


def prior_record(prior: Prior, options: DesignOptions) -> dict[str, Any]:
    """What metadata.yaml records of a prior."""
    if isinstance(prior, str):
        return {"kind": "family", "family": prior, "center": "I/sqrt(d)", "prior_sd": options.prior_sd}
    if isinstance(prior, PreferenceData):
        return {"kind": "pilot", "dataset": str(prior.path), "criterion": prior.criteria[0], "posterior": "laplace"}
    return {"kind": "samples", "tasks": sorted(prior)}


def _check_request(pool: Pool, criterion: str, k: int) -> None:
    if criterion not in CRITERIA:
        raise MetricLearnError(f"unknown design criterion {criterion!r}; expected one of {sorted(CRITERIA)}")
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise MetricLearnError(f"k={k!r}; expected the number of questions to select, an integer >= 1")
    if k > len(pool):
        raise MetricLearnError(
            f"k={k} questions asked of a pool of {len(pool)} candidates; expected k <= {len(pool)} (draw a larger pool)"
        )


def choose(
    pool: Pool,
    criterion: str,
    k: int,
    prior: Prior = "euclidean",
    seed: int = 0,
    options: DesignOptions = DEFAULT_OPTIONS,
    asked: torch.Tensor | None = None,
) -> list[int]:
    """The pool rows of the k selected questions, in the order the criterion chose them; `asked` (len(pool),): how
    often each row has been asked already, in units of one selected question (`DesignProblem.asked`)."""
    _check_request(pool, criterion, k)
    if asked is not None and (asked.shape != (len(pool),) or bool((asked < 0).any())):
        raise MetricLearnError(
            f"asked of shape {tuple(asked.shape)}; expected non-negative counts per pool row, ({len(pool)},)"
        )
    check_pool(pool)
    family = options.family or PAPER_FAMILY[pool.robot.name]
    _, starts, choices = pool.tensors()
    problem = DesignProblem(
        starts,
        choices,
        pool.tasks,
        pool.robot.continuous.tolist(),
        family,
        options,
        _posteriors(pool, prior, family, options, criterion),
        None if asked is None else asked.to(torch.float64),
    )
    return CRITERIA[criterion](problem, k, torch.Generator().manual_seed(seed))


def select(
    pool: Pool,
    criterion: str,
    k: int,
    prior: Prior = "euclidean",
    seed: int = 0,
    options: DesignOptions = DEFAULT_OPTIONS,
) -> pd.DataFrame:
    """The k selected questions in the questions.csv schema, ids 0..k-1 in the order chosen (`choose`)."""
    rows = choose(pool, criterion, k, prior, seed, options)
    chosen = pool.questions.iloc[rows].reset_index(drop=True)
    return chosen.assign(question_id=pd.Series(range(len(rows)), dtype="int64"))
