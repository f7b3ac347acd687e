"""The rendered pictures: headless, the same pixels twice, a mesh's pixels where its triangles project.

The projection is computed here from the camera's definition (a pinhole at `eye` looking at
`look_at`, `fovy` vertically), not by the renderer's code, and the triangles are sampled
densely enough that every pixel a triangle covers holds a sample."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene
from metriclearn.plots.cameras import CAMERAS, Camera
from metriclearn.plots.mesh_render import TARGET_RGBA, MeshScene

SIZE = 96
HIDDEN = (0.0, 0.0, 0.0, 0.0)


@dataclass
class Mesh:
    vertices: np.ndarray
    faces: np.ndarray


def box_mesh(half: tuple[float, float, float]) -> Mesh:
    """A closed box's 8 corners and 12 outward triangles."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return Mesh(corners, np.array(faces, dtype=np.int64))


def pixels(camera: Camera, points: np.ndarray, size: int) -> np.ndarray:
    """(n, 2) (column, row) of points (n, 3) seen by the pinhole camera, from its definition alone."""
    eye = np.asarray(camera.eye, dtype=np.float64)
    forward = np.subtract(camera.look_at, eye)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = points - eye
    depth = d @ forward
    assert (depth > 0).all(), "every point is in front of the camera"
    f = (size / 2) / math.tan(math.radians(camera.fovy) / 2)
    return np.column_stack([size / 2 + f * (d @ right) / depth, size / 2 - f * (d @ up) / depth])


def triangle_samples(camera: Camera, vertices: np.ndarray, faces: np.ndarray, size: int) -> np.ndarray:
    """Pixel positions (n, 2) of points spread over every triangle, under a third of a pixel apart."""
    corners = pixels(camera, vertices, size)[faces]  # (F, 3, 2)
    samples = []
    for triangle in corners:
        edge = max(np.linalg.norm(triangle[i] - triangle[j]) for i, j in ((0, 1), (1, 2), (0, 2)))
        n = max(1, math.ceil(3 * edge))
        a, b = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = a + b <= n
        weights = np.column_stack([a[keep], b[keep], n - a[keep] - b[keep]]) / n
        samples.append(weights @ triangle)
    return np.vstack(samples)


def near(inside: np.ndarray, size: int, reach: int) -> np.ndarray:
    """(size, size) (row, column): the pixels within `reach` pixels (each way) of a pixel in `inside` (n, 2)."""
    marked = np.zeros((size + 2 * reach, size + 2 * reach), dtype=bool)
    marked[inside[:, 1] + reach, inside[:, 0] + reach] = True
    out = np.zeros((size, size), dtype=bool)
    for dr in range(2 * reach + 1):
        for dc in range(2 * reach + 1):
            out |= marked[dr : dr + size, dc : dc + size]
    return out


def pose(rotation: np.ndarray, translation) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, translation
    return out


def turn_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def boxes():
    """Two boxes as two links of one copy, in free space (no table: nothing for a shadow to fall on)."""
    meshes = [box_mesh((0.05, 0.1, 0.2)), box_mesh((0.15, 0.03, 0.03))]
    scene = MeshScene(meshes, Scene(), copies=1, width=SIZE, height=SIZE)
    yield meshes, scene
    scene.close()


POSES = np.stack([pose(turn_z(0.4), (0.3, 0.1, 0.4)), pose(turn_z(-1.1) @ turn_z(0.2).T, (0.5, -0.1, 0.6))])[None]


def test_the_pixels_are_the_same_twice_and_the_mesh_is_where_it_projects(boxes):
    meshes, scene = boxes
    camera = CAMERAS["front"]
    picture = scene.render(POSES, np.array([(0.4, 0.45, 0.5, 1.0)]), None, camera)
    assert picture.shape == (SIZE, SIZE, 3) and picture.dtype == np.uint8
    assert np.array_equal(picture, scene.render(POSES, np.array([(0.4, 0.45, 0.5, 1.0)]), None, camera))
    empty = scene.render(POSES, np.array([HIDDEN]), None, camera)  # the copy drawn with alpha 0 is not drawn
    samples = np.vstack(
        [triangle_samples(camera, m.vertices @ p[:3, :3].T + p[:3, 3], m.faces, SIZE) for m, p in zip(meshes, POSES[0])]
    )
    inside = np.unique(np.floor(samples).astype(int), axis=0)
    assert ((inside >= 0) & (inside < SIZE)).all()
    changed = (picture != empty).any(-1)  # (row, column)
    assert changed[inside[:, 1], inside[:, 0]].mean() > 0.97  # the rest: edge pixels the mesh barely covers
    far = ~near(inside, SIZE, reach=3)
    assert far.mean() > 0.5 and not changed[far].any()


def test_the_target_is_a_red_ball_where_it_projects(boxes):
    meshes, scene = boxes
    camera = CAMERAS["right"]
    target = np.array([0.9, 0.3, 0.2])
    picture = scene.render(POSES, np.array([HIDDEN]), target, camera)
    column, row = np.floor(pixels(camera, target[None], SIZE)[0]).astype(int)
    red = np.asarray(TARGET_RGBA[:3])
    assert picture[row, column, 0] > 2 * picture[row, column, 1:].max() and red[0] > red[1:].max()
    assert not np.array_equal(picture, scene.render(POSES, np.array([HIDDEN]), None, camera))


def test_wrong_shapes_and_cameras_are_refused(boxes):
    _, scene = boxes
    with pytest.raises(MetricLearnError, match=r"expected \(1, 2, 4, 4\) and \(1, 4\)"):
        scene.render(POSES[:, :1], np.array([HIDDEN]), None, CAMERAS["front"])
    with pytest.raises(MetricLearnError, match="parallel to `up`"):
        Camera(eye=(0.0, 0.0, 2.0), look_at=(0.0, 0.0, 0.0))
    with pytest.raises(MetricLearnError, match="0 < fovy < 180"):
        Camera(eye=(1.0, 0.0, 0.0), look_at=(0.0, 0.0, 0.0), fovy=0.0)
