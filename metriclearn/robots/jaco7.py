"""The Kinova Jaco2 7-DOF arm (j2s7s300), from Kinova's published kinematics and meshes (kinova-ros).

Its links carry Kinova's meshes (`link_meshes`; kinova_description/urdf/j2s7s300.xacro,
kinova_common.xacro and kinova_finger_set.xacro at `kinova_files.COMMIT`): each link its mesh and,
as Kinova's description draws them, the actuator's ring (ring_big on links 1-4, ring_small on 5-7;
the rings stand up to 3 mm proud of the tubes, so they are part of the link's collision geometry
here too). The 3-finger hand's fingers are fixed at the state's angles (`FINGER_ANGLES`).
"""

from __future__ import annotations

import math

from metriclearn.errors import MetricLearnError
from metriclearn.robots.collision_proxy import load_proxy
from metriclearn.robots.joints import JointSpec
from metriclearn.robots.link_meshes import Fingers, MeshedLink
from metriclearn.robots.robot import Robot

__all__ = ["jaco7", "JACO7_JOINTS", "JACO7_END_EFFECTOR", "JACO7_LINK_MESHES", "FINGER_MOUNTS", "FINGER_ANGLES"]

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

#: Each chain link's meshes (kinova_files.MESHES): Kinova's link mesh and its actuator's ring.
JACO7_LINK_MESHES = {
    "base_link": ("base",),
    "joint_1_link": ("shoulder", "ring_big"),
    "joint_2_link": ("arm_half_1", "ring_big"),
    "joint_3_link": ("arm_half_2", "ring_big"),
    "joint_4_link": ("forearm", "ring_big"),
    "joint_5_link": ("wrist_spherical_1", "ring_small"),
    "joint_6_link": ("wrist_spherical_2", "ring_small"),
    "joint_7_link": ("hand_3finger", "ring_small"),
}
#: The three fingers' joint origins on the hand (joint_7_link), kinova_finger_set.xacro's kinova_3fingers.
FINGER_MOUNTS = (
    ((0.00279, 0.03126, -0.11467), (-1.7047873384941834, 0.6476144647144773, 1.67317415161155)),
    ((0.02226, -0.02707, -0.11482), (-1.570796327, 0.649262481663582, -1.38614049188413)),
    ((-0.02226, -0.02707, -0.11482), (-1.570796327, 0.649262481663582, -1.75545216211587)),
)
#: The distal link's joint origin on the proximal link (kinova_common.xacro's kinova_finger).
FINGER_TIP_MOUNT = ((0.044, -0.003, 0.0), (0.0, 0.0, 0.0))
#: (proximal, distal) finger joint angles (rad) per gripper state, within Kinova's URDF limits (proximal [0, 1.51],
#: distal [0, 2]). Open: both at 0, the fingers straight and spread. Closed: as kinova-ros's driver reports a fully
#: closed hand (kinova_driver/src/kinova_arm.cpp: the proximal joint at 80/6800 degrees per motor turn, 6800 turns
#: fully closed, so 80 degrees; the distal joints at 0), where the three fingertips meet.
FINGER_ANGLES = {Fingers.OPEN: (0.0, 0.0), Fingers.CLOSED: (math.radians(80.0), 0.0)}

# Capsules over the points (base, joint frames 1..7, end effector): the base column up to the
# shoulder, the upper arm, the forearm and the hand; radii from the Jaco2's link diameters.
_CAPSULES = [(0, 2, 0.05), (2, 4, 0.045), (4, 6, 0.04), (6, 8, 0.04)]
_NON_ADJACENT = [(0, 2), (0, 3), (1, 3)]
_FRAME_NAMES = ("base_link", *(f"{spec.name}_link" for spec in JACO7_JOINTS), "end_effector")


def _finger_links(fingers: Fingers) -> list[MeshedLink]:
    if fingers is Fingers.NONE:
        return []
    proximal, distal = FINGER_ANGLES[fingers]
    links = []
    for number, mount in enumerate(FINGER_MOUNTS, start=1):
        bend, tip_bend = ((0.0, 0.0, 0.0), (0.0, 0.0, proximal)), ((0.0, 0.0, 0.0), (0.0, 0.0, distal))
        links.append(MeshedLink(f"finger_{number}_link", ("finger_proximal",), "joint_7_link", (mount, bend)))
        links.append(
            MeshedLink(
                f"finger_tip_{number}_link", ("finger_distal",), f"finger_{number}_link", (FINGER_TIP_MOUNT, tip_bend)
            )
        )
    return links


def _fingers(value: str) -> Fingers:
    try:
        return Fingers(value)
    except ValueError:
        raise MetricLearnError(
            f"jaco7: fingers={value!r}; expected one of {[state.value for state in Fingers]}"
        ) from None


def jaco7(fingers: str = "closed") -> Robot:
    """The Jaco2 7-DOF arm: joints 1, 3, 5, 7 continuous; end effector 0.16 m past joint 7.

    `fingers` ("closed", "open" or "none") sets the 3-finger hand's state in the meshes and the URDF
    (`link_meshes`) and the collision proxy fitted to the meshes in that state (`Robot.proxy`,
    `collision_proxy`); the kinematics and the drawings' capsules are the same in every state.

    >>> import torch
    >>> arm = jaco7()
    >>> arm.end_effector(torch.tensor([0, PI, 0, PI, 0, PI, 0], dtype=torch.float64)).round(decimals=4) + 0.0  # + 0.0: no -0.0
    tensor([ 0.0000, -0.0098,  1.2603], dtype=torch.float64)
    """
    state = _fingers(fingers)
    return Robot(
        "jaco7",
        JACO7_JOINTS,
        JACO7_END_EFFECTOR,
        workspace_dim=3,
        capsules=_CAPSULES,
        collision_pairs=_NON_ADJACENT,
        point_frames=range(9),
        mesh_links=[MeshedLink(link, meshes) for link, meshes in JACO7_LINK_MESHES.items()] + _finger_links(state),
        fingers=state,
        proxy=load_proxy("jaco7", state.value, _FRAME_NAMES),
    )
