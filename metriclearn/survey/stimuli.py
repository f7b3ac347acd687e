"""The survey's pictures: each question's start and its m choices, with the target, as PNG files.

`render_stimuli(dataset_dir)` writes ``DATASET_DIR/stimuli/q<id>_start.png`` and
``q<id>_choice<j>.png`` (j the dataset's 0-based choice index) and ``manifest.json`` (the
SHA-256 of questions.csv they were drawn from, the view, and each file's SHA-256, so that a
survey built from stale pictures is refused). planar3 is drawn in its plane in the paper's style
(black links and joints, `metriclearn.plots.arm_drawing`, the target a red dot), all pictures
of one question at one scale, with the dataset's scene behind (`draw_background`). A 3-D arm
(jaco7) is rendered from its meshes (`metriclearn.plots.arm_render.render_views`): shaded, in the
dataset's scene (metadata.yaml's `scene`, else the robot's: the table; the bookshelf with its
books), the target a red ball, through the two cameras of `metriclearn.plots.arm_render.VIEWS`
side by side, so that a wrist one view hides shows in the other; every picture of a dataset
shares the cameras, so the choices compare with the start at one scale. The bytes depend only on
the dataset and, for rendered pictures, the platform's GL (`metriclearn.plots.mesh_render`).

>>> import shutil, tempfile
>>> from metriclearn.data import load_dataset, write_dataset
>>> data = load_dataset("datasets/planar3_sim")
>>> folder = tempfile.mkdtemp()
>>> _ = write_dataset(folder, data.questions.head(1), data.responses.head(0), data.metadata)
>>> manifest = render_stimuli(folder)
>>> manifest["questions"]["0"]
{'start': 'q0_start.png', 'choices': ['q0_choice0.png', 'q0_choice1.png', 'q0_choice2.png', 'q0_choice3.png']}
>>> shutil.rmtree(folder)
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.data import load_dataset
from metriclearn.data.format import QUESTIONS_FILE
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import dataset_scene
from metriclearn.plots.arm_drawing import ARM_STYLES, TARGET_STYLE
from metriclearn.plots.arm_render import VIEWS, render_views
from metriclearn.plots.cameras import camera
from metriclearn.plots.files import image_png_bytes, png_bytes
from metriclearn.plots.scene_drawing import draw_scene
from metriclearn.robots import Robot
from metriclearn.survey.json_file import read_json_file

__all__ = [
    "MANIFEST",
    "PIXELS",
    "STIMULI",
    "draw_background",
    "ensure_stimuli",
    "file_sha256",
    "read_manifest",
    "render_stimuli",
]

STIMULI = "stimuli"
MANIFEST = "manifest.json"
FORMAT = "metriclearn-stimuli"
#: A picture's height in pixels: planar3's are square, a 3-D arm's hold its two views side by side (twice as wide).
PIXELS = 300
#: planar3's line drawings, inches on a side (PIXELS / SIZE dots per inch).
SIZE = 3.0


def draw_background(ax: Axes, robot: Robot, metadata: dict[str, Any]) -> np.ndarray:
    """Draw what stands behind a planar arm: the dataset's scene (metadata's ``scene`` key: obstacles), by
    `plots.scene_drawing.draw_scene`; returns the drawn points (n, 2) for the axis limits. A dataset without a
    scene key (the robot's default scene) gets nothing drawn."""
    if "scene" not in metadata:
        return np.zeros((0, 2))
    return draw_scene(ax, dataset_scene(metadata, robot), (0, 1), robot.workspace_dim - 1)


def _line_drawing(
    robot: Robot, metadata: dict[str, Any], q: torch.Tensor, target: np.ndarray, limits: tuple[np.ndarray, float]
) -> Figure:
    figure = Figure(figsize=(SIZE, SIZE))
    ax = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    draw_background(ax, robot, metadata)
    points = robot.points(q).detach().numpy()
    style = {key: value for key, value in ARM_STYLES["start"].items() if key != "label"}
    ax.plot(
        points[:, 0], points[:, 1], solid_capstyle="round", marker="o", markersize=style["linewidth"] + 1.5, **style
    )
    target_style = {key: value for key, value in TARGET_STYLE.items() if key != "label"}
    ax.plot(target[0], target[1], **target_style)
    ax.plot(0.0, 0.0, marker="s", color="black", markersize=6, linestyle="none")  # the base
    middle, half = limits
    ax.set_xlim(middle[0] - half, middle[0] + half)
    ax.set_ylim(middle[1] - half, middle[1] + half)
    ax.set_aspect("equal")
    ax.set_axis_off()
    return figure


def _plane_pictures(
    robot: Robot, metadata: dict[str, Any], configurations: list[torch.Tensor], target: np.ndarray, pixels: int
) -> list[bytes]:
    """A planar question's pictures, at the scale that holds all of its arms, the target and the scene."""
    background = draw_background(Figure().add_subplot(), robot, metadata)
    drawn = [robot.points(q).detach().numpy() for q in configurations]
    extent = np.vstack([*drawn, background, target[None], np.zeros((1, 2))])
    low, high = extent.min(0), extent.max(0)
    limits = ((low + high) / 2, (high - low).max() / 2 * 1.1 + 0.05)
    return [png_bytes(_line_drawing(robot, metadata, q, target, limits), dpi=pixels / SIZE) for q in configurations]


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def render_stimuli(dataset_dir: str | Path, progress: bool = False, pixels: int = PIXELS) -> dict[str, Any]:
    """Draw every question of the dataset into DATASET_DIR/stimuli/ and write its manifest; returns the manifest.
    `progress`: a bar counting the questions drawn (on stderr); `pixels`: each picture's height."""
    data = load_dataset(dataset_dir)
    robot = robots.load(data.robot, **data.metadata.get("robot_options", {}))
    scene = dataset_scene(data.metadata, robot)
    folder = Path(dataset_dir) / STIMULI
    folder.mkdir(exist_ok=True)
    targets, starts, choices = data.tensors()
    images, hashes = {}, {}
    ids = data.questions["question_id"].tolist()
    for i, question_id in enumerate(
        tqdm(ids, desc="rendering question pictures", unit="question", disable=not progress)
    ):
        configurations = [starts[i], *choices[i]]
        if robot.workspace_dim == 2:
            payloads = _plane_pictures(robot, data.metadata, configurations, targets[i].numpy(), pixels)
        else:
            payloads = [
                image_png_bytes(render_views(robot, q[None], scene, targets[i], size=pixels)) for q in configurations
            ]
        names = [f"q{question_id}_start.png", *(f"q{question_id}_choice{j}.png" for j in range(data.m))]
        for name, payload in zip(names, payloads):
            (folder / name).write_bytes(payload)
            hashes[name] = hashlib.sha256(payload).hexdigest()
        images[str(question_id)] = {"start": names[0], "choices": names[1:]}
    rendered = {"renderer": "mujoco", "projection": "perspective", "cameras": {v: asdict(camera(v)) for v in VIEWS}}
    manifest = {
        "format": FORMAT,
        "version": 1,
        "questions_sha256": file_sha256(Path(dataset_dir) / QUESTIONS_FILE),
        "robot": data.robot,
        "m": data.m,
        "view": "plane" if robot.workspace_dim == 2 else rendered,
        "pixels": pixels,
        "questions": images,
        "sha256": hashes,
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return manifest


#: A picture's name in a manifest: a plain file name inside stimuli/ (no folder, no "..", no hidden file).
PICTURE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*\.png")
SHA256 = re.compile(r"[0-9a-f]{64}")


def _picture(path: Path, folder: Path, name: Any, hashes: dict[str, Any], render: str) -> str:
    """`name` checked as one of the manifest's pictures: a plain PNG file name in `folder`, listed in ``sha256``, a
    regular file (not a link) whose bytes have that digest."""
    if not isinstance(name, str) or not PICTURE_NAME.fullmatch(name):
        raise MetricLearnError(
            f"{path}: picture name {str(name)[:80]!r} is not a plain file name; expected a name like "
            f"'q0_start.png' (letters, digits, '_' and '-', ending .png) inside {folder}"
        )
    if name not in hashes:
        raise MetricLearnError(f"{path}: picture {name!r} is not listed under 'sha256'; every picture needs its digest")
    picture = folder / name
    if picture.is_symlink() or not picture.is_file() or file_sha256(picture) != hashes[name]:
        raise MetricLearnError(f"{picture}: missing, a link, or changed since it was rendered; {render}")
    return name


def _checked_questions(path: Path, manifest: dict[str, Any], render: str) -> dict[str, dict[str, Any]]:
    """The manifest's ``questions``, every picture name checked (`_picture`)."""
    hashes, questions = manifest.get("sha256"), manifest.get("questions")
    if not isinstance(hashes, dict) or not all(isinstance(d, str) and SHA256.fullmatch(d) for d in hashes.values()):
        raise MetricLearnError(
            f"{path}: 'sha256' must map each picture's name to its SHA-256 (64 hex digits); {render}"
        )
    if not isinstance(questions, dict):
        raise MetricLearnError(f"{path}: 'questions' must map each question id to its pictures; {render}")
    folder = path.parent
    checked = {}
    for question_id, pictures in questions.items():
        where = f"{path}: questions[{str(question_id)[:40]!r}]"
        if (
            not isinstance(pictures, dict)
            or set(pictures) != {"start", "choices"}
            or not isinstance(pictures["choices"], list)
        ):
            raise MetricLearnError(f"{where}: expected {{'start': NAME, 'choices': [NAME, ...]}}; {render}")
        checked[question_id] = {
            "start": _picture(path, folder, pictures["start"], hashes, render),
            "choices": [_picture(path, folder, name, hashes, render) for name in pictures["choices"]],
        }
    return checked


def ensure_stimuli(dataset_dir: str | Path, progress: bool = True) -> None:
    """Render the dataset's pictures where it has none yet (no stimuli/manifest.json), with a progress bar; pictures
    already there are left to `read_manifest` to check (a stale or changed set is refused, never redrawn silently)."""
    if not (Path(dataset_dir) / STIMULI / MANIFEST).exists():
        load_dataset(dataset_dir)  # a folder that is no dataset fails here, before a stimuli/ folder is made in it
        render_stimuli(dataset_dir, progress)


def read_manifest(dataset_dir: str | Path) -> dict[str, Any]:
    """The stimuli manifest of a dataset folder, checked against its questions.csv and the pictures' bytes.

    Every picture name is a plain file name inside stimuli/, listed under ``sha256`` and matching its digest, so a
    crafted manifest can neither publish a file outside stimuli/ nor make ``build`` write outside its folder."""
    folder = Path(dataset_dir)
    path = folder / STIMULI / MANIFEST
    render = f"run `metriclearn-survey render {folder}` first"
    manifest = read_json_file(path, "stimuli manifest", f"the survey needs the question pictures: {render}")
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise MetricLearnError(f"{path}: not a stimuli manifest (expected 'format': {FORMAT!r}); {render}")
    if manifest.get("questions_sha256") != file_sha256(folder / QUESTIONS_FILE):
        raise MetricLearnError(
            f"{path}: the pictures were drawn from another {QUESTIONS_FILE} (its SHA-256 differs); {render}"
        )
    return {**manifest, "questions": _checked_questions(path, manifest, render)}
