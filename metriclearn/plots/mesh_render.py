"""Shaded pictures of a 3-D arm's meshes in its scene, headless: MuJoCo's offscreen renderer on EGL.

`MeshScene(meshes, scene, copies, width, height)` compiles one MuJoCo model: `copies` copies of
the robot's link meshes (each link a mocap body, posed per picture), the scene's boxes and
spheres (`metriclearn.geometry.scene.Scene`), the table where the scene has its base plane (a
slab whose top is z = 0, `TABLE`), a book standing behind each of the scene's targets (the
bookshelf's books; drawn, never obstacles) and the question's target as a red ball, under a
directional light that casts shadows (on the table, the boards and the arm itself: the depth
cue), with a pale sky behind. `MeshScene.render(poses, colors, target, camera)` poses the copies
(`poses` (k, L, 4, 4), link frame to base frame) and returns the picture as uint8 (H, W, 3),
seen through a `metriclearn.plots.cameras.Camera`. `render_configurations` does this for a
robot's configurations, a compiled scene kept per robot, scene, copies and size
(`scene_renderer`).

Headless: MuJoCo draws into an offscreen EGL context (`gl_context`; ``MUJOCO_GL=osmesa`` picks
OSMesa instead), which needs no display; on a machine without a GPU Mesa's software rasteriser
(llvmpipe) draws (Debian's libegl1, libegl-mesa0, libgl1-mesa-dri and libopengl0, which
`.ci/run` installs). The same inputs give the same pixels on one platform; another GPU or Mesa
version may shade the last bits differently.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Box, Scene, Sphere
from metriclearn.plots.cameras import Camera

__all__ = ["ARM_RGBA", "BOOK", "TABLE", "MeshScene", "RenderMesh", "gl_context", "mujoco_module"]

#: The arm's colour (Kinova's dark carbon), RGBA in [0, 1].
ARM_RGBA = (0.42, 0.45, 0.52, 1.0)
TARGET_RGBA = (0.9, 0.05, 0.05, 1.0)
TARGET_RADIUS = 0.025
OBSTACLE_RGBA = (0.82, 0.76, 0.66, 1.0)
TABLE_RGBA = (0.86, 0.86, 0.82, 1.0)
BOOK_RGBA = (0.2, 0.42, 0.62, 1.0)
SKY = ((1.0, 1.0, 1.0), (0.82, 0.86, 0.92))


@dataclass(frozen=True)
class Slab:
    """A box drawn with the scene but never an obstacle: center (3,) and half extents (3,), metres."""

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]


#: The table under a scene with a base plane: its top at z = 0, reaching past the arm's workspace and the shelf.
TABLE = Slab(center=(0.3, 0.0, -0.02), half_extents=(0.9, 0.9, 0.02))
#: A book behind a target (the point where its spine's front faces the robot, 4 cm below its top): (depth, thickness,
#: height) half extents and the offset of its center from the target.
BOOK = Slab(center=(0.09, 0.0, -0.06), half_extents=(0.07, 0.02, 0.1))


class RenderMesh(Protocol):
    """A link's triangle mesh in its link frame: vertices (V, 3) metres, faces (F, 3) vertex indices (arrays or
    tensors, as `metriclearn.robots.link_meshes.LinkMesh`)."""

    vertices: np.ndarray
    faces: np.ndarray


def mujoco_module() -> Any:
    """MuJoCo (imported on first use: ``import metriclearn.plots`` needs no GL)."""
    import mujoco

    return mujoco


def gl_context(width: int, height: int) -> Any:
    """A current offscreen GL context from MuJoCo's headless backends: ``MUJOCO_GL=osmesa`` where the environment
    says so, else EGL. Chosen here, not by MuJoCo's import (which reads MUJOCO_GL once, whoever imports it first:
    pytorch-kinematics does, for its MJCF parser)."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        elif backend == "egl":
            from mujoco.egl import GLContext
        else:
            raise MetricLearnError(f"MUJOCO_GL={backend!r}; expected egl (the default) or osmesa for headless pictures")
        context = GLContext(width, height)
        context.make_current()
    except (ImportError, OSError, RuntimeError) as error:  # MuJoCo's and PyOpenGL's errors name no Debian package
        raise MetricLearnError(
            f"MuJoCo could not open an offscreen GL context ({backend}): {error}; a headless Debian machine needs "
            "libegl1, libegl-mesa0, libgl1-mesa-dri and libopengl0 (osmesa: libosmesa6)"
        ) from error
    return context


def _add_static(spec: Any, mujoco: Any, scene: Scene) -> None:
    """The scene's obstacles, the table and the books, as geoms of the world body that never collide."""
    world = spec.worldbody
    box, sphere = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_SPHERE
    for obstacle in scene.obstacles:
        if isinstance(obstacle, Sphere):
            world.add_geom(type=sphere, pos=obstacle.center, size=[obstacle.radius, 0, 0], rgba=OBSTACLE_RGBA)
        elif isinstance(obstacle, Box):
            matrix = np.asarray(obstacle.matrix(), dtype=np.float64)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, matrix.ravel())
            world.add_geom(type=box, pos=obstacle.center, quat=quat, size=obstacle.half_extents, rgba=OBSTACLE_RGBA)
    if scene.floor:
        world.add_geom(type=box, pos=TABLE.center, size=TABLE.half_extents, rgba=TABLE_RGBA)
    for target in scene.targets:
        world.add_geom(type=box, pos=np.add(target, BOOK.center), size=BOOK.half_extents, rgba=BOOK_RGBA)
    for geom in world.geoms:
        geom.contype, geom.conaffinity = 0, 0


