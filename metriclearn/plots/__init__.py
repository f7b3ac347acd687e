"""Figures in the paper's style (matplotlib, no pyplot state): metric tiles, arm drawings, KL bars, intervals, power curves.

Inside: `metric_heatmap` (M as the paper's tiles: joint costs on the diagonal, correlations
off it; also a command line, ``python -m metriclearn.plots.metric_heatmap RUN/metrics.json``)
and `metric_grid` (several metrics' tiles), `arm_figure` / `examples_figure` (arms drawn as in
the paper: start black, Euclidean's solution gray, the metric's orange, the target red;
planar3 in its plane, jaco7 rendered from its meshes through two cameras: `arm_render`, `cameras`), `scene_figure` / `draw_scene` (an arm's
goals in its scene: the bookshelf, the table, obstacles), `solution_curve_figure` (planar3's
C-space solution curve of a target, with projections from many starts), `kl_bars_figure`
(Tables I/II as bars with intervals, the paper's numbers beside them), `interval_figure` (a
bootstrap's 95% intervals per quantity, `metriclearn-evaluate evaluation=bootstrap`),
`recovery_figure` (alignment of a recovered metric against participants, a power study's figure),
`heldout_bars_figure` (the start-dependence experiment's held-out KL per band), `yaw_correlation_figure`
(its fitted corr[joint_2, joint_4] over the shoulder yaw per study size),
`responsibilities_figure` and `component_grid` (a fitted mixture's posterior classes and its components' tiles), `save_figure` (PNG and PDF with the same bytes on every run), `png_bytes` and `save_png`.
`metriclearn.plots` is imported on first use, so ``import metriclearn`` needs no matplotlib; a
`metriclearn-train` run logs the tiles and example solutions to TensorBoard at its end
(`metriclearn.cli.tensorboard_summary.TensorBoardSummary`); `metriclearn.reports.sweep_report` puts them all in one
HTML file.

>>> from metriclearn.plots import metric_heatmap
>>> metric_heatmap([[1.0, 0.5], [0.5, 2.0]]).axes[0].get_title() != ""
True
"""

from metriclearn.plots.arm_drawing import ArmPanel, arm_figure, examples_figure
from metriclearn.plots.files import png_bytes, save_figure, save_png
from metriclearn.plots.interval_chart import interval_figure
from metriclearn.plots.kl_bars import kl_bars_figure, with_paper_bars
from metriclearn.plots.metric_heatmap import metric_grid, metric_heatmap
from metriclearn.plots.power_curve import recovery_figure
from metriclearn.plots.responsibilities import component_grid, responsibilities_figure
from metriclearn.plots.scene_drawing import draw_scene, scene_figure
from metriclearn.plots.solution_curve import solution_curve_figure
from metriclearn.plots.start_dependence_chart import heldout_bars_figure
from metriclearn.plots.yaw_correlation import yaw_correlation_figure

__all__ = [
    "ArmPanel",
    "arm_figure",
    "component_grid",
    "examples_figure",
    "heldout_bars_figure",
    "interval_figure",
    "kl_bars_figure",
    "metric_grid",
    "metric_heatmap",
    "png_bytes",
    "recovery_figure",
    "responsibilities_figure",
    "save_figure",
    "save_png",
    "scene_figure",
    "draw_scene",
    "solution_curve_figure",
    "with_paper_bars",
    "yaw_correlation_figure",
]
