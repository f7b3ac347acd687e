"""A fitted mixture as figures: its participants' posterior classes, and its components' tiles.

`responsibilities_figure` draws the posterior class probabilities (P, K) as a grey-scale image,
one row per participant (labelled with their id), one column per component, each tile carrying
its probability; a row's recorded group, when given, is marked beside its id. `component_grid`
is `metric_grid` of the components' records (``MixtureFit.record()["components"]``, as a mixture
run's metrics.json holds them), titled with their weight and beta (a beta = 0 component, M = 0,
shows its family's unit matrix).

>>> import torch
>>> figure = responsibilities_figure(torch.tensor([[0.9, 0.1], [0.2, 0.8]]), ["p01", "p02"], ["full", "euclidean"])
>>> [t.get_text() for t in figure.axes[0].get_yticklabels()]
['p01', 'p02']
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from matplotlib.figure import Figure

from metriclearn.errors import MetricLearnError
from metriclearn.plots.metric_heatmap import metric_grid

__all__ = ["component_grid", "component_tiles", "responsibilities_figure"]


def responsibilities_figure(
    responsibilities: torch.Tensor | np.ndarray,
    participant_ids: Sequence[str],
    labels: Sequence[str],
    title: str | None = None,
    recorded: Sequence[str] | None = None,
) -> Figure:
    """Participants x components posterior probabilities (P, K) as an image; `recorded` ids get a ``(E)`` mark."""
    r = np.asarray(torch.as_tensor(responsibilities, dtype=torch.float64))
    if r.ndim != 2 or r.shape != (len(participant_ids), len(labels)):
        raise MetricLearnError(
            f"responsibilities_figure: probabilities of shape {r.shape} for {len(participant_ids)} participants "
            f"and {len(labels)} components; expected (participants, components)"
        )
    p, k = r.shape
    # wide enough for the two-line title, which constrained layout does not shrink
    figure = Figure(figsize=(max(3.6, 1.6 + 1.1 * k), 1.0 + 0.22 * p), layout="constrained")
    ax = figure.add_subplot()
    ax.imshow(r, cmap="Greys", vmin=0.0, vmax=1.0, aspect="auto", interpolation="nearest")
    for i in range(p):
        for j in range(k):
            ax.text(
                j,
                i,
                f"{r[i, j]:.2f}",
                ha="center",
                va="center",
                fontsize=7,
                color="white" if r[i, j] > 0.5 else "black",
            )
    minded = set(recorded or ())
    names = [f"{who} (E)" if who in minded else who for who in participant_ids]
    ax.set_yticks(range(p), names, fontsize=7)
    ax.set_xticks(range(k), labels, fontsize=8)
    subtitle = "posterior class per participant" + ("\n(E): recorded Euclidean-minded" if recorded is not None else "")
    ax.set_title(f"{title}\n{subtitle}" if title else subtitle, fontsize=9)
    return figure


def component_tiles(components: Sequence[Mapping]) -> list[tuple[str, list[list[float]]]]:
    """(title, M) of each component record (``MixtureFit.record()["components"]``, a mixture run's metrics.json):
    titled with its position, label, weight and beta; a beta = 0 component by its family's unit matrix."""
    return [
        (
            f"{k} {c['label']}\nweight {c['weight']:.2f}, beta {c['beta']:.2f}",
            c["matrix"] if c["beta"] > 0 else c["unit_matrix"],
        )
        for k, c in enumerate(components, start=1)
    ]


def component_grid(components: Sequence[Mapping], joint_names: Sequence[str] | None = None) -> Figure:
    """The tiles of a mixture's components in one row (`component_tiles`)."""
    tiles = component_tiles(components)
    return metric_grid(tiles, joint_names, columns=len(tiles))
