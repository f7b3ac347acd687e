"""Every figure of the paper the project reproduces, by name: ``scripts/paper_figures.py`` draws them.

`FIGURES` maps a name to a `PaperFigure`: the function that draws it from `FigureSettings`,
the paper's figure label (``fig:...`` in its LaTeX source) and the figure's size in inches,
which its PNG has at any dpi (size * dpi pixels). docs/figures.md shows each beside the paper's
caption.

>>> sorted(FIGURES)[:3]
['cheap_shoulder', 'constant_problems', 'contraction_expansion']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from matplotlib.figure import Figure

from metriclearn.errors import MetricLearnError
from metriclearn.plots.figure_settings import FigureSettings
from metriclearn.plots.manifold_projections import cheap_shoulder_manifolds, correlation_manifolds
from metriclearn.plots.paper_jaco import constant_problems, cover, seven_dof_differences, wrist_roll
from metriclearn.plots.paper_planar import contraction_expansion, intuitive_effects, learned_planar3, learned_tiles
from metriclearn.plots.table_bars import tables_figure

__all__ = ["FIGURES", "PaperFigure", "draw_figure"]


@dataclass(frozen=True)
class PaperFigure:
    """How to draw one figure (`draw`), which of the paper's it is (`label`) and its size (width, height) in inches."""

    draw: Callable[[FigureSettings], Figure]
    label: str
    size: tuple[float, float]


FIGURES: dict[str, PaperFigure] = {
    "cover": PaperFigure(cover, "fig:cover", (8.3, 4.3)),
    "seven_dof_differences": PaperFigure(seven_dof_differences, "fig:7dof_difference", (20.0, 2.5)),
    "contraction_expansion": PaperFigure(contraction_expansion, "fig:Preliminaries", (12.0, 2.9)),
    "intuitive_effects": PaperFigure(intuitive_effects, "fig:Intuitive", (21.6, 5.06)),
    "cheap_shoulder": PaperFigure(cheap_shoulder_manifolds, "fig:CheapShoulder", (4.6, 9.7)),
    "correlations": PaperFigure(correlation_manifolds, "fig:Correlation", (12.6, 4.7)),
    "learned_planar3": PaperFigure(learned_planar3, "fig:LearnResults", (9.6, 5.06)),
    "learned_tiles": PaperFigure(learned_tiles, "fig:LearnResults (the learned metrics)", (14.8, 8.6)),
    "wrist_roll": PaperFigure(wrist_roll, "fig:Learned7DOF", (8.3, 4.3)),
    "constant_problems": PaperFigure(constant_problems, "fig:constantproblems", (16.3, 4.3)),
    "tables": PaperFigure(tables_figure, "tab:kl, tab:kl_7dof", (7.5, 6.2)),
}


def draw_figure(name: str, settings: FigureSettings) -> Figure:
    """Draw the figure `name` of `FIGURES`; MetricLearnError naming the known ones for any other name."""
    if name not in FIGURES:
        raise MetricLearnError(f"figure {name!r}: unknown; expected one of {', '.join(FIGURES)}")
    return FIGURES[name].draw(settings)
