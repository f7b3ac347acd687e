"""`MetricLearner`: the LightningModule that fits a metric to preference data by minimising the summed KL.

The loss is sum_i KL(f_i || softmax(-d_i)) - log_prior (the paper's objective, plus an
optional MAP term). It is minimised by the solver of every metriclearn fit: Levenberg-Marquardt
with its convergence rule (`metriclearn.learning.levenberg_marquardt`), here on one problem
(B = 1; `metriclearn.learning.fit_batched` takes the same iterations), under Lightning's manual
optimisation. Each training step (an epoch: one full batch) is one iteration; the fit starts
from the metric's current parameters (the Euclidean metric when the learner is built) and ends
at the step where the solver stops, or at the Trainer's last epoch, which then warns. Stopping
is not enough to be converged: the gradient norm at the final parameters, and the KL's projected
gradient in M, must be within `gradient_tolerance` too. After the fit, whether the training
answers identify M at all is checked (`metriclearn.learning.fit_checks`); every doubt is a warning.

A conditional metric (``metric="conditional"``, one M per start, `metriclearn.model.metrics.Conditional`)
is fitted the same way on `ConditionalObjective` (each question measured at its own start). The
checks that assume one M are skipped for it: `stationarity_residual` and `hessian_condition_number`
are None (its convergence is the solver's gradient test in the parameters alone), and the
identifiability warnings say only whether every answer was unanimous. Its logged eigenvalues and
condition number are over the training starts (`iterate_scalars`).

Logged for every iterate, from the initial metric (step 0), with the iteration as the step
(`metriclearn.learning.lightning.iterate_scalars`): train KL, summed and per-question mean, for
the learned metric and the fixed Euclidean baseline I/sqrt(d) on the same questions, the loss,
the largest |gradient|, M's eigenvalues and condition number, and the epoch. Validation KL is
logged once per epoch at the iteration reached. The step's training KLs, loss and condition number
(`metriclearn.learning.lightning.iterate_scalars.CALLBACK_SCALARS`) and the validation KLs also
go to ``trainer.callback_metrics`` (progress bar, callbacks such as
`metriclearn.cli.tensorboard_summary.TensorBoardSummary`), not to the logger.

>>> import torch
>>> learner = MetricLearner(metric="diagonal", dof=3)
>>> learner.metric.matrix().shape
torch.Size([3, 3])
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import lightning as L
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.checkpoint import add_checksum, read_checkpoint, reading_checkpoint, verify_checkpoint
from metriclearn.learning.conditional_objective import ConditionalObjective
from metriclearn.learning.fit_checks import (
    GRADIENT_TOLERANCE,
    hessian_condition_number,
    identifiability_warnings,
    stationarity_residual,
)
from metriclearn.learning.levenberg_marquardt import BatchedFit, ConvergenceRule, LevenbergMarquardt
from metriclearn.learning.lightning.iterate_scalars import CALLBACK_SCALARS, iterate_scalars
from metriclearn.model.metrics import Euclidean, MetricOptionError, build_metric
from metriclearn.model.objective import per_question_kl

__all__ = ["GRADIENT_TOLERANCE", "MetricLearner"]

_PRIMITIVES = (str, int, float, bool, type(None))


def _non_primitive(value: object) -> str | None:
    """What keeps `value` out of a weights_only checkpoint's hyper-parameters ('a dict', 'a list of list, dict'); None
    for a primitive or a list of primitives."""
    if isinstance(value, _PRIMITIVES):
        return None
    if not isinstance(value, list):
        return f"a {type(value).__name__}"
    inner = sorted({type(v).__name__ for v in value if not isinstance(v, _PRIMITIVES)})
    return f"a list of {', '.join(inner)}" if inner else None


def _primitive_options(options: Mapping[str, object] | None) -> dict[str, object]:
    """`options` with every sequence but a str as a list; MetricOptionError naming the first option that is no
    primitive or list of primitives, and its type.

    >>> _primitive_options({"joints": (0, 1), "strength": 2.0})
    {'joints': [0, 1], 'strength': 2.0}
    >>> _primitive_options({"joints": [[0]]})
    Traceback (most recent call last):
        ...
    metriclearn.model.metrics.metric.MetricOptionError: metric_options['joints']=[[0]] is a list of list; expected a str, int, float, bool or None (null in YAML), or a list of them
    """
    plain = {
        k: list(v) if isinstance(v, Sequence) and not isinstance(v, str) else v for k, v in (options or {}).items()
    }
    for name, value in plain.items():
        kind = _non_primitive(value)
        if kind is not None:
            raise MetricOptionError(
                name,
                f"={value!r} is {kind}; expected a str, int, float, bool or None (null in YAML), or a list of them",
                key=f"metric_options[{name!r}]",
            )
    return plain


class MetricLearner(L.LightningModule):
    """Learn an SPD metric from full batches {"start", "choices", "probs"} (see `metriclearn.data`).

    Args:
        metric: family name in `metriclearn.model.metrics.METRICS` ("euclidean", "diagonal", "full").
        dof: number of joints d.
        continuous: (d,) booleans marking continuous (wrapped) joints; None for none.
        normalization: "frobenius" (||M||_F = 1, the paper's model) or "free" (learned scale).
        metric_options: the family's own options (e.g. {"lkj_eta": 2.0} for "full"), primitives or lists of
            them (the conditional family's ``joints``).
        tolerance_grad, tolerance_change: the solver's stopping tests (max |gradient|; the loss's
            change relative to max(1, |loss|)), `ConvergenceRule`'s.
        gradient_tolerance: how far from stationary the point reached may be and still count as
            converged, for both the loss's gradient norm in the parameters and the KL's projected
            gradient in M (`metriclearn.learning.fit_checks.stationarity_residual`, which a saturated
            parameterisation cannot hide); a fit that stops further away is reported as not converged.
        joint_names, robot, criterion, task: descriptive, stored with the checkpoint and used in
            figure labels and hparams.

    After `fit`: `converged` (bool: the solver stopped on its tests, within `gradient_tolerance` of
    stationary), `iterations` (solver iterations in all), `gradient_norm` (of the loss in the
    parameters, at the final ones), `stationarity_residual` (the KL's projected gradient in M; None
    with a MAP prior, whose optimum is not the KL's), `hessian_condition_number` (of the KL's
    Hessian in M's free entries at the fit, `metriclearn.learning.fit_checks`; None when nothing is
    free) and `fit_warnings` (why the fit may not be trusted: not converged, data that do not
    identify M; each also raised as a RuntimeWarning).
    """

    def __init__(
        self,
        metric: str = "full",
        dof: int = 3,
        continuous: Sequence[bool] | None = None,
        normalization: str = "frobenius",
        metric_options: Mapping[str, str | int | float | bool | None] | None = None,
        tolerance_grad: float = 1e-9,
        tolerance_change: float = 1e-14,
        gradient_tolerance: float = GRADIENT_TOLERANCE,
        joint_names: Sequence[str] | None = None,
        robot: str | None = None,
        criterion: str | None = None,
        task: str | None = None,
    ):
        super().__init__()
        metric_options = _primitive_options(metric_options)
        self.rule = ConvergenceRule(tolerance_grad, tolerance_change, gradient_tolerance)  # checks them
        continuous = None if continuous is None else [bool(c) for c in continuous]
        joint_names = None if joint_names is None else [str(n) for n in joint_names]
        # saves the arguments as they are now (plain lists and dicts), so checkpoints load with weights_only=True
        self.save_hyperparameters()
        self.automatic_optimization = False  # the solver steps the parameters; see the module docstring
        self.metric = build_metric(metric, dof, continuous, normalization, **metric_options)
        self.euclidean = Euclidean(dof, continuous)  # the fixed baseline I / sqrt(d), never trained
        self.converged = False
        self.iterations = 0
        self.gradient_norm: float | None = None
        self.hessian_condition_number: float | None = None
        self.fit_warnings: list[str] = []
        self.stationarity_residual: float | None = None
        self._solver: LevenbergMarquardt | None = None  # built from the first training batch
        self._fit: BatchedFit | None = None  # the solver's result, once the fit has ended
        self._baseline: torch.Tensor | None = None  # the Euclidean baseline's per-question KL (n,), once per fit
        # a MAP prior (lkj_eta) moves the optimum off the KL's stationary points in M
        self._map = bool(self.metric.log_prior().requires_grad)

    # ----------------------------------------------------------------- objective
    def _objective_terms(self, batch: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The loss (), the per-question KL (n,) and M (d, d), or (n, d, d) at the questions' starts for a
        conditional metric: per_question_kl(self.metric, batch)'s own computation, with the matrix kept for the
        logged spectrum."""
        matrix = self.metric.matrix(batch["start"]) if self.metric.conditional else self.metric.matrix()
        kl = per_question_kl(matrix, batch, self.metric.continuous)
        return kl.sum() - self.metric.log_prior(), kl, matrix

    def loss(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Summed KL minus the log prior (the training objective): ()."""
        return self._objective_terms(batch)[0]

    @torch.no_grad()
    def evaluate(self, batch: Mapping[str, torch.Tensor]) -> dict[str, float]:
        """KL of the learned and the Euclidean metric on a batch, summed and per-question mean."""
        learned, euclidean = per_question_kl(self.metric, batch), per_question_kl(self.euclidean, batch)
        return {
            "kl": learned.sum().item(),
            "kl_mean": learned.mean().item(),
            "kl_euclidean": euclidean.sum().item(),
            "kl_euclidean_mean": euclidean.mean().item(),
        }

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

    # ----------------------------------------------------------------- the fit
    def configure_optimizers(self) -> list:
        # no torch optimiser: the solver steps the parameters itself (training_step); an empty list is Lightning's
        # "no optimiser" without its warning for a None
        return []

    def on_train_start(self) -> None:
        # each fit starts from the metric's parameters, on the training batch its first step gives
        self._solver, self._fit, self._baseline, self.iterations = None, None, None, 0

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        if batch_idx:
            raise MetricLearnError(
                f"the training loader gave a second batch (batch_idx {batch_idx}); MetricLearner fits one full "
                "batch of every training question, as PreferenceDataModule's loaders give"
            )
        if self._solver is None:
            self._solver = self._start(batch)
        elif self._fit is not None:  # the fit has ended; the Trainer goes on only for its min_epochs
            self.trainer.should_stop = True
            return
        solver = self._solver
        stepped = not solver.done
        if stepped:
            solver.step()
            self._take(solver.theta[0])
            self.iterations = int(solver.iterations[0])
        if solver.done or self.current_epoch + 1 == self.trainer.max_epochs:  # the fit's last step
            self._fit = solver.finish()
        # the gradient at the point reached: the solver's while it goes on, the final pass's once it has ended
        values = self._iterate(batch, (solver if self._fit is None else self._fit).gradient[0])
        if stepped:
            self._log_iterate(values)
        monitored = {key: values[key] for key in CALLBACK_SCALARS}
        self.log_dict(monitored, on_step=False, on_epoch=True, batch_size=batch["probs"].shape[0], logger=False)
        if self._fit is not None:
            self._check_fit(batch)
            self.trainer.should_stop = True

    def _start(self, batch: Mapping[str, torch.Tensor]) -> LevenbergMarquardt:
        """The solver of this fit (B = 1) from the metric's current parameters; the fixed baseline's per-question KL;
        iteration 0 logged."""
        h = self.hparams
        with torch.no_grad():
            self._baseline = per_question_kl(self.euclidean, batch)
        problem = (batch["start"], batch["choices"], batch["probs"][None])
        options = {"continuous": h.continuous, "normalization": h.normalization, "options": h.metric_options}
        if self.metric.conditional:
            objective = ConditionalObjective(h.dof, *problem, **options)
        else:
            objective = BatchedObjective(h.metric, h.dof, *problem, **options)
        current = [self.get_parameter(name).detach().reshape(-1) for name in objective.names]
        solver = LevenbergMarquardt(objective, self.rule, torch.cat(current)[None] if current else None)
        if self.logger is not None:
            self._log_iterate(self._iterate(batch, solver.gradient[0]))  # iteration 0: the initial metric
        return solver

    def _take(self, theta: torch.Tensor) -> None:
        """The solver's parameters theta (P,) into the metric."""
        with torch.no_grad():
            for name, value in self._solver.objective.parameters_of(theta).items():
                parameter = self.get_parameter(name)
                parameter.copy_(value.reshape(parameter.shape))

    def _iterate(self, batch: Mapping[str, torch.Tensor], gradient: torch.Tensor) -> dict[str, float]:
        """The logged scalars of the metric's current point, whose loss has `gradient` (P,) in the parameters, with the
        baseline's KL computed at the fit's start."""
        with torch.no_grad():
            loss, kl, matrix = self._objective_terms(batch)
        max_abs_grad = gradient.abs().max().item() if gradient.numel() else 0.0
        return iterate_scalars(loss, kl, matrix, max_abs_grad, self._baseline)

    def _log_iterate(self, values: Mapping[str, float]) -> None:
        """The iterate's scalars and the epoch to the logger, at the iteration reached."""
        if self.logger is not None:
            self.logger.log_metrics({**values, "epoch": self.current_epoch}, step=self.iterations)

    def _check_fit(self, batch: Mapping[str, torch.Tensor]) -> None:
        """`converged`, `gradient_norm`, `stationarity_residual`, `hessian_condition_number` and `fit_warnings`
        at the point reached (in the last training step: callbacks read them in their on_train_end, which
        runs before the module's)."""
        h, fit = self.hparams, self._fit
        with torch.no_grad():
            matrix = None if self.metric.conditional else self.metric.matrix()
        self.gradient_norm = fit.gradient_norm[0].item()
        self.stationarity_residual = self.hessian_condition_number = None
        if not self._map and not self.metric.conditional:
            self.stationarity_residual = stationarity_residual(
                matrix, batch, self.metric.continuous, h.metric, h.normalization
            )
        if not self.metric.conditional:  # one M: its Hessian in M's free entries (a conditional has one per start)
            self.hessian_condition_number = hessian_condition_number(
                matrix, batch, self.metric.continuous, h.metric, h.normalization
            )
        self.converged = bool(fit.converged[0]) and (self.stationarity_residual or 0.0) <= h.gradient_tolerance
        self.fit_warnings = []
        if not bool(fit.stopped[0]):
            self.fit_warnings.append(
                f"the Levenberg-Marquardt fit did not stop within {self.iterations} iteration(s) "
                f"(trainer.max_epochs={self.trainer.max_epochs}, one iteration per epoch); the KL may be above "
                "the optimum (raise trainer.max_epochs)"
            )
        elif not self.converged:
            residual = "n/a" if self.stationarity_residual is None else f"{self.stationarity_residual:.3g}"
            self.fit_warnings.append(
                f"the Levenberg-Marquardt fit stopped away from a stationary point: gradient norm "
                f"{self.gradient_norm:.3g}, projected gradient in M {residual}, above gradient_tolerance "
                f"{h.gradient_tolerance:g}; the KL may be far above the optimum (no step lowered the loss further: "
                "a parameter on a plateau of its parameterisation, or solver.tolerance_grad or "
                "solver.tolerance_change too loose)"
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
