"""The paper-style figures: arm drawings, the solution curve, KL bars, tiles; fixed bytes; the TensorBoard drawing."""

from __future__ import annotations

import glob
import io
import math

import numpy as np
import pandas as pd
import pytest
import torch
from matplotlib.colors import to_rgba
from matplotlib.image import imread
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from metriclearn.analysis.solution_examples import question_solutions
from metriclearn.cli.tensorboard_summary import EXAMPLE_QUESTIONS
from metriclearn.cli.train import run
from metriclearn.constraints import EndEffectorPosition
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES
from metriclearn.plots import (
    ArmPanel,
    arm_figure,
    examples_figure,
    kl_bars_figure,
    metric_grid,
    png_bytes,
    save_figure,
    solution_curve_figure,
)
from metriclearn.plots.arm_drawing import ARM_STYLES, RENDER_ALPHA, RENDER_PIXELS
from metriclearn.plots.arm_render import render_configurations
from metriclearn.plots.solution_curve import curve_points, seam_segments
from metriclearn.projection import project
from metriclearn.robots.mesh_clearance import mesh_clearance
from metriclearn.simulation.paper_tables import PAPER_KL

from checks import compose_config

ORANGE, GRAY, RED, BLUE, BLACK = (
    (1.0, 0.498, 0.055),
    (0.6, 0.6, 0.6),
    (1.0, 0.0, 0.0),
    (0.122, 0.467, 0.706),
    (0.0, 0.0, 0.0),
)
# a metric with correlated shoulder and wrist and an expensive elbow (symmetric positive definite)
PLANAR_M = torch.tensor([[0.3, 0.2, 0.2], [0.2, 0.72, 0.1], [0.2, 0.1, 0.26]], dtype=torch.float64)
JACO_M = torch.diag(torch.tensor([0.1, 0.5, 0.1, 0.8, 0.1, 0.3, 0.1], dtype=torch.float64))


def _pixels(png: bytes) -> np.ndarray:
    return imread(io.BytesIO(png), format="png")[..., :3]


def _count(pixels: np.ndarray, colour: tuple[float, float, float], tol: float = 0.02) -> int:
    return int((np.abs(pixels - np.asarray(colour)).max(-1) < tol).sum())


def _planar_points(q: torch.Tensor, lengths=(1.0, 0.9, 0.5)) -> np.ndarray:
    """planar3's base, elbow, wrist and hand points by hand: shoulder absolute, elbow and wrist relative, pi straight."""
    angles = np.cumsum([q[0].item(), q[1].item() - math.pi, q[2].item() - math.pi])
    steps = np.stack([np.asarray(lengths) * np.cos(angles), np.asarray(lengths) * np.sin(angles)], axis=-1)
    return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def _examples(robot_name: str, criterion: str, task: str, M: torch.Tensor, count: int):
    from metriclearn import robots

    robot = robots.load(robot_name)
    dataset = PreferenceDataset(load_dataset(f"datasets/{robot_name}_sim"), criterion, task)
    return robot, dataset, question_solutions(robot, dataset, M, count)


