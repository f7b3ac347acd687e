"""`LevenbergMarquardt`: the solver of every metric fit, one iteration at a time, with its state explicit.

It minimises a `BatchedObjective`'s B independent problems from theta (B, P) (0: the Euclidean
metric). The families have 1 to 28 parameters, so each problem takes Levenberg-Marquardt steps
of its Newton model (the Hessian's eigenvalues taken in absolute value: the objective is convex
in M, not in theta) with its own damping, raised when a step does not deliver the decrease the
model predicted and lowered when it does, so that steps stay where the model holds rather than
jump onto the plateaus of saturated parameters (tanh partial correlations).

The convergence rule (`ConvergenceRule`): a problem stops once max |gradient| <= tolerance_grad,
once no damping gives a step that lowers the loss (or its model expects a change below
tolerance_change), or once a step changes the loss by at most tolerance_change x max(1, |loss|).
It has converged when it stopped and the gradient norm at its final parameters is within
gradient_tolerance. `metriclearn.learning.batched_fit.fit_batched` runs the iterations in a loop;
`MetricLearner` (`metriclearn.learning.lightning`) runs one per Lightning training step, B = 1.

State, after construction and after every `step`: `theta` (B, P), `damping` (B,) (NaN until a
problem's first step sets it from its Hessian: `start_damping` times its largest curvature, 1 unless
a warm start near the minimum asks for Newton's full steps from the first), `iterations` (B,),
`stopped` (B,), and for every problem not stopped, `loss` (B,), `gradient` (B, P) and `hessian`
(B, P, P) at its theta; `current` (B,) says where those three are at theta (every problem not stopped,
and those that stopped on the gradient test or without moving), so a caller can reuse the Hessian.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> from metriclearn.learning.batched_objective import BatchedObjective
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> objective = BatchedObjective("diagonal", 3, batch["start"], batch["choices"], batch["probs"][None],
...                              continuous=[True, False, False])
>>> solver = LevenbergMarquardt(objective, ConvergenceRule())
>>> first = solver.loss.clone()
>>> solver.step()
>>> bool(solver.loss < first), solver.iterations.tolist()
(True, [1])
>>> while not solver.done:
...     solver.step()
>>> fit = solver.finish()
>>> fit.converged.tolist(), fit.matrices.shape
([True], torch.Size([1, 3, 3]))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.fit_checks import GRADIENT_TOLERANCE

__all__ = ["ACCEPT_RATIO", "BatchedFit", "ConvergenceRule", "LevenbergMarquardt"]

ACCEPT_RATIO = 1e-4  # a step is taken when it delivers at least this share of the decrease its model predicted
_MAX_STEP = 4.0  # largest change of one raw parameter per step: a step into a saturated (flat) region cannot pay
_RETRIES = 40  # damping increases (x4 each) before a problem's step counts as failed


@dataclass(frozen=True)
class ConvergenceRule:
    """When a problem stops (`tolerance_grad` on max |gradient|, `tolerance_change` on the loss's change relative
    to max(1, |loss|)) and when a stopped one counts as converged (`gradient_tolerance` on the gradient norm)."""

    tolerance_grad: float = 1e-9
    tolerance_change: float = 1e-14
    gradient_tolerance: float = GRADIENT_TOLERANCE

    def __post_init__(self) -> None:
        for name, positive in (("tolerance_grad", False), ("tolerance_change", False), ("gradient_tolerance", True)):
            value = getattr(self, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not number or value < 0 or (positive and value == 0):
                raise MetricLearnError(f"{name}={value!r}; expected a finite number {'>' if positive else '>='} 0")


@dataclass(frozen=True)
class BatchedFit:
    """The B fits: `parameters` (B, P) and `parameter_names`, `matrices` (B, d, d), `kl` (B,) the summed
    weighted KL, `loss` (B,) the objective, `gradient` (B, P) and `gradient_norm` (B,) of the loss at the
    parameters, `iterations` (B,), `stopped` (B,) (the tolerance tests held), `converged` (B,) (stopped
    within gradient_tolerance)."""

    parameters: torch.Tensor
    parameter_names: tuple[str, ...]
    matrices: torch.Tensor
    kl: torch.Tensor
    loss: torch.Tensor
    gradient: torch.Tensor
    gradient_norm: torch.Tensor
    iterations: torch.Tensor
    stopped: torch.Tensor
    converged: torch.Tensor


class LevenbergMarquardt:
    """Levenberg-Marquardt iterations on the problems of `objective` from `theta` (B, P; None: zeros), the first
    step damped by `start_damping` times each problem's largest curvature."""

    def __init__(
        self,
        objective: BatchedObjective,
        rule: ConvergenceRule,
        theta: torch.Tensor | None = None,
        start_damping: float = 1.0,
    ):
        if not (isinstance(start_damping, (int, float)) and start_damping > 0):
            raise MetricLearnError(f"start_damping={start_damping!r}; expected a positive share of the curvature")
        self.objective, self.rule, self.start_damping = objective, rule, float(start_damping)
        b, p = objective.problems, objective.size
        options = {"dtype": torch.float64, "device": objective.probs.device}
        self.theta = torch.zeros(b, p, **options) if theta is None else theta.detach().to(**options).clone()
        if self.theta.shape != (b, p):
            raise MetricLearnError(f"theta must be (B, P) = {(b, p)} parameters, got shape {tuple(self.theta.shape)}")
        self.damping = torch.full((b,), float("nan"), **options)
        self.iterations = torch.zeros(b, dtype=torch.long, device=options["device"])
        self.stopped = torch.zeros(b, dtype=torch.bool, device=options["device"])
        self.loss = torch.full((b,), float("nan"), **options)
        self.gradient = torch.zeros(b, p, **options)
        self.hessian = torch.zeros(b, p, p, **options)
        self.current = torch.zeros(b, dtype=torch.bool, device=options["device"])
        if not p:  # nothing to fit (the Frobenius-normalised Euclidean metric)
            self.stopped[:] = True
        self._differentiate(self.active)

    @property
    def active(self) -> torch.Tensor:
        """The problems not stopped: their rows, ascending."""
        return (~self.stopped).nonzero().flatten()

    @property
    def done(self) -> bool:
        """Whether every problem has stopped."""
        return bool(self.stopped.all())

    def _differentiate(self, rows: torch.Tensor) -> None:
        """The loss, gradient and Hessian of `rows` at their theta; those whose max |gradient| <= tolerance_grad stop."""
        if not len(rows):
            return
        loss, gradient, hessian = self.objective.derivatives(self.theta[rows], rows)
        self.loss[rows], self.gradient[rows], self.hessian[rows] = loss, gradient, hessian
        self.current[rows] = True
        self.stopped[rows[gradient.abs().amax(-1) <= self.rule.tolerance_grad]] = True

    def step(self) -> None:
        """One iteration of every problem not stopped: a damped step, then the stopping tests at the point reached."""
        active = self.active
        if not len(active):
            return
        loss = self.loss[active]
        accepted, new_loss = self._search(active)
        self.current[active[accepted]] = False  # moved: the derivatives are again at theta once differentiated
        self.iterations[active] += 1
        self.loss[active] = new_loss
        # no decrease at any damping (or none the model expects above tolerance_change), or a change below
        # tolerance_change: the problem has stopped
        flat = ~accepted | ((loss - new_loss).abs() <= self.rule.tolerance_change * loss.abs().clamp(min=1.0))
        self.stopped[active[flat]] = True
        self._differentiate(active[~flat])

    def _search(self, active: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The damped steps of the problems `active` from their theta, taken where they lower the loss enough:
        (accepted, new loss), each (len(active),); theta and the damping are updated."""
        loss, gradient, hessian = self.loss[active], self.gradient[active], self.hessian[active]
        eigenvalues, vectors = torch.linalg.eigh(hessian)
        curvature = eigenvalues.abs()
        scale = curvature.amax(-1).clamp(min=1e-12)
        mu = torch.where(self.damping[active].isnan(), self.start_damping * scale, self.damping[active])
        along = (vectors.mT @ gradient[..., None])[..., 0]  # the gradient in the Hessian's eigenbasis
        accepted = torch.zeros(len(active), dtype=torch.bool, device=active.device)
        negligible = torch.zeros_like(accepted)  # steps too short to show a decrease: the problem is flat
        new_loss = loss.clone()
        with torch.no_grad():
            for _ in range(_RETRIES):
                trying = (~accepted & ~negligible).nonzero().flatten()
                if not len(trying):
                    break
                # the Levenberg-Marquardt step of the (|eigenvalue|-modified) Newton model, its largest entry capped
                step = -(vectors[trying] @ (along[trying] / (curvature[trying] + mu[trying, None]))[..., None])[..., 0]
                step = step * (_MAX_STEP / step.abs().amax(-1, keepdim=True).clamp(min=_MAX_STEP))
                predicted = -(
                    (gradient[trying] * step).sum(-1)
                    + 0.5 * (step[:, None, :] @ hessian[trying] @ step[..., None])[:, 0, 0]
                )
                trial = self.theta[active[trying]] + step
                value = self.objective.terms(trial, active[trying])[0]
                ratio = (loss[trying] - value) / predicted.clamp(min=torch.finfo(torch.float64).tiny)
                ok = (ratio > ACCEPT_RATIO) & (value <= loss[trying])
                accepted[trying[ok]] = True
                new_loss[trying[ok]] = value[ok]
                self.theta[active[trying[ok]]] = trial[ok]
                # a model that predicted well earns a longer step next time, a poor one a shorter one
                mu[trying[ok]] *= torch.where(ratio[ok] > 0.75, 1 / 3, torch.where(ratio[ok] < 0.25, 2.0, 1.0))
                mu[trying[~ok]] *= 4
                # more damping only shortens the step: once its model predicts a change below tolerance_change, stop
                small = predicted <= self.rule.tolerance_change * loss[trying].abs().clamp(min=1.0)
                negligible[trying[~ok & small]] = True
        self.damping[active] = mu.clamp(min=1e-12 * scale)
        return accepted, new_loss

    def iterate(self, max_iter: int) -> None:
        """Step until every problem has stopped or `max_iter` iterations are done."""
        for _ in range(max_iter):
            if self.done:
                break
            self.step()

    def run(self, max_iter: int) -> BatchedFit:
        """Step until every problem has stopped or `max_iter` iterations are done; the fits reached (`finish`)."""
        self.iterate(max_iter)
        return self.finish()

    def finish(self) -> BatchedFit:
        """The fits at the parameters reached: their values and gradients from one pass (no Hessian)."""
        loss, kl, matrices, gradient = self.objective.gradients(self.theta)
        gradient_norm = gradient.norm(dim=-1)
        return BatchedFit(
            parameters=self.theta.clone(),
            parameter_names=self.objective.names,
            matrices=matrices,
            kl=kl,
            loss=loss,
            gradient=gradient,
            gradient_norm=gradient_norm,
            iterations=self.iterations.clone(),
            stopped=self.stopped.clone(),
            converged=self.stopped & (gradient_norm <= self.rule.gradient_tolerance),
        )
