"""The rendered pictures: headless, the same pixels twice, a mesh's (and jaco7's) pixels where its triangles project,
the survey's jaco7 stimuli rendered with a progress bar.

The projection is computed here from the camera's definition (a pinhole at `eye` looking at
`look_at`, `fovy` vertically), not by the renderer's code, and the triangles are sampled
densely enough that every pixel a triangle covers holds a sample."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.image import imread

from metriclearn.data import load_dataset, write_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Scene
from metriclearn.plots.arm_render import VIEWS, render_configurations
from metriclearn.plots.cameras import CAMERAS, Camera
from metriclearn.plots.mesh_render import TARGET_RGBA, MeshScene
from metriclearn.robots.link_meshes import posed_vertices, robot_meshes
from metriclearn.survey import render_stimuli

REPO = Path(__file__).resolve().parents[1]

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
    edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=-1).max(-1)
    steps = np.maximum(1, np.ceil(3 * edges)).astype(int)
    samples = []
    for n in np.unique(steps):
        a, b = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = a + b <= n
        weights = np.column_stack([a[keep], b[keep], n - a[keep] - b[keep]]) / n  # (S, 3) barycentric
        samples.append(np.einsum("sk,fkd->fsd", weights, corners[steps == n]).reshape(-1, 2))
    return np.vstack(samples)


def dilate(mask: np.ndarray, reach: int) -> np.ndarray:
    """(H, W): the pixels within `reach` pixels (each way) of a pixel of `mask` (H, W)."""
    height, width = mask.shape
    padded = np.pad(mask, reach)
    out = np.zeros_like(mask)
    for dr in range(2 * reach + 1):
        for dc in range(2 * reach + 1):
            out |= padded[dr : dr + height, dc : dc + width]
    return out


def check_coverage(picture: np.ndarray, empty: np.ndarray, samples: np.ndarray) -> None:
    """Where the triangles' samples (n, 2) cover a pixel of the frame and its 8 neighbours, the picture differs from
    the empty one; more than 3 pixels from every covered pixel it equals it (the edges blur by less)."""
    size = picture.shape[0]
    pixel = np.floor(samples).astype(int)
    pixel = pixel[((pixel >= 0) & (pixel < size)).all(-1)]  # the frame's part of the mesh
    covered = np.zeros((size, size), dtype=bool)
    covered[pixel[:, 1], pixel[:, 0]] = True
    interior = ~dilate(~covered, 1)
    changed = (picture != empty).any(-1)
    assert interior.sum() > 20 and changed[interior].all()
    far = ~dilate(covered, 3)
    assert far.mean() > 0.5 and not changed[far].any()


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
    check_coverage(picture, empty, samples)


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


def test_jaco7s_pixels_are_where_its_posed_meshes_project(jaco7):
    q = torch.tensor([0.3, 3.8, 0.2, 1.5, 1.0, 3.5, 2.0], dtype=torch.float64)
    camera = CAMERAS["front"]
    picture = render_configurations(jaco7, q[None], Scene(), None, "front", SIZE)
    assert np.array_equal(picture, render_configurations(jaco7, q[None], Scene(), None, camera, SIZE))
    empty = render_configurations(jaco7, q[None], Scene(), None, camera, SIZE, colors=[HIDDEN])
    posed = posed_vertices(jaco7, q)
    samples = np.vstack(
        [triangle_samples(camera, posed[mesh.link].numpy(), mesh.faces.numpy(), SIZE) for mesh in robot_meshes(jaco7)]
    )
    check_coverage(picture, empty, samples)


def test_stimuli_are_rendered_with_a_progress_bar(tmp_path, capsys):
    data = load_dataset(REPO / "datasets" / "jaco7_sim")
    write_dataset(tmp_path / "jaco7", data.questions.iloc[:2], data.responses.head(0), data.metadata)
    manifest = render_stimuli(tmp_path / "jaco7", progress=True, pixels=32)
    err = capsys.readouterr().err
    assert "rendering question pictures" in err and "2/2" in err
    assert manifest["view"]["cameras"] == {name: asdict(CAMERAS[name]) for name in VIEWS}
    picture = imread(tmp_path / "jaco7" / "stimuli" / "q0_start.png")
    assert picture.shape[:2] == (32, 32 * len(VIEWS))


def test_a_scene_is_a_scene_or_a_registered_name(jaco7):
    q = torch.tensor([[0.3, 3.8, 0.2, 1.5, 1.0, 3.5, 2.0]], dtype=torch.float64)
    by_name = render_configurations(jaco7, q, "bookshelf", None, "front", 48)
    assert np.array_equal(by_name, render_configurations(jaco7, q, SCENES["bookshelf"](), None, "front", 48))
    assert not np.array_equal(by_name, render_configurations(jaco7, q, Scene(), None, "front", 48))
    with pytest.raises(MetricLearnError, match=r"scene = 'shelf'; expected a Scene or one of \['bookshelf', 'table'\]"):
        render_configurations(jaco7, q, "shelf", None, "front", 48)