def test_question_solutions_are_the_projections_and_the_most_chosen_choice():
    robot, dataset, examples = _examples("planar3", "closeness", "contraction", PLANAR_M, 3)
    questions = dataset.data.questions.set_index("question_id")
    assert examples.question_ids == questions[questions.task == "contraction"].index[:3].tolist()
    target = torch.tensor(
        questions.loc[examples.question_ids, ["target_x", "target_y"]].to_numpy(), dtype=torch.float64
    )
    assert torch.equal(examples.targets, target)
    for solution in (examples.learned, examples.euclidean):
        assert (robot.end_effector(solution) - target).abs().max() < 1e-9

    # each is optimal for its own metric: no better under M than the other and vice versa
    def cost(q: torch.Tensor, M: torch.Tensor) -> torch.Tensor:
        return torch.einsum("ni,ij,nj->n", robot.wrap(q - examples.starts), M, robot.wrap(q - examples.starts))

    assert (cost(examples.learned, PLANAR_M) <= cost(examples.euclidean, PLANAR_M) + 1e-12).all()
    assert (
        cost(examples.euclidean, torch.eye(3, dtype=torch.float64))
        <= cost(examples.learned, torch.eye(3, dtype=torch.float64)) + 1e-12
    ).all()
    assert not torch.allclose(examples.learned, examples.euclidean)  # this metric changes the answer
    # the favourite, from responses.csv directly
    answers = dataset.data.responses
    answers = answers[(answers.criterion == "closeness") & answers.question_id.isin(examples.question_ids)]
    counts = answers.groupby(["question_id", "choice"]).size().unstack(fill_value=0)
    for i, qid in enumerate(examples.question_ids):
        best = int(counts.loc[qid].idxmax())
        columns = [f"choice{best}_{name}" for name in robot.joint_names]
        assert examples.favourite[i].tolist() == questions.loc[qid, columns].tolist()
        assert examples.favourite_share[i].item() == pytest.approx(counts.loc[qid].max() / counts.loc[qid].sum())
    with pytest.raises(MetricLearnError, match=r"M of shape \(2, 2\) for planar3; expected \(3, 3\)"):
        question_solutions(robot, dataset, torch.eye(2, dtype=torch.float64))


def test_planar_arm_drawing_draws_the_robots_link_points_in_the_papers_colours():
    robot, _, examples = _examples("planar3", "closeness", "contraction", PLANAR_M, 4)
    figure = examples_figure(robot, examples, PLANAR_M, title="planar3")
    assert len(figure.axes) == 4 + 1  # four panels and the tiles
    for i, ax in enumerate(figure.axes[:4]):
        lines = [line for line in ax.get_lines() if len(line.get_xydata()) == 4]
        drawn = dict(zip(["start", "euclidean", "favourite", "metric"], lines))
        for key, q in [
            ("start", examples.starts[i]),
            ("euclidean", examples.euclidean[i]),
            ("metric", examples.learned[i]),
        ]:
            np.testing.assert_allclose(drawn[key].get_xydata(), _planar_points(q), atol=1e-12)
        assert drawn["metric"].get_color() == "#ff7f0e" and drawn["euclidean"].get_color() == "#999999"
        target = [line for line in ax.get_lines() if line.get_color() == "red"]
        assert target and tuple(target[0].get_xydata()[0]) == tuple(examples.targets[i].tolist())
    png = png_bytes(figure, dpi=100)
    pixels = _pixels(png)
    assert pixels.shape[:2] == (round(figure.get_figheight() * 100), round(figure.get_figwidth() * 100))
    for colour in (ORANGE, GRAY, RED, BLUE, BLACK):
        assert _count(pixels, colour) > 50, colour


def test_jaco7_is_rendered_from_two_cameras_with_its_solutions_overlaid():
    # contraction: an expansion's target is a book in the shelf, which the four hands overlaid there hide
    robot, dataset, examples = _examples("jaco7", "closeness", "contraction", JACO_M, 2)
    # solved and drawn in the dataset's bookshelf, clear of it by Kinova's meshes (FCL), not only by the proxy
    assert examples.scene == SCENES[dataset.data.metadata["scene"]["name"]]()
    clearance = mesh_clearance(robot, torch.cat([examples.learned, examples.euclidean]), examples.scene).distance
    assert (clearance > -1e-6).all(), clearance
    figure = examples_figure(robot, examples, JACO_M)
    assert len(figure.axes) == 2 * 2 + 1
    front, right = figure.axes[0], figure.axes[1]
    assert "front view" in front.get_title() and "right view" in right.get_title()
    panel = [examples.starts[0], examples.euclidean[0], examples.favourite[0], examples.learned[0]]
    colors = [to_rgba(ARM_STYLES[key]["color"], RENDER_ALPHA) for key in ("start", "euclidean", "favourite", "metric")]
    for ax, camera in ((front, "front"), (right, "right")):
        drawn = ax.get_images()[0].get_array()
        expected = render_configurations(
            robot, torch.stack(panel), examples.scene, examples.targets[0], camera, RENDER_PIXELS, colors
        )
        assert np.array_equal(np.asarray(drawn), expected)
    reds = expected[..., 0].astype(int) - expected[..., 1:].max(-1)
    assert (reds > 120).sum() > 5  # the target
    with pytest.raises(MetricLearnError, match="no panels"):
        arm_figure(robot, [])


