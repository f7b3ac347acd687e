"""A start-dependent metric's tiles: M(q_s) at the reference starts, titled by the start.

`start_tiles` gives (title, M) pairs for `metriclearn.plots.metric_grid`: a conditional metric's M
at each of `metriclearn.evaluation.reference_starts.reference_starts` (jaco7: the shoulder yaw
joint_3 at 0, pi/2, pi, unless the metric does not read it), a constant one's matrix repeated. ``scripts/metric_effects.py`` draws them
for its conditional checkpoints (``conditional_tiles.png``, a row per checkpoint in the order given), which the
report shows.

>>> from metriclearn import robots
>>> from metriclearn.analysis.families import named_metric
>>> arm = robots.load("jaco7")
>>> [title for title, _ in start_tiles(arm, named_metric(arm, "euclidean"))]
['joint_3=0', 'joint_3=1.571', 'joint_3=3.142']
"""

from __future__ import annotations

import torch

from metriclearn.analysis.families import NamedMetric
from metriclearn.evaluation.reference_starts import reference_starts
from metriclearn.robots import Robot

__all__ = ["start_tiles"]


def start_tiles(robot: Robot, metric: NamedMetric) -> list[tuple[str, torch.Tensor]]:
    """(title, M (d, d)) at each reference start, the title the start's label."""
    starts = reference_starts(robot, None if metric.conditional is None else metric.conditional.joints)
    matrices = metric.at(torch.stack(list(starts.values())))
    if matrices.ndim == 2:
        matrices = matrices.expand(len(starts), *matrices.shape)
    return [(label, m) for label, m in zip(starts, matrices)]
