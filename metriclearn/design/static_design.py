"""A static design: a question set chosen from a pool per task, and what metadata.yaml records of it.

Each task's questions are chosen among the pool's candidates of that task (`select` on the
task's sub-pool), so a set keeps the paper's split (e.g. 18 contraction, 18 expansion questions);
the contraction questions come first and the ids run 0.. as the generator numbers them.
`scripts/make_dataset.py --design` writes such a set with simulated answers.

>>> from metriclearn import robots
>>> from metriclearn.design.pool import draw_pool
>>> pool = draw_pool(robots.load("planar3"), n_contraction=3, n_expansion=2, seed=0)
>>> questions, record = design_questions(pool, "d_optimal", {"contraction": 2, "expansion": 1}, prior="euclidean")
>>> questions["task"].tolist(), record["criterion"], record["pool"]["size"]
(['contraction', 'contraction', 'expansion'], 'd_optimal', 5)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, replace
from typing import Any

import pandas as pd

from metriclearn.data import TASKS
from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.pool import Pool
from metriclearn.design.selection import DEFAULT_OPTIONS, Prior, choose, prior_record

__all__ = ["design_questions"]


def design_questions(
    pool: Pool,
    criterion: str,
    counts: Mapping[str, int],
    prior: Prior = "euclidean",
    seed: int = 0,
    options: DesignOptions = DEFAULT_OPTIONS,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """counts[task] questions of each task chosen by `criterion`: (questions in the questions.csv schema, the record
    of the design for metadata.yaml: criterion, seed, options, prior, pool and the chosen pool rows per task)."""
    parts, rows_of = [], {}
    for task in TASKS:
        if not counts.get(task):
            continue
        positions = [i for i, t in enumerate(pool.tasks) if t == task]
        sub_pool = replace(pool, questions=pool.questions.iloc[positions].reset_index(drop=True))
        rows = choose(sub_pool, criterion, counts[task], prior, seed, options)
        rows_of[task] = [positions[r] for r in rows]
        parts.append(pool.questions.iloc[rows_of[task]])
    questions = pd.concat(parts, ignore_index=True)
    questions["question_id"] = pd.Series(range(len(questions)), dtype="int64")
    record = {
        "criterion": criterion,
        "selector": "metriclearn.design.selection.choose",
        "seed": seed,
        "options": asdict(options),
        "prior": prior_record(prior, options),
        "pool": pool.record(),
        "pool_rows": rows_of,
    }
    return questions, record
