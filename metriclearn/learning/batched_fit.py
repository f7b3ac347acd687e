"""`fit_batched`: B metric-fitting problems (bootstrap replicates, folds, criteria) as one optimisation.

Problem b minimises sum_i w_bi KL(f_bi || softmax(-d_i(M_b))) - log_prior(theta_b) over the
parameters theta_b of one metric family, the objective `MetricLearner` minimises, with the
same parameterisation (the family's own module, called through `torch.func.functional_call`
under `vmap` with a leading batch dimension in its parameters) and the same starting point
(theta = 0, the Euclidean metric). The problems are independent, so one batched evaluation
of the summed objective gives every problem's value, gradient and its own P x P Hessian (see
below); the families have 1 to 28 parameters, so each problem takes Levenberg-Marquardt
steps of its Newton model (the Hessian's eigenvalues taken in
absolute value: the objective is convex in M, not in theta) with its own damping, raised when
a step does not deliver the decrease the model predicted and lowered when it does, so that
steps stay where the model holds rather than jump onto the plateaus of saturated parameters
(tanh partial correlations); it stops by its own tests: max |gradient| <= tolerance_grad, or a change in the objective below
tolerance_change. `converged` also asks, as the learner does, that the final gradient norm be
within `gradient_tolerance`.

The Hessian is split at M. The distances d_ij = wrap(q_s - q_j)^T M wrap(q_s - q_j) are linear
in M's coordinates in an orthonormal basis of the family's matrices (`fit_checks.family_basis`),
so the KL's Hessian in them is that of the log-sum-exp in the distances, diag(sigma_i) -
sigma_i sigma_i^T per question (the Fisher information, `fit_checks`), in closed form; the
KL's second-order model in M, taken through the parameterisation, has the loss's gradient and
Hessian in theta, and its double-backward passes (one per parameter) run through the
parameterisation's small graph alone. The questions' graph runs once forward and once backward
per step, not once per parameter.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> probs = torch.stack([batch["probs"], batch["probs"].flip(-1)])            # two problems, same questions
>>> fit = fit_batched("diagonal", 3, batch["start"], batch["choices"], probs, continuous=[True, False, False])
>>> fit.matrices.shape, fit.converged.tolist()
(torch.Size([2, 3, 3]), [True, True])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch
from torch import nn
from torch.func import functional_call, vmap

from metriclearn.errors import MetricLearnError
from metriclearn.learning.fit_checks import GRADIENT_TOLERANCE, family_basis
from metriclearn.model import choice_model
from metriclearn.model.metrics import Metric, build_metric

__all__ = ["ACCEPT_RATIO", "BatchedFit", "GRADIENT_TOLERANCE", "fit_batched"]

ACCEPT_RATIO = 1e-4  # a step is taken when it delivers at least this share of the decrease its model predicted
_MAX_STEP = 4.0  # largest change of one raw parameter per step: a step into a saturated (flat) region cannot pay
_RETRIES = 40  # damping increases (x4 each) before a problem's step counts as failed


class _Objective(nn.Module):
    """The metric's matrix and log prior as one call, so `functional_call` can swap in a problem's parameters."""

    def __init__(self, metric: Metric):
        super().__init__()
        self.metric = metric

    def forward(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.metric.matrix(), self.metric.log_prior()


@dataclass(frozen=True)
class BatchedFit:
    """The B fits: `parameters` (B, P) and `parameter_names`, `matrices` (B, d, d), `kl` (B,) the summed
    weighted KL, `loss` (B,) the objective, `gradient_norm` (B,), `iterations` (B,), `stopped` (B,)
    (the tolerance tests held), `converged` (B,) (stopped within gradient_tolerance)."""

    parameters: torch.Tensor
    parameter_names: tuple[str, ...]
    matrices: torch.Tensor
    kl: torch.Tensor
    loss: torch.Tensor
    gradient_norm: torch.Tensor
    iterations: torch.Tensor
    stopped: torch.Tensor
    converged: torch.Tensor


def _check(start, choices, probs, weights, dof) -> tuple[torch.Tensor, ...]:
    start, choices, probs = (torch.as_tensor(x, dtype=torch.float64) for x in (start, choices, probs))
    if probs.ndim != 3:
        raise MetricLearnError(f"probs must be (B, n, m) answer frequencies, got shape {tuple(probs.shape)}")
    b, n, m = probs.shape
    if (
        start.shape[-2:] != (n, dof)
        or choices.shape[-3:] != (n, m, dof)
        or start.ndim not in (2, 3)
        or choices.ndim != start.ndim + 1
    ):
        raise MetricLearnError(
            f"start {tuple(start.shape)} and choices {tuple(choices.shape)} do not match probs {(b, n, m)}: "
            f"expected start (n, {dof}) or (B, n, {dof}) and choices (n, m, {dof}) or (B, n, m, {dof})"
        )
    if start.ndim == 3 and (start.shape[0] != b or choices.shape[0] != b):
        raise MetricLearnError(
            f"per-problem start {tuple(start.shape)} / choices {tuple(choices.shape)} need B = {b} rows"
        )
    weights = (
        torch.ones(b, n, dtype=torch.float64) if weights is None else torch.as_tensor(weights, dtype=torch.float64)
    )
    if weights.shape != (b, n) or not bool((weights >= 0).all()):
        raise MetricLearnError(
            f"weights must be (B, n) = {(b, n)} non-negative question weights, got shape {tuple(weights.shape)}"
        )
    return start, choices, probs, weights


def fit_batched(
    family: str,
    dof: int,
    start: torch.Tensor,
    choices: torch.Tensor,
    probs: torch.Tensor,
    weights: torch.Tensor | None = None,
    continuous: Sequence[bool] | None = None,
    normalization: str = "frobenius",
    options: Mapping[str, object] | None = None,
    max_iter: int = 1000,
    tolerance_grad: float = 1e-9,
    tolerance_change: float = 1e-14,
    gradient_tolerance: float = GRADIENT_TOLERANCE,
) -> BatchedFit:
    """Fit B metrics of `family` at once: start (n, d) or (B, n, d), choices (n, m, d) or (B, n, m, d),
    probs (B, n, m), weights (B, n) (0 leaves a question out of a problem: a held-out fold; None: all 1).

    `options` are the family's own (e.g. {"lkj_eta": 2.0}); the tolerances are those of the
    learner's L-BFGS (`tolerance_change` relative to max(1, |loss|)).
    """
    metric = build_metric(family, dof, continuous, normalization, **dict(options or {}))
    start, choices, probs, weights = _check(start, choices, probs, weights, dof)
    objective = _Objective(metric)
    free = [(name, p.numel()) for name, p in objective.named_parameters() if p.requires_grad]
    names, sizes = tuple(name for name, _ in free), [size for _, size in free]
    b = probs.shape[0]
    theta = torch.zeros(b, sum(sizes), dtype=torch.float64)
    shared = start.ndim == 2

    # M in coordinates of an orthonormal basis of the family's matrices (1, d or d(d+1)/2 of them): the distances
    # are linear in them, with derivatives wrap(q_s - q_j)^T basis_k wrap(q_s - q_j), (n, m, k) or (B, n, m, k)
    basis = family_basis(family, dof)
    difference = choice_model.wrapped_difference(start.unsqueeze(-2), choices, metric.continuous)
    features = (difference[..., :, None] * difference[..., None, :]).flatten(-2) @ basis.flatten(1).mT

    def one(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return functional_call(objective, dict(zip(names, torch.split(t, sizes))), ())

    def kl_of(matrices: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(KL, log sigma) of the problems `rows` at their M (len(rows), d, d)."""
        s, c = (start, choices) if shared else (start[rows], choices[rows])
        log_sigma = choice_model.choice_log_probabilities(matrices[:, None], s, c, metric.continuous)
        return (choice_model.kl_divergence(probs[rows], log_sigma) * weights[rows]).sum(-1), log_sigma

    def terms(theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss, KL, M) of the problems `rows` at parameters theta (len(rows), P)."""
        matrices, log_prior = vmap(one)(theta) if sizes else objective()
        matrices = matrices.expand(len(rows), dof, dof)
        kl = kl_of(matrices, rows)[0]
        return kl - log_prior, kl, matrices

    def derivatives(theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        theta = theta.detach().requires_grad_(True)
        matrices, log_prior = vmap(one)(theta)
        at = matrices.detach().requires_grad_(True)
        kl, log_sigma = kl_of(at, rows)
        [kl_gradient] = torch.autograd.grad(kl.sum(), at)  # dKL/dM (len(rows), d, d); the problems are independent
        # the KL's Hessian in M's coordinates in closed form: the distances are linear in them (derivatives
        # `features`), and the log-sum-exp's Hessian in the distances is diag(sigma) - sigma sigma^T per question
        sigma, phi, w = log_sigma.detach().exp(), features if shared else features[rows], weights[rows][..., None]
        mean = (sigma[..., None] * phi).sum(-2)  # (len(rows), n, k)
        kl_hessian = ((w * sigma)[..., None] * phi).flatten(-3, -2).mT @ phi.flatten(-3, -2) - (w * mean).mT @ mean
        # the KL to second order in M at the current M, through the parameterisation: at theta its gradient and
        # Hessian in theta are the loss's own, and its graph is the parameterisation's alone, not the questions'
        shift = torch.einsum("kab,rab->rk", basis, matrices - at)  # zero, but it carries M's derivatives in theta
        model = (
            (kl_gradient * matrices).sum()
            + 0.5 * (shift[:, None, :] @ kl_hessian @ shift[..., None]).sum()
            - log_prior.sum()
        )
        [gradient] = torch.autograd.grad(model, theta, create_graph=True)
        hessian = torch.stack(
            [torch.autograd.grad(gradient[:, k].sum(), theta, retain_graph=True)[0] for k in range(theta.shape[1])],
            dim=1,
        )
        return (kl - log_prior).detach(), gradient.detach(), (hessian + hessian.mT) / 2

    iterations = torch.zeros(b, dtype=torch.long)
    stopped = torch.zeros(b, dtype=torch.bool)
    damping = torch.full((b,), float("nan"), dtype=torch.float64)  # per problem; set from its first Hessian
    if not sizes:  # nothing to fit (the Frobenius-normalised Euclidean metric)
        stopped[:] = True
    for _ in range(max_iter):
        active = (~stopped).nonzero().flatten()
        if not len(active):
            break
        loss, gradient, hessian = derivatives(theta[active], active)
        small = gradient.abs().amax(-1) <= tolerance_grad
        stopped[active[small]] = True
        keep = ~small
        active, loss, gradient, hessian = active[keep], loss[keep], gradient[keep], hessian[keep]
        if not len(active):
            break
        eigenvalues, vectors = torch.linalg.eigh(hessian)
        curvature = eigenvalues.abs()
        scale = curvature.amax(-1).clamp(min=1e-12)
        mu = torch.where(damping[active].isnan(), scale, damping[active])
        along = (vectors.mT @ gradient[..., None])[..., 0]  # the gradient in the Hessian's eigenbasis
        accepted = torch.zeros(len(active), dtype=torch.bool)
        negligible = torch.zeros(
            len(active), dtype=torch.bool
        )  # steps too short to show a decrease: the problem is flat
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
                trial = theta[active[trying]] + step
                value = terms(trial, active[trying])[0]
                ratio = (loss[trying] - value) / predicted.clamp(min=torch.finfo(torch.float64).tiny)
                ok = (ratio > ACCEPT_RATIO) & (value <= loss[trying])
                accepted[trying[ok]] = True
                new_loss[trying[ok]] = value[ok]
                theta[active[trying[ok]]] = trial[ok]
                # a model that predicted well earns a longer step next time, a poor one a shorter one
                mu[trying[ok]] *= torch.where(ratio[ok] > 0.75, 1 / 3, torch.where(ratio[ok] < 0.25, 2.0, 1.0))
                mu[trying[~ok]] *= 4
                # more damping only shortens the step: once its model predicts a change below tolerance_change, stop
                negligible[trying[~ok & (predicted <= tolerance_change * loss[trying].abs().clamp(min=1.0))]] = True
        damping[active] = mu.clamp(min=1e-12 * scale)
        iterations[active] += 1
        # no decrease at any damping (or none the model expects above tolerance_change), or a change below
        # tolerance_change: the problem has stopped
        flat = ~accepted | ((loss - new_loss).abs() <= tolerance_change * loss.abs().clamp(min=1.0))
        stopped[active[flat]] = True

    # the fits' values and gradient norms: one pass with a gradient, no Hessian
    final = theta.detach().requires_grad_(bool(sizes))
    loss, kl, matrices = terms(final, torch.arange(b))
    gradient_norm = (
        torch.autograd.grad(loss.sum(), final)[0].norm(dim=-1) if sizes else torch.zeros(b, dtype=torch.float64)
    )
    return BatchedFit(
        parameters=theta,
        parameter_names=names,
        matrices=matrices.detach().clone(),
        kl=kl.detach(),
        loss=loss.detach(),
        gradient_norm=gradient_norm,
        iterations=iterations,
        stopped=stopped,
        converged=stopped & (gradient_norm <= gradient_tolerance),
    )