def test_panels_with_their_own_metric_have_its_tiles_below_them(planar3):
    starts = planar3.sample(3, torch.Generator().manual_seed(1))
    target = torch.tensor([1.2, 0.5], dtype=torch.float64)
    panels = [
        ArmPanel(starts[0], target, starts[1], starts[2], matrix=M, title=name)
        for name, M in (("correlated", PLANAR_M), ("Euclidean", torch.eye(3, dtype=torch.float64)))
    ]
    figure = arm_figure(planar3, panels)
    figure.canvas.draw()
    arms, tiles = figure.axes[0::2], figure.axes[1::2]
    assert [ax.get_title() for ax in arms] == ["correlated", "Euclidean"] and [len(ax.texts) for ax in tiles] == [9, 9]
    for arm, tile in zip(arms, tiles):  # each metric's tiles under its own panel
        above, below = arm.get_position(), tile.get_position()
        assert below.y1 <= above.y0 and below.x0 < above.x1 and above.x0 < below.x1
    assert tiles[0].texts[1].get_text() == f"{PLANAR_M[0, 1] / math.sqrt(PLANAR_M[0, 0] * PLANAR_M[1, 1]):.2f}"


def test_solution_curve_lies_on_the_target_and_every_start_is_joined_to_its_projection(planar3):
    target = torch.tensor([1.0, 0.8], dtype=torch.float64)
    s, q = curve_points(planar3, target, samples=800)
    assert (planar3.end_effector(q) - target).abs().max() < 1e-9 and bool(planar3.within_limits(q).all())
    assert s[0] == 0 and bool((s[1:] >= s[:-1]).all()) and s[-1] > 3.0
    starts = planar3.sample(12, torch.Generator().manual_seed(3))
    figure = solution_curve_figure(planar3, target, PLANAR_M, starts)
    assert len(figure.axes[0].collections) == 4  # the curve, the segments, the starts, the solutions
    solved = project(planar3, PLANAR_M, starts, EndEffectorPosition(target)).q
    # the segments: every start's, along start + t wrap(solution - start), cut where the shoulder crosses +-pi
    segments = seam_segments(planar3, starts, solved)
    lengths = sum(np.linalg.norm(segment[1] - segment[0]) for segment in segments)
    assert lengths == pytest.approx(planar3.wrap(solved - starts).norm(dim=-1).sum().item(), rel=1e-9)
    assert len(starts) < len(segments) < 2 * len(starts)  # some, not all, cross the seam with this seed
    assert all(abs(segment[:, 0]).max() <= math.pi + 1e-9 for segment in segments)
    ends = {tuple(np.round(segment[-1], 9)) for segment in segments}
    assert ends >= {tuple(np.round(q, 9)) for q in solved.numpy()}
    pixels = _pixels(png_bytes(figure, dpi=60))
    assert pixels.shape[:2] == (round(5.2 * 60), round(6.4 * 60)) and pixels.std() > 0.05
    with pytest.raises(MetricLearnError, match="no solution curve"):
        curve_points(planar3, torch.tensor([3.0, 0.0], dtype=torch.float64))


