"""jaco7's vendored Kinova meshes: placed where Kinova's xacro puts them, the gripper states, the vendored record."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

from metriclearn import MetricLearnError, robots
from metriclearn.robots import kinova_files
from metriclearn.robots.link_meshes import Fingers, link_transforms, posed_vertices, robot_meshes
from metriclearn.robots.stl import read_stl

from checks import gen

J_PI = 3.1415926535897931
# Kinova's j2s7s300.xacro and kinova_finger_set.xacro / kinova_common.xacro, as written there (J_PI substituted):
# (parent link, origin xyz, origin rpy, moves with joint angle index or None).
XACRO_JOINTS = {
    "joint_1_link": ("base_link", "0 0 0.15675", f"0 {J_PI} 0", 0),
    "joint_2_link": ("joint_1_link", "0 0.0016 -0.11875", f"-{J_PI / 2} 0 {J_PI}", 1),
    "joint_3_link": ("joint_2_link", "0 -0.205 0", f"-{J_PI / 2} 0 0", 2),
    "joint_4_link": ("joint_3_link", "0 0 -0.205", f"{J_PI / 2} 0 {J_PI}", 3),
    "joint_5_link": ("joint_4_link", "0 0.2073 -0.0114", f"{-J_PI / 2} 0 {J_PI}", 4),
    "joint_6_link": ("joint_5_link", "0 0 -0.10375", f"{J_PI / 2} 0 {J_PI}", 5),
    "joint_7_link": ("joint_6_link", "0 0.10375 0", f"{-J_PI / 2} 0 {J_PI}", 6),
}
XACRO_FINGERS = {
    1: ("0.00279 0.03126 -0.11467", "-1.7047873384941834 0.6476144647144773 1.67317415161155"),
    2: ("0.02226 -0.02707 -0.11482", "-1.570796327 .649262481663582 -1.38614049188413"),
    3: ("-0.02226 -0.02707 -0.11482", "-1.570796327 .649262481663582 -1.75545216211587"),
}
XACRO_TIP = ("0.044 -0.003 0", "0 0 0")
# kinova_driver's report of a fully closed hand: 6800 motor turns at 80/6800 degrees per turn; the distal joints at 0
CLOSED_PROXIMAL = 6800 * (80.0 / 6800.0) * J_PI / 180


def _rotation(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3  # the rotated plane in cyclic order: (y, z), (z, x), (x, y)
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _transform(xyz: str, rpy: str, angle: float = 0.0) -> np.ndarray:
    """URDF origin (fixed-axis roll, pitch, yaw) followed by a turn about the joint's z axis."""
    (roll, pitch, yaw), t = [float(v) for v in rpy.split()], np.eye(4)
    t[:3, :3] = _rotation(2, yaw) @ _rotation(1, pitch) @ _rotation(0, roll) @ _rotation(2, angle)
    t[:3, 3] = [float(v) for v in xyz.split()]
    return t


def _xacro_frames(q: np.ndarray, proximal: float | None, distal: float = 0.0) -> dict[str, np.ndarray]:
    frames = {"base_link": np.eye(4)}
    for link, (parent, xyz, rpy, index) in XACRO_JOINTS.items():
        frames[link] = frames[parent] @ _transform(xyz, rpy, q[index])
    if proximal is not None:
        for number, (xyz, rpy) in XACRO_FINGERS.items():
            frames[f"finger_{number}_link"] = frames["joint_7_link"] @ _transform(xyz, rpy, proximal)
            frames[f"finger_tip_{number}_link"] = frames[f"finger_{number}_link"] @ _transform(*XACRO_TIP, distal)
    return frames


@pytest.mark.parametrize(("fingers", "proximal"), [("closed", CLOSED_PROXIMAL), ("open", 0.0), ("none", None)])
def test_meshes_sit_where_kinovas_xacro_places_them(fingers, proximal):
    arm = robots.load("jaco7", fingers=fingers)
    q = arm.sample(6, gen(11))
    posed = posed_vertices(arm, q)
    meshes = {mesh.link: mesh for mesh in robot_meshes(arm)}
    assert set(posed) == set(meshes) == set(_xacro_frames(q[0].numpy(), proximal))
    for row in range(len(q)):
        for link, frame in _xacro_frames(q[row].numpy(), proximal).items():
            expected = meshes[link].vertices.numpy() @ frame[:3, :3].T + frame[:3, 3]
            np.testing.assert_allclose(posed[link][row].numpy(), expected, rtol=0, atol=1e-12)


