"""`MetricLearner`: the LightningModule that fits a metric to preference data by minimising the summed KL.

The loss is sum_i KL(f_i || softmax(-d_i)) - log_prior (the paper's objective, plus an
optional MAP term). The default optimiser is full-batch L-BFGS with a strong-Wolfe line
search, run under manual optimisation: each epoch is one `LBFGS.step` of up to `max_iter`
iterations whose closure Lightning may call many times; training stops at the first epoch
whose step ends on L-BFGS's own tolerance tests rather than its iteration/evaluation budget,
and a fit that never gets there warns. Adam (`max_iter` steps per epoch) is the alternative.

Logged per epoch: train (and validation) KL, summed and per-question mean, for the learned
metric and the fixed Euclidean baseline I/sqrt(d) on the same questions, M's eigenvalues
and condition number; at the end, with a TensorBoard logger, the metric heat-map image and
the hparams with ``hp/`` metrics.

>>> import torch
>>> learner = MetricLearner(metric="diagonal", dof=3)
>>> learner.metric.matrix().shape
torch.Size([3, 3])
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import lightning as L
import torch
from lightning.pytorch.loggers import TensorBoardLogger

from metriclearn.errors import MetricLearnError
from metriclearn.metrics import Euclidean, build_metric
from metriclearn.objective import kl_divergence
from metriclearn.plots.metric_heatmap import metric_heatmap

__all__ = ["OPTIMIZERS", "MetricLearner"]

OPTIMIZERS = ("lbfgs", "adam")
_PRIMITIVES = (str, int, float, bool, type(None))


class MetricLearner(L.LightningModule):
    """Learn an SPD metric from full batches {"start", "choices", "probs"} (see `metriclearn.data`).

    Args:
        metric: family name in `metriclearn.metrics.METRICS` ("euclidean", "diagonal", "full").
        dof: number of joints d.
        continuous: (d,) booleans marking continuous (wrapped) joints; None for none.
        normalization: "frobenius" (||M||_F = 1, the paper's model) or "free" (learned scale).
        metric_options: the family's own options (e.g. {"lkj_eta": 2.0} for "full"), primitives.
        optimizer: "lbfgs" (default) or "adam".
        lr: learning rate (L-BFGS: initial step length; 1 suits the strong-Wolfe search).
        max_iter: L-BFGS iterations per step (= per epoch) or Adam steps per epoch.
        tolerance_grad, tolerance_change: L-BFGS tolerances (max |gradient|; change in loss or
            step); Adam stops when the loss changes by less than tolerance_change.
        history_size: L-BFGS memory.
        joint_names, robot, criterion, task: descriptive, stored with the checkpoint and used in
            figure labels and hparams.

    After `fit`: `converged` (bool) and `iterations` (optimiser iterations in all).
    """

    def __init__(
        self,
        metric: str = "full",
        dof: int = 3,
        continuous: Sequence[bool] | None = None,
        normalization: str = "frobenius",
        metric_options: Mapping[str, str | int | float | bool | None] | None = None,
        optimizer: str = "lbfgs",
        lr: float = 1.0,
        max_iter: int = 20,
        tolerance_grad: float = 1e-9,
        tolerance_change: float = 1e-10,
        history_size: int = 20,
        joint_names: Sequence[str] | None = None,
        robot: str | None = None,
        criterion: str | None = None,
        task: str | None = None,
    ):
        super().__init__()
        options = dict(metric_options or {})
        bad = {k: v for k, v in options.items() if not isinstance(v, _PRIMITIVES)}
        if bad:
            raise MetricLearnError(f"metric_options must hold primitives (str, int, float, bool, None), got {bad!r}")
        if optimizer not in OPTIMIZERS:
            raise MetricLearnError(f"unknown optimizer {optimizer!r}; expected one of {list(OPTIMIZERS)}")
        if not isinstance(max_iter, int) or max_iter < 1:
            raise MetricLearnError(f"max_iter must be a positive int, got {max_iter!r}")
        continuous = None if continuous is None else [bool(c) for c in continuous]
        joint_names = None if joint_names is None else [str(n) for n in joint_names]
        self.save_hyperparameters(
            {"metric": metric, "dof": dof, "continuous": continuous, "normalization": normalization,
             "metric_options": options, "optimizer": optimizer, "lr": lr, "max_iter": max_iter,
             "tolerance_grad": tolerance_grad, "tolerance_change": tolerance_change, "history_size": history_size,
             "joint_names": joint_names, "robot": robot, "criterion": criterion, "task": task}
        )
        self.automatic_optimization = False  # L-BFGS needs its closure; see the module docstring
        self.metric = build_metric(metric, dof, continuous, normalization, **options)
        self.euclidean = Euclidean(dof, continuous)  # the fixed baseline I / sqrt(d), never trained
        self.converged = False
        self.iterations = 0

    # ----------------------------------------------------------------- objective
    def loss(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Summed KL minus the log prior (the training objective): ()."""
        return kl_divergence(self.metric, batch).sum() - self.metric.log_prior()

    @torch.no_grad()
    def evaluate(self, batch: Mapping[str, torch.Tensor]) -> dict[str, float]:
        """KL of the learned and the Euclidean metric on a batch, summed and per-question mean."""
        learned, euclidean = kl_divergence(self.metric, batch), kl_divergence(self.euclidean, batch)
        return {"kl": learned.sum().item(), "kl_mean": learned.mean().item(),
                "kl_euclidean": euclidean.sum().item(), "kl_euclidean_mean": euclidean.mean().item()}

    def _trainable(self) -> list[torch.nn.Parameter]:
        return [p for p in self.metric.parameters() if p.requires_grad]

    # ----------------------------------------------------------------- optimisation
    def configure_optimizers(self):
        params, h = self._trainable(), self.hparams
        if not params:  # e.g. the Frobenius-normalised Euclidean metric: nothing to fit
            return None
        if h.optimizer == "lbfgs":
            return torch.optim.LBFGS(params, lr=h.lr, max_iter=h.max_iter, max_eval=2 * h.max_iter,
                                     tolerance_grad=h.tolerance_grad, tolerance_change=h.tolerance_change,
                                     history_size=h.history_size, line_search_fn="strong_wolfe")
        return torch.optim.Adam(params, lr=h.lr)

    def _lbfgs_step(self, optimizer, batch: Mapping[str, torch.Tensor]) -> bool:
        """One L-BFGS step; True when it ended on a tolerance test (converged), not on its budget."""
        lbfgs = optimizer.optimizer
        state = lbfgs.state[lbfgs.param_groups[0]["params"][0]]
        iters, evals = state.get("n_iter", 0), state.get("func_evals", 0)

        def closure() -> torch.Tensor:
            optimizer.zero_grad()
            loss = self.loss(batch)
            self.manual_backward(loss)
            return loss

        optimizer.step(closure=closure)
        iters, evals = state["n_iter"] - iters, state["func_evals"] - evals
        self.iterations += iters
        return iters < self.hparams.max_iter and evals < 2 * self.hparams.max_iter

    def _adam_step(self, optimizer, batch: Mapping[str, torch.Tensor]) -> bool:
        """`max_iter` Adam steps; True when the loss changed by less than tolerance_change."""
        previous = None
        for _ in range(self.hparams.max_iter):
            optimizer.zero_grad()
            loss = self.loss(batch)
            self.manual_backward(loss)
            optimizer.step()
            self.iterations += 1
            if previous is not None and abs(previous - loss.item()) < self.hparams.tolerance_change:
                return True
            previous = loss.item()
        return False

    def _max_abs_grad(self, batch: Mapping[str, torch.Tensor]) -> float:
        params = self._trainable()
        if not params:
            return 0.0
        with torch.enable_grad():
            grads = torch.autograd.grad(self.loss(batch), params)
        return max(g.abs().max().item() for g in grads)

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        optimizer = self.optimizers() if self._trainable() else None
        if optimizer is None:
            self.converged = True
        elif self.hparams.optimizer == "lbfgs":
            self.converged = self._lbfgs_step(optimizer, batch)
        else:
            self.converged = self._adam_step(optimizer, batch)
        n = batch["probs"].shape[0]
        values = {f"train/{k}": v for k, v in self.evaluate(batch).items()}
        values["train/loss"] = self.loss(batch).item()
        values["train/max_abs_grad"] = self._max_abs_grad(batch)
        values.update(self._spectrum())
        self.log_dict(values, on_step=False, on_epoch=True, batch_size=n)
        if self.converged:
            self.trainer.should_stop = True

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        values = {f"val/{k}": v for k, v in self.evaluate(batch).items()}
        self.log_dict(values, on_step=False, on_epoch=True, batch_size=batch["probs"].shape[0])

    @torch.no_grad()
    def _spectrum(self) -> dict[str, float]:
        eigenvalues = torch.linalg.eigvalsh(self.metric.matrix())
        values = {f"metric/eigenvalue_{k}": v for k, v in enumerate(eigenvalues.tolist())}
        values["metric/condition_number"] = (eigenvalues[-1] / eigenvalues[0]).item()
        return values

    # ----------------------------------------------------------------- end of fit
    def on_train_end(self) -> None:
        if not self.converged:
            budget = f"{self.trainer.max_epochs} epochs x {self.hparams.max_iter} iterations"
            warnings.warn(f"{self.hparams.optimizer} did not converge within {budget}; the KL may be above the optimum "
                          "(raise trainer.max_epochs or optim.max_iter)", RuntimeWarning, stacklevel=2)
        if not isinstance(self.logger, TensorBoardLogger):
            return
        h = self.hparams
        title = " ".join(str(x) for x in (h.robot, h.criterion, h.task, h.metric) if x is not None)
        with torch.no_grad():
            figure = metric_heatmap(self.metric.matrix(), h.joint_names, title=title or None)
        self.logger.experiment.add_figure("metric/heatmap", figure, global_step=self.global_step)
        logged = self.trainer.callback_metrics
        hp = {f"hp/{key.replace('/', '_')}": float(logged[key]) for key in
              ("train/kl", "train/kl_mean", "train/kl_euclidean", "val/kl", "val/kl_mean", "val/kl_euclidean",
               "metric/condition_number") if key in logged}
        hp["hp/converged"] = float(self.converged)
        self.logger.log_hyperparams(dict(h), metrics=hp)