def test_kl_bars_put_the_papers_numbers_beside_the_sweeps_with_error_bars_where_given():
    bars = pd.DataFrame(
        {
            "robot": ["planar3"] * 4,
            "criterion": ["closeness"] * 4,
            "task": ["contraction"] * 2 + ["expansion"] * 2,
            "bar": ["Euclidean", "full"] * 2,
            "kl": [26.7, 1.26, 3.97, 1.17],
            "lower": [20.0, 1.0, np.nan, 0.9],
            "upper": [30.0, 1.5, np.nan, 1.4],
        }
    )
    figure = kl_bars_figure(bars)
    [ax] = figure.axes
    heights = [patch.get_height() for patch in ax.patches]
    paper = PAPER_KL["planar3"]["closeness"]
    # bar by bar: Euclidean, full, paper Euclidean, paper full, each over the two cells
    assert heights == pytest.approx(
        [
            26.7,
            3.97,
            1.26,
            1.17,
            paper["contraction"][0],
            paper["expansion"][0],
            paper["contraction"][1],
            paper["expansion"][1],
        ]
    )
    caps = [c for c in ax.containers if type(c).__name__ == "ErrorbarContainer"]
    assert [len(c.lines[2][0].get_segments()) for c in caps] == [1, 2]  # Euclidean one interval, full two
    assert _count(_pixels(png_bytes(figure, dpi=60)), ORANGE) > 50
    with pytest.raises(MetricLearnError, match=r"\['kl'\] missing"):
        kl_bars_figure(bars.drop(columns="kl"))


def test_saving_twice_gives_the_same_bytes_and_no_dates(tmp_path, planar3):
    starts = planar3.sample(6, torch.Generator().manual_seed(0))

    def figures():
        target = torch.tensor([1.2, 0.5], dtype=torch.float64)
        panel = ArmPanel(starts[0], target, starts[1], starts[2], matrix=PLANAR_M, title="one")
        return {
            "arm": arm_figure(planar3, [panel, panel]),
            "curve": solution_curve_figure(planar3, target, PLANAR_M, starts),
            "grid": metric_grid([("a", PLANAR_M), ("b", torch.eye(3, dtype=torch.float64))]),
        }

    first = {name: save_figure(figure, tmp_path / f"first_{name}") for name, figure in figures().items()}
    second = {
        name: save_figure(figure, tmp_path / "not" / "yet" / f"second_{name}", dpi=150)
        for name, figure in figures().items()
    }  # folders made
    for name in first:
        for a, b in zip(first[name], second[name]):
            assert a.read_bytes() == b.read_bytes(), a
        png, pdf = first[name]
        assert png.read_bytes().startswith(b"\x89PNG") and pdf.read_bytes().startswith(b"%PDF")
        assert b"CreationDate" not in pdf.read_bytes() and b"matplotlib" not in png.read_bytes().lower()


@pytest.mark.parametrize("robot", ["planar3", "jaco7"])
def test_a_training_run_logs_the_solution_drawing(robot, planar3_dataset, tmp_path):
    choices = {
        "planar3": [f"dataset.path={planar3_dataset}"],  # full metric, naturalness contraction
        "jaco7": ["dataset=jaco7_sim", "metric=diagonal", "criterion=closeness", "task=expansion"],
    }[robot]
    overrides = [*choices, "trainer.enable_progress_bar=false"]
    record = run(compose_config("config", *overrides), tmp_path, overrides)
    [events] = glob.glob(str(tmp_path / "tensorboard" / "events.out.tfevents.*"))
    accumulator = EventAccumulator(events, size_guidance={"images": 0})
    accumulator.Reload()
    assert {"metric/heatmap", "examples/solutions"} <= set(accumulator.Tags()["images"])
    [image] = accumulator.Images("examples/solutions")
    assert image.step == record["iterations"]
    pixels = _pixels(image.encoded_image_string)
    views = 1 if robot == "planar3" else 2
    assert (
        pixels.shape[:2] == (image.height, image.width) and image.width > EXAMPLE_QUESTIONS * views * image.height / 3
    )
    for colour in (ORANGE, GRAY, RED, BLUE, BLACK):
        assert _count(pixels, colour) > 20, colour
