"""The paper's multiple-choice questions: a start, an end-effector target and m feasible choices (`generate`).

The generator and its filters live in `metriclearn.questions.generator`; this package re-exports them.

>>> from metriclearn import questions, robots
>>> list(questions.generate(robots.load("planar3"), n_contraction=1, n_expansion=0, m=4, seed=0, progress=False)["task"])
['contraction']
"""

from metriclearn.questions.generator import (
    QUERY_SETTINGS,
    SAMPLERS,
    QuerySettings,
    Question,
    admissible,
    collision_rule,
    feasible_set,
    fits_task,
    generate,
    make_question,
    spread_choices,
    target_distances,
    valid_pose,
)

__all__ = [
    "QUERY_SETTINGS",
    "SAMPLERS",
    "Question",
    "QuerySettings",
    "admissible",
    "collision_rule",
    "feasible_set",
    "fits_task",
    "generate",
    "make_question",
    "spread_choices",
    "target_distances",
    "valid_pose",
]
