"""The pytorch-kinematics `SerialChain` of a joint table, in float64 with exact joint origins.

pytorch-kinematics' URDF parser converts origins through float32 (about 2e-7 m of error at the
Jaco's hand); the project needs 1e-12 m. Building the frames with pytorch-kinematics' own
classes from float64 transforms gives the same chain (frame names as a parse of the project's
URDF: `base_link`, one `<joint>_link` per joint, `end_effector`) without that loss.

>>> from metriclearn.robots.jaco7 import JACO7_END_EFFECTOR, JACO7_JOINTS
>>> chain = serial_chain(JACO7_JOINTS, JACO7_END_EFFECTOR)
>>> chain.get_joint_parameter_names()[:2], chain.dtype
(['joint_1', 'joint_2'], torch.float64)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch

from metriclearn.robots.joints import JointSpec, origin_matrix

if TYPE_CHECKING:
    import pytorch_kinematics as pk

__all__ = ["serial_chain"]


def serial_chain(
    joints: Sequence[JointSpec], end_effector: tuple[tuple[float, float, float], tuple[float, float, float]]
) -> pk.SerialChain:
    """base_link -> one revolute frame per joint -> the fixed `end_effector` frame, float64."""
    import pytorch_kinematics as pk  # on first use: it imports matplotlib's pyplot (see Robot.chain)

    def _offset(xyz: Sequence[float], rpy: Sequence[float]) -> pk.Transform3d:
        return pk.Transform3d(matrix=origin_matrix(tuple(xyz), tuple(rpy)), dtype=torch.float64)

    root = pk.Frame("base_link", link=pk.Link("base_link"), joint=pk.Joint(dtype=torch.float64))
    parent = root
    for spec in joints:
        name = f"{spec.name}_link"
        joint = pk.Joint(
            spec.name,
            offset=_offset(spec.xyz, spec.rpy),
            joint_type="revolute",
            axis=(0.0, 0.0, 1.0),
            dtype=torch.float64,
            limits=(spec.lower, spec.upper),
        )
        frame = pk.Frame(name, link=pk.Link(name), joint=joint)
        parent.children = [frame]
        parent = frame
    tip = pk.Joint("end_effector_joint", offset=_offset(*end_effector), dtype=torch.float64)
    parent.children = [pk.Frame("end_effector", link=pk.Link("end_effector"), joint=tip)]
    return pk.SerialChain(pk.Chain(root, dtype=torch.float64), "end_effector", dtype=torch.float64)