def _spec(meshes: Sequence[RenderMesh], scene: Scene, copies: int, width: int, height: int) -> Any:
    mujoco = mujoco_module()
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height
    spec.visual.quality.offsamples = 4  # multisampled edges
    spec.visual.quality.shadowsize = 1024
    spec.visual.headlight.ambient, spec.visual.headlight.diffuse = [0.35] * 3, [0.35] * 3
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=SKY[0], rgb2=SKY[1], width=64, height=64,
    )  # fmt: skip
    for i, mesh in enumerate(meshes):
        spec.add_mesh(
            name=f"link{i}", uservert=np.ravel(np.asarray(mesh.vertices)), userface=np.ravel(np.asarray(mesh.faces))
        )
    for c in range(copies):
        for i in range(len(meshes)):
            body = spec.worldbody.add_body(name=f"copy{c}_link{i}", mocap=True)
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"link{i}", contype=0, conaffinity=0)
    target = spec.worldbody.add_body(name="target", mocap=True)
    target.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TARGET_RADIUS, 0, 0], contype=0, conaffinity=0)
    _add_static(spec, mujoco, scene)
    spec.worldbody.add_light(
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, dir=[0.3, 0.4, -1.0], castshadow=True, diffuse=[0.6] * 3
    )
    spec.worldbody.add_camera(name="view")
    return spec


class MeshScene:
    """A compiled scene: `copies` posable copies of the link meshes, the static scene and the target, one renderer.

    A copy drawn with alpha 0 (its colour's fourth entry) is not drawn, and neither is the target where it is None."""

    def __init__(self, meshes: Sequence[RenderMesh], scene: Scene, copies: int, width: int, height: int):
        if copies < 1 or not meshes or width < 1 or height < 1:
            raise MetricLearnError(
                f"MeshScene: {len(meshes)} meshes, {copies} copies, {width} x {height} pixels; expected at least one "
                "mesh, one copy and one pixel each way"
            )
        self.mujoco = mujoco = mujoco_module()
        self.links, self.copies, self.size = len(meshes), copies, (height, width)
        self.model = _spec(meshes, scene, copies, width, height).compile()
        self.data = mujoco.MjData(self.model)
        body = lambda name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        self.bodies = [[body(f"copy{c}_link{i}") for i in range(self.links)] for c in range(copies)]
        self.target = body("target")
        self.context = gl_context(width, height)
        self.gpu = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.gpu)
        self.view = mujoco.MjvScene(self.model, maxgeom=self.model.ngeom + 16)
        self.camera = mujoco.MjvCamera()
        self.camera.type, self.camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, 0

    def render(self, poses: np.ndarray, colors: np.ndarray, target: np.ndarray | None, camera: Camera) -> np.ndarray:
        """The picture (H, W, 3) uint8: copy c's link i at pose `poses[c, i]` (copies, L, 4, 4) in colour
        `colors[c]` (copies, 4) RGBA, the target (3,) as a red ball where given, seen through `camera`."""
        poses, colors = np.asarray(poses, dtype=np.float64), np.asarray(colors, dtype=np.float64)
        if poses.shape != (self.copies, self.links, 4, 4) or colors.shape != (self.copies, 4):
            raise MetricLearnError(
                f"MeshScene.render: poses {poses.shape} and colors {colors.shape}; expected "
                f"({self.copies}, {self.links}, 4, 4) and ({self.copies}, 4)"
            )
        mujoco, model, data = self.mujoco, self.model, self.data
        for c in range(self.copies):
            for i in range(self.links):
                mocap = model.body_mocapid[self.bodies[c][i]]
                data.mocap_pos[mocap] = poses[c, i, :3, 3]
                mujoco.mju_mat2Quat(data.mocap_quat[mocap], poses[c, i, :3, :3].ravel())
                model.geom_rgba[model.body_geomadr[self.bodies[c][i]]] = colors[c]
        data.mocap_pos[model.body_mocapid[self.target]] = np.zeros(3) if target is None else target
        model.geom_rgba[model.body_geomadr[self.target]] = (0.0, 0.0, 0.0, 0.0) if target is None else TARGET_RGBA
        model.cam_pos[0] = camera.eye
        mujoco.mju_mat2Quat(model.cam_quat[0], np.ascontiguousarray(camera.frame()).ravel())
        model.cam_fovy[0] = camera.fovy
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        self.context.make_current()
        mujoco.mjv_updateScene(
            model, data, mujoco.MjvOption(), None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.view
        )
        viewport = mujoco.MjrRect(0, 0, self.size[1], self.size[0])
        mujoco.mjr_render(viewport, self.view, self.gpu)
        pixels = np.empty((*self.size, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(pixels, None, viewport, self.gpu)
        return np.flipud(pixels).copy()  # GL's rows run bottom to top

    def close(self) -> None:
        """Free the scene's GL resources and context (its own context current while they are freed)."""
        self.context.make_current()
        self.gpu.free()
        self.context.free()
