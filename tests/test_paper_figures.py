"""scripts/paper_figures.py's figures: each drawn headless (Agg), not blank, of its registered size; --only's errors."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from metriclearn.errors import MetricLearnError
from metriclearn.plots.figure_settings import FAST
from metriclearn.plots.paper_registry import FIGURES, draw_figure

DPI = 30  # small pictures: the size and the ink are what is checked


def _pixels(name: str) -> np.ndarray:
    """Figure `name` (FAST) drawn once by Agg, no display, at DPI: (height, width, 3) in [0, 1]."""
    figure = draw_figure(name, FAST)
    figure.set_dpi(DPI)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3] / 255.0


@pytest.mark.parametrize("name", list(FIGURES))
def test_every_paper_figure_is_drawn_headless_not_blank_and_of_its_size(name, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    pixels = _pixels(name)
    width, height = FIGURES[name].size
    assert abs(pixels.shape[0] - height * DPI) <= 1 and abs(pixels.shape[1] - width * DPI) <= 1, pixels.shape
    ink = (pixels < 0.9).any(-1).mean()  # share of pixels that are not (near) white
    colours = len(np.unique((pixels * 16).astype(int).reshape(-1, 3), axis=0))
    assert 0.02 < ink < 0.9 and colours > 8, (ink, colours)


def test_an_unknown_figure_is_refused_by_name():
    with pytest.raises(MetricLearnError, match=r"figure 'fig1': unknown; expected one of cover, "):
        draw_figure("fig1", FAST)
