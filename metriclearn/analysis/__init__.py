"""What a metric does to the robot's choices: the paper's Section III ("The Effect of the Metric"), measured.

Inside:

- `families`: named metric families (``cheap_elbow:10``, ``expensive_shoulder:10``,
  ``positive_shoulder_wrist:0.9``, ``euclidean``; `named_metric`, `FAMILIES`), the joints behind
  the paper's shoulder/elbow/wrist (`JOINT_ROLES`), learned metrics (`from_checkpoint`) and given
  matrices (`from_matrix`);
- `draws`: seeded contraction and expansion problems as `metriclearn.questions.generator` defines the tasks
  (`draw_task`);
- `measures`: per problem, displacement, distances between solutions, elbow-branch changes,
  near ties, jumps under a perturbed start, distinct solutions (collapse);
- `effects`: all of them per (metric, task, draw) (`measure_effects`) and their means with
  Student-t intervals over the draws (`summarize`, from `intervals`);
- `claims`: the paper's claims next to the measurement, judged by stated rules (`judge_claims`);
- `start_dependence`: the 7-DOF experiment behind the paper's Fig. "constantproblems": the best
  constant metric of one band of shoulder-yaw starts against another's, and the held-out KL a
  band loses with another's or one pooled metric (`start_dependence`, `summary_table`);
- `effect_tables`: the Section III tables written to a folder (`write_effect_tables`, the
  command line ``scripts/metric_effects.py``; docs/analysis.md);
- `bookshelf_goals`: the Euclidean and a metric's collision-free goals for a book of the
  bookshelf, from the start where they differ most (``scripts/goal_figure.py``).

Importing this package loads neither matplotlib, Lightning nor Hydra (link points come from the robot's pytorch-kinematics
chain, which loads matplotlib on first use, as everywhere in metriclearn); `import metriclearn`
does not import it.

>>> from metriclearn import robots
>>> from metriclearn.analysis import EffectSettings, measure_effects, named_metric, summarize
>>> arm = robots.load("planar3")
>>> per_draw = measure_effects(arm, [named_metric(arm, "cheap_shoulder")], EffectSettings(n_starts=10, n_targets=1,
...                            draws=2), progress=False)
>>> summarize(per_draw)[["metric", "task"]].values.tolist()
[['euclidean', 'contraction'], ['cheap_shoulder:10', 'contraction'], ['euclidean', 'expansion'], ['cheap_shoulder:10', 'expansion']]
"""

from metriclearn.analysis.draws import TASKS, TaskDraw, draw_task
from metriclearn.analysis.effects import EffectSettings, measure_effects, quantity_names, summarize
from metriclearn.analysis.families import (
    FAMILIES,
    JOINT_ROLES,
    NamedMetric,
    family_names,
    from_checkpoint,
    from_matrix,
    named_metric,
)
from metriclearn.analysis.paper_claims import CLAIMS, judge_claims
from metriclearn.analysis.start_dependence import REGIONS, StartDependence, start_dependence
from metriclearn.analysis.t_intervals import mean_interval

__all__ = [
    "CLAIMS",
    "EffectSettings",
    "FAMILIES",
    "JOINT_ROLES",
    "NamedMetric",
    "REGIONS",
    "StartDependence",
    "TASKS",
    "TaskDraw",
    "draw_task",
    "family_names",
    "from_checkpoint",
    "from_matrix",
    "judge_claims",
    "mean_interval",
    "measure_effects",
    "named_metric",
    "quantity_names",
    "start_dependence",
    "summarize",
]
