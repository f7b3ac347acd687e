"""metriclearn: learn robot configuration-space metrics from human preferences.

Inside: `robots` (the planar 3-DOF arm and the Jaco2 7-DOF, on pytorch-kinematics chains),
`constraints` and `project` / `Projection` (a robot's goal: the M-nearest configuration that
meets a task constraint, optionally collision-free in a `scene` with the rule of `clearance`),
`queries` (multiple-choice questions), `simulate` (simulated
participants), `data` (preference datasets), `metrics` (learnable SPD metrics), `load_metric`
(a trained metric from a checkpoint) and `MetricLearnError`, the one exception type. These load
without Lightning, Hydra or matplotlib. `MetricLearner` (the LightningModule that fits a metric)
and `plots` (figures) are imported on first use; `metriclearn-train` (`metriclearn.train`) is
the Hydra entry point. `metriclearn.evaluation` (held-out KL, participant bootstrap, recovery and
power; every fit batched by `metriclearn.batched_fit.fit_batched`) is behind
`metriclearn-evaluate` (`metriclearn.evaluate`).

>>> import metriclearn
>>> robot = metriclearn.robots.load("planar3")
>>> robot.dof
3
"""

from metriclearn import clearance, constraints, data, metrics, queries, robots, scene, simulate
from metriclearn.checkpoint import load_metric
from metriclearn.errors import MetricLearnError
from metriclearn.lazy_imports import lazy_exports
from metriclearn.projection import Projection, project

__all__ = [
    "MetricLearnError",
    "MetricLearner",
    "Projection",
    "clearance",
    "constraints",
    "data",
    "load_metric",
    "metrics",
    "plots",
    "project",
    "queries",
    "robots",
    "scene",
    "simulate",
]

__getattr__, __dir__ = lazy_exports(globals(), {"MetricLearner": "metriclearn.learner:MetricLearner", "plots": "metriclearn.plots"})
