"""metriclearn: learn robot configuration-space metrics from human preferences.

>>> import metriclearn
>>> robot = metriclearn.robots.load("planar3")
>>> robot.dof
3
"""

from metriclearn import robots
from metriclearn.errors import MetricLearnError
from metriclearn import data, queries, simulate
from metriclearn import metrics
from metriclearn.checkpoint import load_metric
from metriclearn.learner import MetricLearner
from metriclearn import constraints
from metriclearn.projection import Projection, project

__all__ = ["MetricLearnError", "robots", "data", "queries", "simulate", "metrics", "MetricLearner", "load_metric", "constraints", "project", "Projection"]
