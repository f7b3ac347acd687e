"""Write a serial-chain URDF from a joint table (the shipped `urdf/*.urdf`, `Robot.urdf`).

The project writes its URDFs from the same table its chains and closed-form kinematics are
built from, so the files describe exactly the robots the library computes with. A robot with
meshes (`link_meshes.MeshedLink`) gets each mesh as a visual and a collision element of its link,
and its fixed links (the fingers) as links on fixed joints at their state's angles. Mesh filenames
are relative to the shipped URDFs' folder (metriclearn/robots/urdf/): `MESH_URI`.

>>> from metriclearn.robots.jaco7 import JACO7_END_EFFECTOR, JACO7_JOINTS
>>> serial_chain_urdf("jaco7", JACO7_JOINTS, JACO7_END_EFFECTOR).count("<joint ")
8
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from metriclearn.robots.joints import JointSpec, matrix_origin
from metriclearn.robots.link_meshes import MeshedLink, fixed_transform

__all__ = ["serial_chain_urdf", "MESH_URI"]

#: A mesh's filename in the URDF, relative to metriclearn/robots/urdf/ (where the vendored meshes resolve).
MESH_URI = "../meshes/jaco7/{name}.stl"


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)


def serial_chain_urdf(
    robot_name: str,
    joints: Sequence[JointSpec],
    end_effector: tuple[tuple[float, float, float], tuple[float, float, float]],
    mesh_links: Sequence[MeshedLink] = (),
) -> str:
    """A URDF string: base_link -> one link per joint -> a fixed `end_effector` link, then `mesh_links`' fixed links.

    Continuous joints carry explicit `lower`/`upper` attributes: pytorch-kinematics reads a
    limit tag without them as (0, 0), and no tag at all as (-inf, inf).
    """
    root = ET.Element("robot", name=robot_name)
    ET.SubElement(root, "link", name="base_link")
    parent = "base_link"
    for spec in joints:
        child = f"{spec.name}_link"
        ET.SubElement(root, "link", name=child)
        joint = ET.SubElement(root, "joint", name=spec.name, type="continuous" if spec.continuous else "revolute")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_fmt(spec.xyz), rpy=_fmt(spec.rpy))
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=repr(spec.lower), upper=repr(spec.upper), effort="30", velocity="1")
        parent = child
    ET.SubElement(root, "link", name="end_effector")
    fixed = ET.SubElement(root, "joint", name="end_effector_joint", type="fixed")
    ET.SubElement(fixed, "parent", link=parent)
    ET.SubElement(fixed, "child", link="end_effector")
    ET.SubElement(fixed, "origin", xyz=_fmt(end_effector[0]), rpy=_fmt(end_effector[1]))
    _add_meshes(root, mesh_links)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _add_meshes(root: ET.Element, mesh_links: Sequence[MeshedLink]) -> None:
    """Visual and collision meshes on the chain's links; each fixed link and its fixed joint after them."""
    links = {element.get("name"): element for element in root.iter("link")}
    for meshed in mesh_links:
        if meshed.parent is not None:
            links[meshed.link] = ET.SubElement(root, "link", name=meshed.link)
            joint = ET.SubElement(root, "joint", name=f"joint_{meshed.link.removesuffix('_link')}", type="fixed")
            ET.SubElement(joint, "parent", link=meshed.parent)
            ET.SubElement(joint, "child", link=meshed.link)
            xyz, rpy = matrix_origin(fixed_transform(meshed.origins))
            ET.SubElement(joint, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
        for kind in ("visual", "collision"):
            for name in meshed.meshes:
                geometry = ET.SubElement(ET.SubElement(links[meshed.link], kind), "geometry")
                ET.SubElement(geometry, "mesh", filename=MESH_URI.format(name=name))
