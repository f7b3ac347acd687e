"""The paper's planar-arm figures drawn as arms: contraction against expansion, the nine effects, the learned metrics.

Each example is picked by a rule (`metriclearn.analysis.figure_problems.pick`) among seeded
problems drawn as the question generator draws them (`metriclearn.analysis.draws.draw_pairs`):
the problem at a quantile of the distance between the Euclidean and the metric's solutions.
The learned metrics are fitted to the shipped planar3 answers (`metriclearn.analysis.cell_fits.shipped_fits`,
the fit Tables I/II's bars show),
and their examples are the dataset's own questions, with the participants' favourite.

>>> len(EFFECT_METRICS), EFFECT_METRICS[0]
(9, 'cheap_shoulder:10')
"""

from __future__ import annotations

import torch
from matplotlib.figure import Figure

from metriclearn import robots
from metriclearn.analysis.cell_fits import shipped_data, shipped_fits
from metriclearn.analysis.draws import draw_pairs
from metriclearn.analysis.families import named_metric
from metriclearn.analysis.figure_problems import SolutionPair, compare_metrics, compare_solutions, pick
from metriclearn.analysis.solution_examples import question_solutions
from metriclearn.constraints import EndEffectorPosition
from metriclearn.data import PreferenceDataset
from metriclearn.plots.arm_drawing import ArmPanel, arm_figure
from metriclearn.plots.figure_settings import FigureSettings
from metriclearn.plots.metric_heatmap import metric_grid

__all__ = ["EFFECT_METRICS", "contraction_expansion", "intuitive_effects", "learned_planar3", "learned_tiles"]

#: The paper's Fig. "Intuitive", column by column.
EFFECT_METRICS = (
    "cheap_shoulder:10",
    "cheap_elbow:10",
    "cheap_wrist:10",
    "expensive_shoulder:10",
    "expensive_elbow:10",
    "expensive_wrist:10",
    "positive_shoulder_elbow:0.9",
    "positive_elbow_wrist:0.9",
    "negative_elbow_wrist:0.9",
)
#: Contraction against expansion: the metric, and the quantiles of the solutions' distance shown per task.
CONTRAST_METRIC, CONTRAST_QUANTILES = "cheap_shoulder:10", (0.5, 0.9)


def _problems(task: str, M: torch.Tensor, settings: FigureSettings, offset: int) -> tuple[SolutionPair, torch.Tensor]:
    """`settings.problems` seeded planar3 problems of `task`, solved with the Euclidean metric and M; their targets."""
    arm = robots.load("planar3")
    starts, targets = draw_pairs(arm, task, settings.problems, settings.generator(offset))
    return compare_solutions(arm, M, starts, EndEffectorPosition(targets)), targets


def _panel(pair: SolutionPair, targets: torch.Tensor, i: int, title: str, matrix=None) -> ArmPanel:
    return ArmPanel(pair.starts[i], targets[i], pair.euclidean[i], pair.metric[i], matrix=matrix, title=title)


def contraction_expansion(settings: FigureSettings) -> Figure:
    """Fig. "Preliminaries": per task, the problems at the median and the 90th percentile of how far apart the
    Euclidean and a cheap-shoulder metric's solutions are."""
    arm = robots.load("planar3")
    metric = named_metric(arm, CONTRAST_METRIC)
    panels = []
    for offset, task in enumerate(("contraction", "expansion")):
        pair, targets = _problems(task, metric.matrix, settings, offset)
        for quantile in CONTRAST_QUANTILES:
            i = pick(pair, quantile)
            title = f"{task}, {quantile:.0%} quantile\nsolutions {pair.distance[i]:.2f} rad apart"
            panels.append(_panel(pair, targets, i, title))
    title = f"contraction (left) against expansion (right): Euclidean (gray) and {metric.name} (orange)"
    return arm_figure(arm, panels, title=title, matrix=metric.matrix)


def intuitive_effects(settings: FigureSettings) -> Figure:
    """Fig. "Intuitive": the nine metrics of `EFFECT_METRICS`, each on the one of the same seeded contraction problems
    at the 90th percentile of its solutions' distance from Euclidean's, its tiles below."""
    arm = robots.load("planar3")
    starts, targets = draw_pairs(arm, "contraction", settings.problems, settings.generator(10))
    metrics = [named_metric(arm, spec) for spec in EFFECT_METRICS]
    pairs = compare_metrics(arm, torch.stack([m.matrix for m in metrics]), starts, EndEffectorPosition(targets))
    panels = [_panel(pair, targets, pick(pair, 0.9), m.name, m.matrix) for m, pair in zip(metrics, pairs)]
    return arm_figure(arm, panels, title="the intuitive effects of nine metrics (contraction problems)")


def learned_planar3(settings: FigureSettings) -> Figure:
    """Fig. "LearnResults": naturalness metrics fitted to the shipped planar3 answers, on the dataset's contraction and
    expansion questions at the median and the largest distance of learned from Euclidean, tiles below."""
    arm = robots.load("planar3")
    fits = shipped_fits("planar3", settings.replicates, settings.seed)
    panels = []
    for task in ("contraction", "expansion"):
        M = fits.matrices["naturalness", task]
        dataset = PreferenceDataset(shipped_data("planar3"), "naturalness", task)
        shown = question_solutions(arm, dataset, M, count=len(dataset))
        pair = SolutionPair(
            shown.starts,
            shown.euclidean,
            shown.learned,
            arm.wrap(shown.euclidean - shown.learned).abs().amax(-1),
            torch.ones(len(dataset), dtype=torch.bool),
        )
        for quantile in (0.5, 1.0):
            i = pick(pair, quantile)
            title = f"{task}, question {shown.question_ids[i]}\nfavourite {shown.favourite_share[i]:.0%} of answers"
            panels.append(
                ArmPanel(
                    shown.starts[i],
                    shown.targets[i],
                    shown.euclidean[i],
                    shown.learned[i],
                    shown.favourite[i],
                    M,
                    title,
                )
            )
    return arm_figure(arm, panels, title="learned naturalness metrics (orange) against Euclidean (gray)")


def learned_tiles(settings: FigureSettings) -> Figure:
    """The learned full metric of every (criterion, task) of the shipped planar3 answers as tiles."""
    fits = shipped_fits("planar3", settings.replicates, settings.seed)
    names = robots.load("planar3").joint_names
    matrices = [(f"{criterion} {task}", M) for (criterion, task), M in fits.matrices.items()]  # a row per task
    return metric_grid(matrices, names, columns=4)
