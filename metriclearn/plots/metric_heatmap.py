"""A metric as a heat-map in the paper's style: joint costs on the diagonal, correlations off it.

Diagonal tiles show the joint costs M_ii (blue, darker = more expensive, relative to the most
expensive joint); off-diagonal tiles show the correlations R_ij, green for positive and red
for negative, stronger colour for larger |R_ij|. Every tile carries its number.

Standalone: ``python -m metriclearn.plots.metric_heatmap RUN/metrics.json -o metric.png``.

>>> import torch
>>> figure = metric_heatmap(torch.eye(3, dtype=torch.float64), joint_names=["shoulder", "elbow", "wrist"])
>>> len(figure.axes[0].texts)
9
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from metriclearn.errors import MetricLearnError

__all__ = ["main", "metric_grid", "metric_heatmap", "tile_colors"]

_COST = np.array([0.16, 0.40, 0.75])  # blue
_POSITIVE = np.array([0.10, 0.60, 0.20])  # green
_NEGATIVE = np.array([0.80, 0.10, 0.10])  # red
_WHITE = np.ones(3)


def tile_colors(matrix: np.ndarray) -> np.ndarray:
    """RGB colours of the tiles of M (d, d): (d, d, 3) in [0, 1]."""
    costs = np.diag(matrix)
    r = matrix / np.sqrt(np.outer(costs, costs))
    strength = np.where(np.eye(len(costs), dtype=bool), costs[:, None] / costs.max(), np.abs(r))
    hue = np.where(
        np.eye(len(costs), dtype=bool)[..., None], _COST, np.where((r >= 0)[..., None], _POSITIVE, _NEGATIVE)
    )
    return _WHITE + np.clip(strength, 0.0, 1.0)[..., None] * (hue - _WHITE)


def metric_heatmap(
    matrix: torch.Tensor | np.ndarray | Sequence[Sequence[float]],
    joint_names: Sequence[str] | None = None,
    title: str | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Draw M (d, d) as the paper's cost/correlation tiles; returns the figure (a new one unless `ax` is given)."""
    m = np.asarray(torch.as_tensor(matrix, dtype=torch.float64).detach().cpu())
    if m.ndim != 2 or m.shape[0] != m.shape[1] or not np.all(np.isfinite(m)) or np.any(np.diag(m) <= 0):
        raise MetricLearnError(
            f"metric_heatmap expects a finite square matrix with a positive diagonal, got {m.tolist()}"
        )
    d = m.shape[0]
    names = list(joint_names) if joint_names is not None else [f"q{i + 1}" for i in range(d)]
    if len(names) != d:
        raise MetricLearnError(f"metric_heatmap: {len(names)} joint names {names} for a {d}x{d} matrix")
    if ax is None:
        figure = Figure(figsize=(1.0 + 0.9 * d, 0.8 + 0.9 * d), layout="constrained")
        ax = figure.add_subplot()
    else:
        figure = ax.figure
    colors = tile_colors(m)
    ax.imshow(colors, interpolation="nearest")
    costs = np.diag(m)
    r = m / np.sqrt(np.outer(costs, costs))
    text_size = max(7.0, 11.0 - d / 2)
    for i in range(d):
        for j in range(d):
            value = costs[i] if i == j else r[i, j]
            dark = colors[i, j].mean() < 0.5  # white numbers on dark tiles
            ax.text(
                j,
                i,
                f"{value:.2f}",
                ha="center",
                va="center",
                fontsize=text_size,
                color="white" if dark else "black",
                weight="bold" if i == j else None,
            )
    ax.set_xticks(range(d), names, rotation=45 if d > 4 else 0, ha="right" if d > 4 else "center")
    ax.set_yticks(range(d), names)
    edges = np.arange(-0.5, d)  # white lines around the tiles (lines, not a minor-tick grid: no tick objects)
    ax.hlines(edges, -0.5, d - 0.5, colors="white", linewidth=2)
    ax.vlines(edges, -0.5, d - 0.5, colors="white", linewidth=2)
    ax.set_title(title if title is not None else "costs (diagonal), correlations (green +, red -)", fontsize=9)
    return figure


def metric_grid(
    matrices: Sequence[tuple[str, torch.Tensor | np.ndarray | Sequence[Sequence[float]]]],
    joint_names: Sequence[str] | None = None,
    columns: int = 4,
) -> Figure:
    """Several metrics' tiles in a grid, `columns` per row: `matrices` are (title, M) pairs of one size d."""
    if not matrices:
        raise MetricLearnError("metric_grid: no matrices; expected at least one (title, M) pair")
    d = len(matrices[0][1])
    columns = min(columns, len(matrices))
    rows = -(-len(matrices) // columns)
    # a row is taller than a column is wide by the title and the rotated joint names under the tiles
    figure = Figure(figsize=(columns * (1.0 + 0.9 * d), rows * (1.6 + 0.9 * d)), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).flatten()
    for ax, (title, matrix) in zip(axes, matrices):
        metric_heatmap(matrix, joint_names, title=title, ax=ax)
    for ax in axes[len(matrices) :]:
        ax.set_axis_off()
    return figure


def main(argv: Sequence[str] | None = None) -> None:
    """Render the metric of a training run's metrics.json to an image file."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("metrics_json", type=Path, help="a run's metrics.json (keys 'matrix', 'joint_names')")
    parser.add_argument("-o", "--output", type=Path, default=Path("metric.png"), help="image file to write")
    args = parser.parse_args(argv)
    try:
        record = json.loads(args.metrics_json.read_text())
        matrix, names = record["matrix"], record.get("joint_names")
    except (OSError, ValueError, KeyError) as exc:
        raise MetricLearnError(f"{args.metrics_json}: expected a metrics.json with a 'matrix' key ({exc})") from None
    title = (
        " ".join(str(record[k]) for k in ("robot", "criterion", "task", "metric") if record.get(k) is not None) or None
    )
    metric_heatmap(matrix, names, title=title).savefig(args.output, dpi=150)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
