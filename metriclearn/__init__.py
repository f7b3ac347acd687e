"""metriclearn: learn robot configuration-space metrics from human preferences.

>>> import metriclearn
>>> robot = metriclearn.robots.load("planar3")
>>> robot.dof
3
"""

from metriclearn import robots
from metriclearn.errors import MetricLearnError

__all__ = ["MetricLearnError", "robots"]
