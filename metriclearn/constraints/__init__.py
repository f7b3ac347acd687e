"""Task constraints c(q) = 0 for the projection solver, by name.

>>> from metriclearn import constraints
>>> sorted(constraints.CONSTRAINTS)
['end_effector_height', 'end_effector_position', 'joint_value']
"""

from __future__ import annotations

from metriclearn.constraints.base import Constraint, Linearization, Placement
from metriclearn.constraints.end_effector_height import EndEffectorHeight
from metriclearn.constraints.end_effector_position import EndEffectorPosition
from metriclearn.constraints.joint_value import JointValue

__all__ = ["CONSTRAINTS", "Constraint", "Linearization", "Placement", "EndEffectorPosition", "EndEffectorHeight", "JointValue"]

CONSTRAINTS: dict[str, type[Constraint]] = {
    "end_effector_position": EndEffectorPosition,
    "end_effector_height": EndEffectorHeight,
    "joint_value": JointValue,
}
