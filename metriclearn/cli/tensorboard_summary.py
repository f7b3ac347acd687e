"""`TensorBoardSummary`: the end-of-fit TensorBoard entries of a `MetricLearner` run, as a Lightning Callback.

At the end of training, with a `TensorBoardLogger`, it writes the learned metric as a heat-map
image in the paper's style (``metric/heatmap``; a conditional metric's at the first training
start, and no example drawing, whose projection takes one M), the arm drawing of the first `EXAMPLE_QUESTIONS`
questions of the fitted (criterion, task) (``examples/solutions``: the start black, the
learned metric's solution orange, Euclidean's gray, the participants' favourite dashed blue,
the target red; `metriclearn.analysis.solution_examples`; drawn when the Trainer's datamodule is a
`PreferenceDataModule`, as `metriclearn-train`'s is) and the run's hyper-parameters with ``hp/``
metrics (the final train and validation KL, learned and Euclidean, the condition number and
whether the fit converged) for TensorBoard's hparams view. There the run's choices (robot,
criterion, task, metric, normalization) come first, then the metric's options and the solver's
settings. `metriclearn-train` adds it to its Trainer; with any other logger it does nothing.

A mixture run (``metric=mixture``: no Trainer, EM) writes its entries with `mixture_summary`:
the components' tiles (``mixture/components``), the participants' posterior classes
(``mixture/responsibilities``), the log-likelihood at every EM iteration of the kept restart
(``mixture/log_likelihood``) and its hparams with ``hp/`` metrics (the log-likelihood per answer,
BIC, whether EM converged).

>>> hparams_order({"lr": 1.0, "task": "expansion", "robot": "planar3", "metric": "full"})
['robot', 'task', 'metric', 'lr']
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import lightning as L
import torch
from lightning.pytorch.loggers import TensorBoardLogger

from metriclearn import robots
from metriclearn.analysis.solution_examples import question_solutions
from metriclearn.data import PreferenceDataset
from metriclearn.learning.mixture import MixtureFit
from metriclearn.plots.arm_drawing import examples_figure
from metriclearn.plots.metric_heatmap import metric_heatmap
from metriclearn.plots.responsibilities import component_grid, responsibilities_figure

__all__ = ["EXAMPLE_QUESTIONS", "RUN_CHOICES", "TensorBoardSummary", "hparams_order", "mixture_summary"]

RUN_CHOICES = ("robot", "criterion", "task", "metric", "normalization")
# callback_metrics logged by MetricLearner, reported as hp/<name with _ for />
_HP_METRICS = (
    "train/kl",
    "train/kl_mean",
    "train/kl_euclidean",
    "val/kl",
    "val/kl_mean",
    "val/kl_euclidean",
    "metric/condition_number",
)
#: Questions drawn in ``examples/solutions``: two projections each, a second or so for jaco7.
EXAMPLE_QUESTIONS = 4


def hparams_order(hparams: Mapping[str, Any]) -> list[str]:
    """The keys of `hparams` as the hparams view lists them: RUN_CHOICES first, the rest in their own order."""
    return [k for k in RUN_CHOICES if k in hparams] + [k for k in hparams if k not in RUN_CHOICES]


class TensorBoardSummary(L.Callback):
    """Heat-map and hparams of a fitted `MetricLearner`, written when training ends."""

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        logger = trainer.logger
        if not isinstance(logger, TensorBoardLogger):
            return
        h = pl_module.hparams
        title = " ".join(str(x) for x in (h.robot, h.criterion, h.task, h.metric) if x is not None)
        fitted = getattr(trainer.datamodule, "train_dataset", None)
        conditional = pl_module.metric.conditional
        step = pl_module.iterations  # the last iteration, on the training scalars' axis
        if not conditional or isinstance(fitted, PreferenceDataset):  # a conditional M needs a start
            start = fitted.batch()["start"][0] if conditional else None  # the first training start's M
            with torch.no_grad():
                figure = metric_heatmap(pl_module.metric.matrix(start), h.joint_names, title=title or None)
            logger.experiment.add_figure("metric/heatmap", figure, global_step=step)
        # the example solutions project with one M (not yet with one per start)
        if isinstance(fitted, PreferenceDataset) and not conditional:
            # every question of the (criterion, task), the held-out ones too, in the dataset's order
            questions = PreferenceDataset(fitted.data, fitted.criterion, fitted.task, participants=fitted.participants)
            robot = robots.load(fitted.robot_name)
            matrix = pl_module.metric.matrix().detach()
            examples = question_solutions(robot, questions, matrix, EXAMPLE_QUESTIONS)
            drawing = examples_figure(robot, examples, matrix, title=f"{title}: learned (orange) vs Euclidean (gray)")
            logger.experiment.add_figure("examples/solutions", drawing, global_step=step)
        logged = trainer.callback_metrics
        hp = {f"hp/{key.replace('/', '_')}": float(logged[key]) for key in _HP_METRICS if key in logged}
        hp["hp/converged"] = float(pl_module.converged)
        logger.log_hyperparams({k: h[k] for k in hparams_order(h)}, metrics=hp, step=step)


def mixture_summary(
    logger: TensorBoardLogger,
    fit: MixtureFit,
    record: Mapping[str, Any],
    recorded: Sequence[str] | None = None,
) -> None:
    """A mixture run's TensorBoard entries (module doc); `record` is its metrics.json (the run's choices, the
    components), `recorded` the dataset's Euclidean-minded ids of the cell (marked in the responsibilities)."""
    title = " ".join(str(record[k]) for k in ("robot", "criterion", "task", "metric") if record.get(k) is not None)
    step = len(fit.trace) - 1
    experiment = logger.experiment
    for iteration, value in enumerate(fit.trace):
        experiment.add_scalar("mixture/log_likelihood", value, global_step=iteration)
    experiment.add_figure("mixture/components", component_grid(record["components"], record["joint_names"]), step)
    labels = [f"{k} {c.label}" for k, c in enumerate(fit.components, start=1)]
    figure = responsibilities_figure(fit.responsibilities, fit.participant_ids, labels, title, recorded)
    experiment.add_figure("mixture/responsibilities", figure, global_step=step)
    choices = {k: record[k] for k in RUN_CHOICES if k in record}
    choices["components"] = ", ".join(c.label for c in fit.components)
    hp = {"hp/log_likelihood_per_answer": fit.log_likelihood_per_answer, "hp/bic": fit.bic}
    hp["hp/converged"] = float(fit.converged)
    logger.log_hyperparams(choices, metrics=hp, step=step)
    logger.finalize("success")
