"""Scenes in the figures and the survey's pictures: the shelf where its boxes project, the books, rendered jaco7 goals,
fixed bytes."""

from __future__ import annotations

import io
import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.patches import Polygon, Rectangle

from metriclearn.analysis.bookshelf_goals import bookshelf_goals
from metriclearn.data import load_dataset, write_dataset
from metriclearn.errors import command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.plots import draw_scene, png_bytes, scene_figure
from metriclearn.survey import render_stimuli

REPO = Path(__file__).resolve().parents[1]


def test_the_shelf_is_drawn_where_its_boxes_project():
    shelf = SCENES["bookshelf"]()
    for axes in ((0, 2), (1, 2)):
        ax = Figure().add_subplot()
        draw_scene(ax, shelf, axes)
        polygons = [p for p in ax.patches if isinstance(p, Polygon)]
        assert len(polygons) == len(shelf.obstacles)
        for patch, box in zip(polygons, shelf.obstacles):
            corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * box.half_extents + box.center
            projected = corners[:, list(axes)]
            drawn = patch.get_xy()
            # An axis-aligned box projects to the rectangle spanned by its corners.
            np.testing.assert_allclose(drawn.min(0), projected.min(0), atol=1e-12)
            np.testing.assert_allclose(drawn.max(0), projected.max(0), atol=1e-12)
        books = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_facecolor()[:3] != (1.0, 1.0, 1.0)]
        assert len(books) == len(shelf.targets)


def test_jaco7s_goals_figure_is_rendered_in_the_shelf_with_fixed_bytes(jaco7):
    shelf = SCENES["bookshelf"]()
    start = torch.tensor([0.0, 3.6, 0.0, 2.0, 0.0, 3.0, 0.0], dtype=torch.float64)
    figure = scene_figure(jaco7, shelf, start, torch.tensor(shelf.targets[0], dtype=torch.float64))
    assert [ax.get_title() for ax in figure.axes] == ["front view", "right view"]
    assert all(len(ax.get_images()) == 1 for ax in figure.axes)
    assert png_bytes(figure, dpi=60) == png_bytes(
        scene_figure(jaco7, shelf, start, torch.tensor(shelf.targets[0], dtype=torch.float64)), dpi=60
    )


def test_goal_figure_script_draws_both_goals_in_the_shelf(tmp_path):
    out = tmp_path / "shelf"
    # the script's smallest run that draws (two candidate starts): the command line itself is what this covers
    run = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "goal_figure.py"), "--out", str(out), "--candidates", "2"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("Euclidean: goal") and lines[1].startswith("metric: goal") and "clearance" in lines[1]
    clearance = [float(line.split("clearance ")[1].split()[0]) for line in lines[:2]]
    assert min(clearance) >= 0
    pixels = imread(io.BytesIO(out.with_suffix(".png").read_bytes()))
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    orange = ((red > 0.6) & (green > 0.25) & (green < 0.6) & (blue < 0.2) & (red - green > 0.3)).sum()  # shaded
    assert orange > 300 and out.with_suffix(".pdf").stat().st_size > 1000


def test_a_book_off_the_shelf_is_one_line_naming_the_option_and_exit_2(jaco7, capsys):
    """What `scripts/goal_figure.py --book 9` prints: the script's body under `command_line_errors`, in-process."""
    with pytest.raises(SystemExit) as exit_info, command_line_errors():
        bookshelf_goals(jaco7, SCENES["bookshelf"](), 9)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert "--book 9: expected 0..5" in err and "Traceback" not in err


def test_survey_pictures_show_the_datasets_scene(tmp_path):
    data = load_dataset(REPO / "datasets" / "jaco7_sim")
    plain, shelf = tmp_path / "plain", tmp_path / "shelf"
    assert data.metadata["scene"]["name"] == "bookshelf"  # the shipped set-up; without it, the robot's table
    table_only = {key: value for key, value in data.metadata.items() if key != "scene"}
    write_dataset(plain, data.questions.iloc[:1], data.responses.head(0), table_only)
    write_dataset(shelf, data.questions.iloc[:1], data.responses.head(0), data.metadata)
    render_stimuli(plain, pixels=64)
    render_stimuli(shelf, pixels=64)
    first = (shelf / "stimuli" / "q0_start.png").read_bytes()
    assert first != (plain / "stimuli" / "q0_start.png").read_bytes()
    render_stimuli(shelf, pixels=64)
    assert (shelf / "stimuli" / "q0_start.png").read_bytes() == first  # deterministic

    def blue(path):  # the books' shaded blue: nothing else in the scene is blue
        pixels = imread(path)[..., :3]
        return (pixels[..., 2] - pixels[..., 0] > 0.25).sum()

    assert blue(shelf / "stimuli" / "q0_start.png") > 10 and blue(plain / "stimuli" / "q0_start.png") == 0
