"""The Kinova Jaco2 7-DOF arm (j2s7s300), from Kinova's published kinematics."""

from __future__ import annotations

import math

from metriclearn.robots.joints import JointSpec
from metriclearn.robots.robot import Robot

__all__ = ["jaco7", "JACO7_JOINTS", "JACO7_END_EFFECTOR"]

PI = math.pi

# Kinova's joint zeros: q = (0, pi, 0, pi, 0, pi, 0) is the arm straight up.
JACO7_JOINTS = (
    JointSpec("joint_1", (0.0, 0.0, 0.15675), (0.0, PI, 0.0), -PI, PI, continuous=True),
    JointSpec("joint_2", (0.0, 0.0016, -0.11875), (-PI / 2, 0.0, PI), 0.820305, 5.46288),
    JointSpec("joint_3", (0.0, -0.205, 0.0), (-PI / 2, 0.0, 0.0), -PI, PI, continuous=True),
    JointSpec("joint_4", (0.0, 0.0, -0.205), (PI / 2, 0.0, PI), 0.523599, 5.75959),
    JointSpec("joint_5", (0.0, 0.2073, -0.0114), (-PI / 2, 0.0, PI), -PI, PI, continuous=True),
    JointSpec("joint_6", (0.0, 0.0, -0.10375), (PI / 2, 0.0, PI), 1.13446, 5.14872),
    JointSpec("joint_7", (0.0, 0.10375, 0.0), (-PI / 2, 0.0, PI), -PI, PI, continuous=True),
)
JACO7_END_EFFECTOR = ((0.0, 0.0, -0.16), (PI, 0.0, PI / 2))

# Capsules over the points (base, joint frames 1..7, end effector): the base column up to the
# shoulder, the upper arm, the forearm and the hand; radii from the Jaco2's link diameters.
_CAPSULES = [(0, 2, 0.05), (2, 4, 0.045), (4, 6, 0.04), (6, 8, 0.04)]
_NON_ADJACENT = [(0, 2), (0, 3), (1, 3)]


def jaco7() -> Robot:
    """The Jaco2 7-DOF arm: joints 1, 3, 5, 7 continuous; end effector 0.16 m past joint 7.

    >>> import torch
    >>> arm = jaco7()
    >>> arm.end_effector(torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64)).round(decimals=4) + 0.0  # + 0.0: no -0.0
    tensor([ 0.0000, -0.0098,  1.2603], dtype=torch.float64)
    """
    return Robot(
        "jaco7",
        JACO7_JOINTS,
        JACO7_END_EFFECTOR,
        workspace_dim=3,
        capsules=_CAPSULES,
        collision_pairs=_NON_ADJACENT,
        point_frames=range(9),
    )
