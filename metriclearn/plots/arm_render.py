"""A robot's configurations rendered from its meshes in a scene: one picture per camera, or the views side by side.

`render_configurations(robot, qs, scene, target, camera, size)` draws configurations qs (k, dof)
of a robot with meshes (`metriclearn.robots.link_meshes`, jaco7) overlaid in one picture, each
in its colour (`ARM_RGBA` unless told), in `scene` with the target as a red ball, through a
`metriclearn.plots.cameras.Camera` or a preset's name, and returns uint8 (H, W, 3).
`render_views` puts the views of `VIEWS` (the default camera and the one that shows what it
hides) side by side. Each link is posed by `metriclearn.robots.link_meshes.link_transforms` (the fingers in the
robot's gripper state), so the picture shows the meshes the collision checks use.
The compiled scenes are kept for the next pictures of the same robot meshes, scene, number of
configurations and size (`SceneCache`), so a set of stimuli compiles its scene once.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.geometry.scene import SCENES
>>> arm = robots.load("jaco7")
>>> q = torch.tensor([0.0, 3.6, 0.0, 2.0, 0.0, 3.0, 0.0], dtype=torch.float64)
>>> render_views(arm, q[None], SCENES["bookshelf"](), arm.end_effector(q), size=48).shape
(48, 96, 3)
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Scene
from metriclearn.plots.cameras import DEFAULT_CAMERA, Camera, camera
from metriclearn.plots.mesh_render import ARM_RGBA, MeshScene
from metriclearn.robots import Robot
from metriclearn.robots.link_meshes import link_transforms, robot_meshes

__all__ = [
    "SCENE_CACHE",
    "VIEWS",
    "SceneCache",
    "link_poses",
    "render_configurations",
    "render_views",
    "scene_renderer",
]

#: The views of `render_views`, left to right: the default camera, then the one from the robot's other side.
VIEWS = (DEFAULT_CAMERA, "right")


def link_poses(robot: Robot, q: torch.Tensor) -> np.ndarray:
    """(L, 4, 4): each link mesh's pose at configuration q (dof,), link frame to base frame (`link_transforms`)."""
    transforms = link_transforms(robot, q)
    return np.stack([transforms[mesh.link].numpy() for mesh in robot_meshes(robot)])


class SceneCache:
    """The last few compiled scenes (`capacity`), kept for the next picture of the same robot meshes, scene, copies
    and size.

    A scene it drops is closed first: a GL context freed by the garbage collector would free its textures and
    buffers in whichever context is current then (another scene's)."""

    def __init__(self, capacity: int = 4) -> None:
        self.capacity = capacity
        self.scenes: OrderedDict[tuple, MeshScene] = OrderedDict()

    def get(self, robot: Robot, scene: Scene, copies: int, height: int, width: int) -> MeshScene:
        meshes = robot_meshes(robot)
        key = (robot.key, tuple(mesh.link for mesh in meshes), scene, copies, height, width)
        if key not in self.scenes:
            while len(self.scenes) >= self.capacity:
                self.scenes.popitem(last=False)[1].close()
            self.scenes[key] = MeshScene(meshes, scene, copies, width, height)
        self.scenes.move_to_end(key)
        return self.scenes[key]


#: The compiled scene `render_configurations` draws with.
SCENE_CACHE = SceneCache()


def scene_renderer(robot: Robot, scene: Scene, copies: int, height: int, width: int) -> MeshScene:
    """The compiled scene for `copies` configurations of `robot` in `scene`, height x width pixels (`SCENE_CACHE`)."""
    return SCENE_CACHE.get(robot, scene, copies, height, width)


def _pixels(size: int | tuple[int, int]) -> tuple[int, int]:
    height, width = (size, size) if isinstance(size, int) else size
    if height < 1 or width < 1:
        raise MetricLearnError(f"picture size {size!r}; expected a positive pixel count or (height, width)")
    return int(height), int(width)


def _scene(scene: Scene | str) -> Scene:
    """`scene` itself, or the registered scene of that name; MetricLearnError naming the expected forms otherwise."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, str) and scene in SCENES:
        return SCENES[scene]()
    raise MetricLearnError(f"render: scene = {scene!r}; expected a Scene or one of {sorted(SCENES)}")


def render_configurations(
    robot: Robot,
    qs: torch.Tensor,
    scene: Scene | str,
    target: torch.Tensor | np.ndarray | None = None,
    view: Camera | str = DEFAULT_CAMERA,
    size: int | tuple[int, int] = 300,
    colors: Sequence[Sequence[float]] | None = None,
) -> np.ndarray:
    """Configurations qs (k, dof) overlaid, each in `colors[i]` (RGBA; all `ARM_RGBA` by default), in `scene` with
    `target` (3,) as a red ball, through camera `view` (a `Camera` or a `CAMERAS` name): uint8 (H, W, 3).
    `scene` is a `Scene` or a name in `metriclearn.geometry.scene.SCENES`."""
    scene = _scene(scene)
    qs = torch.as_tensor(qs, dtype=torch.float64)
    if qs.ndim != 2 or qs.shape[1] != robot.dof or len(qs) == 0:
        raise MetricLearnError(f"{robot.name}: qs has shape {tuple(qs.shape)}; expected (k, {robot.dof}), k >= 1")
    colors = np.asarray([ARM_RGBA] * len(qs) if colors is None else colors, dtype=np.float64)
    height, width = _pixels(size)
    renderer = scene_renderer(robot, scene, len(qs), height, width)
    poses = np.stack([link_poses(robot, q) for q in qs])
    point = None if target is None else np.asarray(torch.as_tensor(target, dtype=torch.float64))
    return renderer.render(poses, colors, point, view if isinstance(view, Camera) else camera(view))


def render_views(
    robot: Robot,
    qs: torch.Tensor,
    scene: Scene | str,
    target: torch.Tensor | np.ndarray | None = None,
    views: Sequence[Camera | str] = VIEWS,
    size: int | tuple[int, int] = 300,
    colors: Sequence[Sequence[float]] | None = None,
) -> np.ndarray:
    """`render_configurations` through each of `views`, side by side: uint8 (H, W * len(views), 3)."""
    return np.concatenate([render_configurations(robot, qs, scene, target, v, size, colors) for v in views], axis=1)
