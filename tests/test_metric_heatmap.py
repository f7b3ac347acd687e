"""The paper-style heat-map: tile colours and numbers, and the standalone command."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.plots.metric_heatmap import main, metric_heatmap, tile_colors


def test_tiles_are_blue_costs_green_positive_red_negative():
    m = np.array([[1.0, 0.6, -0.3], [0.6, 4.0, 0.0], [-0.3, 0.0, 2.0]])
    colors = tile_colors(m)
    r, g, b = colors[..., 0], colors[..., 1], colors[..., 2]
    assert b[1, 1] > r[1, 1] and b[1, 1] > g[1, 1]  # a cost tile is blue
    assert colors[1, 1].sum() < colors[2, 2].sum() < colors[0, 0].sum()  # darker = more expensive
    assert g[0, 1] > r[0, 1] and g[0, 1] > b[0, 1]  # positive: green
    assert r[0, 2] > g[0, 2] and r[0, 2] > b[0, 2]  # negative: red
    np.testing.assert_array_equal(colors[1, 2], np.ones(3))  # no correlation: white
    np.testing.assert_array_equal(colors, colors.transpose(1, 0, 2))


def test_numbers_are_costs_on_the_diagonal_and_correlations_off_it():
    m = torch.tensor([[1.0, 1.0], [1.0, 4.0]], dtype=torch.float64)
    figure = metric_heatmap(m, ["shoulder", "elbow"], title="t")
    texts = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in figure.axes[0].texts}
    assert texts == {(0, 0): "1.00", (1, 1): "4.00", (0, 1): "0.50", (1, 0): "0.50"}
    assert [t.get_text() for t in figure.axes[0].get_yticklabels()] == ["shoulder", "elbow"]
    with pytest.raises(MetricLearnError, match="positive diagonal"):
        metric_heatmap([[0.0, 0.0], [0.0, 1.0]])
    with pytest.raises(MetricLearnError, match="3 joint names"):
        metric_heatmap(m, ["a", "b", "c"])


def test_standalone_command_renders_a_metrics_json(tmp_path, capsys):
    record = {
        "matrix": [[0.5, 0.1], [0.1, 0.8]],
        "joint_names": ["a", "b"],
        "robot": "planar3",
        "criterion": "closeness",
    }
    (tmp_path / "metrics.json").write_text(json.dumps(record))
    main([str(tmp_path / "metrics.json"), "-o", str(tmp_path / "m.png")])
    assert (tmp_path / "m.png").read_bytes().startswith(b"\x89PNG")
    assert "wrote" in capsys.readouterr().out
