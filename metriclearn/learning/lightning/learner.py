"""`MetricLearner`: the LightningModule that fits a metric to preference data by minimising the summed KL.

The loss is sum_i KL(f_i || softmax(-d_i)) - log_prior (the paper's objective, plus an
optional MAP term). The default optimiser is full-batch L-BFGS with a strong-Wolfe line
search, run under manual optimisation: each epoch is what one `LBFGS.step` of up to `max_iter`
iterations runs, taken one iteration at a time (`metriclearn.learning.lightning.optimizer_iterations`, the same
iterates bit for bit); training stops at the first epoch that ends on L-BFGS's own tolerance
tests rather than its iteration/evaluation budget, and a fit that never gets there warns.
Adam (`max_iter` steps per epoch) is the alternative. Stopping is not enough to be converged:
the gradient norm at the final parameters must be within `gradient_tolerance` too (an Adam step
too large can stall far from the optimum). After the fit, whether the training answers identify
M at all is checked (`metriclearn.learning.fit_checks`); every doubt is a warning.

Logged for every optimiser iteration, from the initial metric (step 0), with the iteration as
the step (`metriclearn.learning.lightning.iterate_scalars`; an epoch's iterates are written at its end): train KL,
summed and per-question mean, for the learned metric and the fixed Euclidean baseline
I/sqrt(d) on the same questions, the loss, the largest |gradient|, M's eigenvalues and
condition number, and the epoch. Validation KL is logged once per epoch at the iteration
reached. The epoch's last values also go to ``trainer.callback_metrics`` (progress bar,
callbacks such as `metriclearn.cli.tensorboard_summary.TensorBoardSummary`), not to the logger.

>>> import torch
>>> learner = MetricLearner(metric="diagonal", dof=3)
>>> learner.metric.matrix().shape
torch.Size([3, 3])
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import lightning as L
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import add_checksum, read_checkpoint, reading_checkpoint, verify_checkpoint
from metriclearn.learning.fit_checks import (
    GRADIENT_TOLERANCE,
    hessian_condition_number,
    identifiability_warnings,
    stationarity_residual,
)
from metriclearn.learning.lightning.iterate_scalars import Iterate, iterate_scalars
from metriclearn.learning.lightning.optimizer_iterations import MemoisedClosure, lbfgs_iterations
from metriclearn.model.metrics import Euclidean, build_metric
from metriclearn.model.objective import per_question_kl as kl_divergence

__all__ = ["GRADIENT_TOLERANCE", "OPTIMIZERS", "MetricLearner"]

OPTIMIZERS = ("lbfgs", "adam")
_PRIMITIVES = (str, int, float, bool, type(None))


class MetricLearner(L.LightningModule):
    """Learn an SPD metric from full batches {"start", "choices", "probs"} (see `metriclearn.data`).

    Args:
        metric: family name in `metriclearn.model.metrics.METRICS` ("euclidean", "diagonal", "full").
        dof: number of joints d.
        continuous: (d,) booleans marking continuous (wrapped) joints; None for none.
        normalization: "frobenius" (||M||_F = 1, the paper's model) or "free" (learned scale).
        metric_options: the family's own options (e.g. {"lkj_eta": 2.0} for "full"), primitives.
        optimizer: "lbfgs" (default) or "adam".
        lr: learning rate (L-BFGS: initial step length; 1 suits the strong-Wolfe search).
        max_iter: L-BFGS iterations per epoch (what one `LBFGS.step` may run) or Adam steps per epoch.
        tolerance_grad, tolerance_change: L-BFGS tolerances (max |gradient|; change in loss or
            step); Adam stops when the loss changes by less than tolerance_change.
        history_size: L-BFGS memory.
        gradient_tolerance: how far from stationary the point reached may be and still count as
            converged, for both the loss's gradient norm in the parameters and the KL's projected
            gradient in M (`metriclearn.learning.fit_checks.stationarity_residual`, which a saturated
            parameterisation cannot hide); an optimiser that stops on its own tests (or Adam's loss
            change) further away is reported as not converged.
        joint_names, robot, criterion, task: descriptive, stored with the checkpoint and used in
            figure labels and hparams.

    After `fit`: `converged` (bool: the optimiser stopped on its tolerance tests, within
    `gradient_tolerance` of stationary), `iterations` (optimiser iterations in all),
    `gradient_norm` (of the loss in the parameters, at the final ones), `stationarity_residual`
    (the KL's projected gradient in M; None with a MAP prior, whose optimum is not the KL's),
    `hessian_condition_number` (of the KL's Hessian in M's free entries at the fit,
    `metriclearn.learning.fit_checks`; None when nothing is free) and `fit_warnings` (why the fit may not
    be trusted: not converged, data that do not identify M; each also raised as a RuntimeWarning).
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
        gradient_tolerance: float = GRADIENT_TOLERANCE,
        joint_names: Sequence[str] | None = None,
        robot: str | None = None,
        criterion: str | None = None,
        task: str | None = None,
    ):
        super().__init__()
        metric_options = dict(metric_options or {})
        bad = {k: v for k, v in metric_options.items() if not isinstance(v, _PRIMITIVES)}
        if bad:
            raise MetricLearnError(f"metric_options must hold primitives (str, int, float, bool, None), got {bad!r}")
        if optimizer not in OPTIMIZERS:
            raise MetricLearnError(f"unknown optimizer {optimizer!r}; expected one of {list(OPTIMIZERS)}")
        if not isinstance(max_iter, int) or max_iter < 1:
            raise MetricLearnError(f"max_iter must be a positive int, got {max_iter!r}")
        if (
            not isinstance(gradient_tolerance, (int, float))
            or not gradient_tolerance > 0
            or not math.isfinite(gradient_tolerance)
        ):
            raise MetricLearnError(f"gradient_tolerance must be a finite number > 0, got {gradient_tolerance!r}")
        continuous = None if continuous is None else [bool(c) for c in continuous]
        joint_names = None if joint_names is None else [str(n) for n in joint_names]
        # saves the arguments as they are now (plain lists and dicts), so checkpoints load with weights_only=True
        self.save_hyperparameters()
        self.automatic_optimization = False  # L-BFGS needs its closure; see the module docstring
        self.metric = build_metric(metric, dof, continuous, normalization, **metric_options)
        self.euclidean = Euclidean(dof, continuous)  # the fixed baseline I / sqrt(d), never trained
        self.converged = False
        self.iterations = 0
        self.gradient_norm: float | None = None
        self.hessian_condition_number: float | None = None
        self.fit_warnings: list[str] = []
        self.stationarity_residual: float | None = None
        self._stopped = False  # the optimiser's own verdict: it ended on its tolerance tests
        # a MAP prior (lkj_eta) moves the optimum off the KL's stationary points in M
        self._map = bool(self.metric.log_prior().requires_grad)

    # ----------------------------------------------------------------- objective
    def _objective_terms(self, batch: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The loss (), the per-question KL (n,) and M (d, d): kl_divergence(self.metric, batch)'s own
        computation, with the matrix kept for the logged spectrum."""
        matrix = self.metric.matrix()
        kl = kl_divergence(matrix, batch, self.metric.continuous)
        return kl.sum() - self.metric.log_prior(), kl, matrix

    def loss(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Summed KL minus the log prior (the training objective): ()."""
        return self._objective_terms(batch)[0]

    @torch.no_grad()
    def evaluate(self, batch: Mapping[str, torch.Tensor]) -> dict[str, float]:
        """KL of the learned and the Euclidean metric on a batch, summed and per-question mean."""
        learned, euclidean = kl_divergence(self.metric, batch), kl_divergence(self.euclidean, batch)
        return {
            "kl": learned.sum().item(),
            "kl_mean": learned.mean().item(),
            "kl_euclidean": euclidean.sum().item(),
            "kl_euclidean_mean": euclidean.mean().item(),
        }

    def _trainable(self) -> list[torch.nn.Parameter]:
        return [p for p in self.metric.parameters() if p.requires_grad]

    # ----------------------------------------------------------------- checkpoints
    def on_save_checkpoint(self, checkpoint: dict[str, object]) -> None:
        add_checksum(checkpoint)  # of the hyper-parameters and state dict: loading refuses any other content

    def on_load_checkpoint(self, checkpoint: dict[str, object]) -> None:
        # the Trainer's ckpt_path routes; load_from_checkpoint (no Trainer) verifies the file itself, before
        # Lightning merges its keyword overrides into these hyper-parameters
        if self._trainer is not None:
            verify_checkpoint(checkpoint, self._trainer.ckpt_path)

    @classmethod
    def load_from_checkpoint(cls, checkpoint_path: str | Path, *args, **kwargs) -> MetricLearner:
        """Lightning's `load_from_checkpoint` of a checkpoint file whose checksum `read_checkpoint` has verified;
        a damaged file raises MetricLearnError naming it, as `metriclearn.load_metric` does."""
        read_checkpoint(checkpoint_path)
        with reading_checkpoint(checkpoint_path, keep=(MetricLearnError,)):  # the learner's own argument errors pass
            return super().load_from_checkpoint(checkpoint_path, *args, **kwargs)

    # ----------------------------------------------------------------- optimisation
    def configure_optimizers(self):
        params, h = self._trainable(), self.hparams
        if not params:  # e.g. the Frobenius-normalised Euclidean metric: nothing to fit
            return None
        if h.optimizer == "lbfgs":
            # one iteration per call; lbfgs_iterations makes max_iter of them one LBFGS.step(max_iter)
            return torch.optim.LBFGS(
                params,
                lr=h.lr,
                max_iter=1,
                tolerance_grad=h.tolerance_grad,
                tolerance_change=h.tolerance_change,
                history_size=h.history_size,
                line_search_fn="strong_wolfe",
            )
        return torch.optim.Adam(params, lr=h.lr)

    def _closure(self, optimizer, batch: Mapping[str, torch.Tensor]) -> MemoisedClosure:
        """The closure of `optimizer` (None: nothing to fit, the loss alone); extras: (KL (n,), M (d, d))."""

        def objective() -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
            if optimizer is None:
                with torch.no_grad():
                    loss, kl, matrix = self._objective_terms(batch)
                return loss, (kl, matrix)
            optimizer.zero_grad()
            loss, kl, matrix = self._objective_terms(batch)
            self.manual_backward(loss)
            return loss, (kl.detach(), matrix.detach())

        return MemoisedClosure(self._trainable(), objective)

    def _adam_epoch(self, optimizer, closure: MemoisedClosure, on_iteration: Callable[[], None]) -> bool:
        """`max_iter` Adam steps; True when the loss changed by less than tolerance_change."""
        previous = None
        for _ in range(self.hparams.max_iter):
            loss = float(closure())
            optimizer.step()
            closure()  # the new point (which the next step starts from), for on_iteration
            on_iteration()
            if previous is not None and abs(previous - loss) < self.hparams.tolerance_change:
                return True
            previous = loss
        return False

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        optimizer = self.optimizers() if self._trainable() else None
        closure = self._closure(optimizer, batch)
        record = self.logger is not None
        iterates: list[Iterate] = []  # this epoch's, logged at its end: together they cost less than one by one

        def on_iteration() -> None:
            self.iterations += 1
            if record:
                iterates.append(Iterate.of(self.iterations, closure))

        if record and self.current_epoch == 0:
            closure()
            iterates.append(Iterate.of(0, closure))  # iteration 0: the initial metric
        if optimizer is None:
            self._stopped = True
        elif self.hparams.optimizer == "lbfgs":
            self._stopped = lbfgs_iterations(
                optimizer, closure, self.hparams.max_iter, 2 * self.hparams.max_iter, on_iteration
            )
        else:
            self._stopped = self._adam_epoch(optimizer, closure, on_iteration)
        with torch.no_grad():
            euclidean = kl_divergence(self.euclidean, batch)  # the baseline's per-question KL, fixed
        if iterates:
            for iterate, values in zip(iterates, iterate_scalars(iterates, euclidean)):
                self.logger.log_metrics({**values, "epoch": self.current_epoch}, step=iterate.step)
        closure()  # the point reached (a memo hit): the epoch's values for callback_metrics, not the logger
        [values] = iterate_scalars([Iterate.of(self.iterations, closure)], euclidean)
        self.log_dict(values, on_step=False, on_epoch=True, batch_size=batch["probs"].shape[0], logger=False)
        if self._stopped or self.current_epoch + 1 == self.trainer.max_epochs:  # the last epoch
            self._check_fit(batch, closure.gradient_norm())
        if self._stopped:
            self.trainer.should_stop = True

    def _check_fit(self, batch: Mapping[str, torch.Tensor], gradient_norm: float) -> None:
        """`converged`, `gradient_norm`, `stationarity_residual`, `hessian_condition_number` and `fit_warnings`
        at the point reached (in the last training step: callbacks read them in their on_train_end, which
        runs before the module's)."""
        h = self.hparams
        with torch.no_grad():
            matrix = self.metric.matrix()
        self.gradient_norm = gradient_norm
        self.stationarity_residual = None
        if not self._map:
            self.stationarity_residual = stationarity_residual(
                matrix, batch, self.metric.continuous, h.metric, h.normalization
            )
        self.hessian_condition_number = hessian_condition_number(
            matrix, batch, self.metric.continuous, h.metric, h.normalization
        )
        stationary = (
            gradient_norm <= h.gradient_tolerance and (self.stationarity_residual or 0.0) <= h.gradient_tolerance
        )
        self.converged = self._stopped and stationary
        self.fit_warnings = []
        if not self._stopped:
            budget = f"{self.trainer.max_epochs} epochs x {h.max_iter} iterations"
            self.fit_warnings.append(
                f"{h.optimizer} did not converge within {budget}; the KL may be above the optimum "
                "(raise trainer.max_epochs or optimizer.max_iter)"
            )
        elif not stationary:
            residual = "n/a" if self.stationarity_residual is None else f"{self.stationarity_residual:.3g}"
            self.fit_warnings.append(
                f"{h.optimizer} stopped away from a stationary point: gradient norm {gradient_norm:.3g}, "
                f"projected gradient in M {residual}, above gradient_tolerance {h.gradient_tolerance:g}; "
                f"the KL may be far above the optimum (lower optimizer.lr={h.lr:g}, or use lbfgs)"
            )
        # at a point that is not a minimum the Hessian says nothing about the data
        self.fit_warnings += identifiability_warnings(batch, self.hessian_condition_number if self.converged else None)

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        values = {f"val/{k}": v for k, v in self.evaluate(batch).items()}
        self.log_dict(values, on_step=False, on_epoch=True, batch_size=batch["probs"].shape[0], logger=False)
        if self.logger is not None and not self.trainer.sanity_checking:
            self.logger.log_metrics(values, step=self.iterations)  # on the training scalars' iteration axis

    def on_train_end(self) -> None:
        for message in self.fit_warnings:
            warnings.warn(message, RuntimeWarning, stacklevel=2)
