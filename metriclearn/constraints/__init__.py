"""Task constraints c(q) = 0 for the projection (`metriclearn.project`), by name in `CONSTRAINTS`.

`EndEffectorPosition(target)` (the paper's reaching tasks), `EndEffectorHeight(height)` and
`JointValue(joint, value)`: frozen dataclasses whose tensor parameters may carry batch
dimensions. Each offers `residual(robot, q)`, `jacobian(robot, q)` and `linearize` (with the
curvature, a `Linearization`), computed with the robot's closed-form kinematics, and declares
what the solver may exploit: a position target (`position_target`) and closed-form placements
onto the constraint (`placements`: jaco7's subchain IKs for a position target).

>>> import torch
>>> from metriclearn import constraints, robots
>>> sorted(constraints.CONSTRAINTS)
['end_effector_height', 'end_effector_position', 'joint_value']
>>> c = constraints.EndEffectorPosition([2.4, 0.0])
>>> straight = torch.tensor([0.0, 3.141592653589793, 3.141592653589793], dtype=torch.float64)
>>> bool(c.residual(robots.load("planar3"), straight).abs().max() < 1e-15)
True
"""

from __future__ import annotations

from metriclearn.constraints.constraint import Constraint, Linearization, Placement
from metriclearn.constraints.end_effector_height import EndEffectorHeight
from metriclearn.constraints.end_effector_position import EndEffectorPosition
from metriclearn.constraints.joint_value import JointValue

__all__ = [
    "CONSTRAINTS",
    "Constraint",
    "Linearization",
    "Placement",
    "EndEffectorPosition",
    "EndEffectorHeight",
    "JointValue",
]

CONSTRAINTS: dict[str, type[Constraint]] = {
    "end_effector_position": EndEffectorPosition,
    "end_effector_height": EndEffectorHeight,
    "joint_value": JointValue,
}