def test_mesh_links_are_kinovas_link_meshes_with_their_rings(jaco7):
    meshes = {mesh.link: mesh for mesh in robot_meshes(jaco7)}
    shoulder = read_stl((kinova_files.MESH_FOLDER / "shoulder.stl").read_bytes(), "shoulder")
    ring = read_stl((kinova_files.MESH_FOLDER / "ring_big.stl").read_bytes(), "ring_big")
    mesh = meshes["joint_1_link"]
    assert mesh.vertices.dtype == torch.float64 and mesh.faces.dtype == torch.int64
    assert mesh.vertices.shape == (len(shoulder[0]) + len(ring[0]), 3)
    assert mesh.faces.shape == (len(shoulder[1]) + len(ring[1]), 3)
    np.testing.assert_array_equal(mesh.vertices[mesh.faces[len(shoulder[1]) :]].numpy(), ring[0][ring[1]])


def test_finger_states_and_refusal():
    assert Fingers("closed") is Fingers.CLOSED and str(Fingers.OPEN) == "open"
    assert robots.load("jaco7").fingers is Fingers.CLOSED
    counts = {state: len(robot_meshes(robots.load("jaco7", fingers=state))) for state in ("none", "closed", "open")}
    assert counts == {"none": 8, "closed": 14, "open": 14}
    with pytest.raises(MetricLearnError, match=r"fingers='half'.*\['none', 'closed', 'open'\]"):
        robots.load("jaco7", fingers="half")
    with pytest.raises(MetricLearnError, match="'planar3' has no meshes"):
        robot_meshes(robots.load("planar3"))


def test_fingers_leave_the_chain_and_the_capsule_model_alone():
    arms = [robots.load("jaco7", fingers=state) for state in ("none", "closed", "open")]
    q = arms[0].sample(20, gen(12))
    for arm in arms[1:]:
        assert (arm.dof, arm.capsules, arm.collision_pairs, arm.key) == (
            arms[0].dof,
            arms[0].capsules,
            arms[0].collision_pairs,
            arms[0].key,
        )
        assert torch.equal(arm.points(q), arms[0].points(q))
        # The collision proxy is fitted per state: the fingers change the hand's capsules (test_collision_proxy.py).
        assert arm.proxy.capsules != arms[0].proxy.capsules


def test_urdf_carries_the_meshes_and_the_fingers_at_their_angles(jaco7):
    urdf_dir = Path(robots.__file__).parent / "urdf"
    chain = pk.build_chain_from_urdf(jaco7.urdf).to(dtype=torch.float64)
    serial = pk.build_serial_chain_from_urdf(jaco7.urdf, "end_effector")
    assert serial.n_joints == 7 and len(chain.get_joint_parameter_names()) == 7
    q = jaco7.sample(4, gen(13))
    parsed = chain.forward_kinematics(q)
    for link, transform in link_transforms(jaco7, q).items():
        # pytorch-kinematics parses origins through float32
        torch.testing.assert_close(parsed[link].get_matrix(), transform, atol=2e-6, rtol=0)
    filenames = [f for f in jaco7.urdf.split('filename="')[1:]]
    assert len(filenames) == 2 * (2 * 7 + 1 + 6)  # visual and collision: 7 links with rings, the base, 6 fingers
    for filename in filenames:
        assert (urdf_dir / filename.split('"')[0]).resolve().is_file()


def test_vendored_files_match_their_record(tmp_path):
    assert kinova_files.check() == []
    record = json.loads((kinova_files.MESH_FOLDER / kinova_files.SOURCE).read_text())
    assert record["commit"] == kinova_files.COMMIT and set(record["files"]) == {
        f"{name}.stl" for name in kinova_files.MESHES
    }
    total = 0
    for name, entry in record["files"].items():
        data = (kinova_files.MESH_FOLDER / name).read_bytes()
        total += len(data)
        assert len(read_stl(data, name)[1]) == entry["triangles"] <= entry["source_triangles"]
        assert entry["hausdorff_m"] <= kinova_files.KEEP_WITHIN < 1e-3
    assert total < 1.5e6
    copy = tmp_path / "jaco7"
    shutil.copytree(kinova_files.MESH_FOLDER, copy)
    data = bytearray((copy / "forearm.stl").read_bytes())
    data[100] ^= 1
    (copy / "forearm.stl").write_bytes(bytes(data))
    (copy / "ring_small.stl").unlink()
    assert kinova_files.check(copy) == ["forearm.stl", "ring_small.stl"]


def test_hausdorff_of_a_shifted_cube_is_the_shift():
    corners = np.array([[x, y, z] for x in (0.0, 0.1) for y in (0.0, 0.1) for z in (0.0, 0.1)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]])
    faces = np.vstack([faces, [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]])
    shifted = corners + [1e-3, 0.0, 0.0]
    assert kinova_files.hausdorff((corners, faces), (shifted, faces), samples=500) == pytest.approx(1e-3, abs=1e-9)
