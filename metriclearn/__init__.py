"""metriclearn: learn robot configuration-space metrics from human preferences.

>>> import metriclearn
>>> robot = metriclearn.robots.load("planar3")
>>> robot.dof
3
"""

from metriclearn import robots
from metriclearn.errors import MetricLearnError
from metriclearn import data, queries, simulate

__all__ = ["MetricLearnError", "robots", "data", "queries", "simulate"]
