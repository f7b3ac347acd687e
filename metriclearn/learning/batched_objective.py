"""`BatchedObjective`: the objective of B metric-fitting problems, its values and its derivatives in the parameters.

Problem b minimises sum_i w_bi KL(f_bi || softmax(-d_i(M_b))) - log_prior(theta_b) over the
parameters theta_b (P,) of one metric family, the objective `MetricLearner` minimises, with the
family's own parameterisation (its module, called through `torch.func.functional_call` under
`vmap` with a leading batch dimension in its parameters). The problems are independent, so one
batched evaluation of the summed objective gives every problem's value, gradient and its own
P x P Hessian.

The Hessian is split at M. The distances d_ij = wrap(q_s - q_j)^T M wrap(q_s - q_j) are linear
in M's coordinates in an orthonormal basis of the family's matrices (`fit_checks.family_basis`),
so the KL's Hessian in them is that of the log-sum-exp in the distances, diag(sigma_i) -
sigma_i sigma_i^T per question (the Fisher information, `fit_checks`), in closed form; the
KL's second-order model in M, taken through the parameterisation, has the loss's gradient and
Hessian in theta, and its double-backward pass (the P Hessian rows vmapped into one,
``is_grads_batched``) runs through the parameterisation's small graph alone. The questions' graph
runs once forward and once backward per evaluation, not once per parameter. For the full family
that graph's P passes are the cost, so its chain from M to theta is written out instead
(`shape_derivatives`: J^T K J plus the curvature of tr(G Sh) / ||Sh||_F, G = dKL/dM); a prior
(LKJ, `parameter_sd`) keeps autograd's.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> objective = BatchedObjective("diagonal", 3, batch["start"], batch["choices"], batch["probs"][None],
...                              continuous=[True, False, False])
>>> objective.names, objective.size
(('metric.raw_costs',), 3)
>>> loss, gradient, hessian = objective.derivatives(torch.zeros(1, 3, dtype=torch.float64), torch.arange(1))
>>> loss.shape, gradient.shape, hessian.shape
(torch.Size([1]), torch.Size([1, 3]), torch.Size([1, 3, 3]))
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import torch
from torch import nn
from torch.func import functional_call, vmap

from metriclearn.errors import MetricLearnError
from metriclearn.learning.fit_checks import family_basis
from metriclearn.learning.shape_derivatives import FullShape, scaled_contraction, scaled_jacobian
from metriclearn.model import choice_model
from metriclearn.model.metrics import Full, Metric, build_metric

__all__ = ["BatchedObjective", "BatchedProblems", "check_problems"]


class _Parameterisation(nn.Module):
    """The metric's matrix and log prior as one call, so `functional_call` can swap in a problem's parameters."""

    def __init__(self, metric: Metric):
        super().__init__()
        self.metric = metric

    def forward(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.metric.matrix(), self.metric.log_prior()


def check_problems(start, choices, probs, weights, dof) -> tuple[torch.Tensor, ...]:
    """start, choices, probs (B, n, m) and weights (B, n) (None: all 1) as float64, checked against each other."""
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
        torch.ones(b, n, dtype=torch.float64, device=probs.device)
        if weights is None
        else torch.as_tensor(weights, dtype=torch.float64)
    )
    if weights.shape != (b, n) or not bool((weights >= 0).all()):
        raise MetricLearnError(
            f"weights must be (B, n) = {(b, n)} non-negative question weights, got shape {tuple(weights.shape)}"
        )
    return start, choices, probs, weights


#: above this many entries of the (P, B, d, d) intermediates, one backward pass per parameter costs less than one
#: vmapped pass: vmap's batching rules then move more memory than the P passes' per-call overhead costs
_VMAPPED_ENTRIES = 200_000


def _hessian_rows(gradient: torch.Tensor, theta: torch.Tensor, dof: int) -> torch.Tensor:
    """d gradient / d theta, row p the derivative of gradient[:, p]: (P, B, P) from gradient (B, P) with its graph.

    One vmapped double-backward pass (a unit vector per row) for few problems, one pass per row for many; the two
    give the same numbers, bit for bit (each row is the same backward pass)."""
    size = theta.shape[1]
    if size * len(theta) * dof * dof > _VMAPPED_ENTRIES:
        rows = [torch.autograd.grad(gradient[:, p].sum(), theta, retain_graph=p < size - 1)[0] for p in range(size)]
        return torch.stack(rows)
    units = torch.eye(size, dtype=theta.dtype, device=theta.device)[:, None, :].expand(size, *gradient.shape)
    return torch.autograd.grad(gradient, theta, units, is_grads_batched=True)[0]


#: the closed form's parameter order (`BatchedObjective._closed_form`)
_CLOSED_FORM_NAMES = ("metric.raw_costs", "metric.raw_correlations", "metric.log_scale")


def _closed_form_shape(metric: Metric) -> Callable[[dict[str, torch.Tensor]], FullShape] | None:
    """The shape of `metric`'s family from its parameters by name, when its derivatives are written out
    (`shape_derivatives`): the full family, whose P parameters would otherwise take P autograd passes through
    its parameterisation; None for the others (autograd, cheap for their few parameters)."""
    if type(metric) is Full:
        return lambda parts: FullShape.of(parts["metric.raw_costs"], parts["metric.raw_correlations"])
    return None


class BatchedProblems:
    """What the solver asks of any objective of B problems: B and each problem's parameter count P.

    A subclass holds ``probs`` (B, n, m) and ``sizes``, the numel of each free parameter tensor.
    """

    probs: torch.Tensor
    sizes: list[int]

    @property
    def problems(self) -> int:
        """B."""
        return self.probs.shape[0]

    @property
    def size(self) -> int:
        """P, the number of free parameters of one problem."""
        return sum(self.sizes)


class BatchedObjective(BatchedProblems):
    """The B problems of fitting a metric of `family`: start (n, d) or (B, n, d), choices (n, m, d) or
    (B, n, m, d), probs (B, n, m), weights (B, n) (0 leaves a question out of a problem; None: all 1).

    `options` are the family's own (e.g. {"lkj_eta": 2.0}); `parameter_sd` adds a N(0, parameter_sd^2) prior on
    every parameter to the family's log prior (a MAP fit; None: none). The parameters theta (B, P) are the
    family's free parameters, flattened in the order of `names` (their names in a module that
    holds the metric as its ``metric``, as `MetricLearner` does), `sizes` entries each; theta = 0
    is the Euclidean metric. Methods take the problems' `rows` (a long tensor) and their theta
    (len(rows), P).
    """

    def __init__(
        self,
        family: str,
        dof: int,
        start: torch.Tensor,
        choices: torch.Tensor,
        probs: torch.Tensor,
        weights: torch.Tensor | None = None,
        continuous: Sequence[bool] | None = None,
        normalization: str = "frobenius",
        options: Mapping[str, object] | None = None,
        parameter_sd: float | None = None,
    ):
        if parameter_sd is not None and not (isinstance(parameter_sd, (int, float)) and parameter_sd > 0):
            raise MetricLearnError(
                f"parameter_sd={parameter_sd!r}; expected a positive spread or None (null in YAML: no prior)"
            )
        self.precision = 0.0 if parameter_sd is None else float(parameter_sd) ** -2
        metric = build_metric(family, dof, continuous, normalization, **dict(options or {}))
        self.start, self.choices, self.probs, self.weights = check_problems(start, choices, probs, weights, dof)
        self.dof, self.continuous = dof, metric.continuous.to(self.probs.device)
        self._parameterisation = _Parameterisation(metric).to(self.probs.device)
        self._shape_of = _closed_form_shape(metric)
        free = [(name, p.numel()) for name, p in self._parameterisation.named_parameters() if p.requires_grad]
        self.names: tuple[str, ...] = tuple(name for name, _ in free)
        self.sizes: list[int] = [size for _, size in free]
        # theta's columns (`names` order) as the closed form orders them: raw_costs, raw_correlations, log_scale
        columns = dict(zip(self.names, torch.arange(self.size).split(self.sizes)))
        closed = [columns[name] for name in _CLOSED_FORM_NAMES if name in columns]
        self._closed_form_order = torch.argsort(torch.cat(closed)) if closed else None
        self.shared = self.start.ndim == 2
        # M in coordinates of an orthonormal basis of the family's matrices (1, d or d(d+1)/2 of them): the distances
        # are linear in them, with derivatives wrap(q_s - q_j)^T basis_k wrap(q_s - q_j), (n, m, k) or (B, n, m, k)
        self.basis = family_basis(family, dof).to(self.probs.device)
        difference = choice_model.wrapped_difference(self.start.unsqueeze(-2), self.choices, self.continuous)
        self.features = (difference[..., :, None] * difference[..., None, :]).flatten(-2) @ self.basis.flatten(1).mT

    def parameters_of(self, theta: torch.Tensor) -> dict[str, torch.Tensor]:
        """Parameters (..., P) by name, each (..., size): one problem's (P,) or the problems' (B, P)."""
        return dict(zip(self.names, torch.split(theta, self.sizes, dim=-1)))

    def _one(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        matrix, log_prior = functional_call(self._parameterisation, self.parameters_of(theta), ())
        return matrix, log_prior - 0.5 * self.precision * (theta * theta).sum() if self.precision else log_prior

    def _batched(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(M (len(theta), d, d), log prior (len(theta),)) at parameters theta (len(theta), P): one problem without
        vmap's batching (the same values; most of a one-problem fit's small calls are that overhead)."""
        if len(theta) == 1:
            matrix, log_prior = self._one(theta[0])
            return matrix[None], log_prior[None]
        return vmap(self._one)(theta)

    def _kl(self, matrices: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(KL (len(rows),), log sigma (len(rows), n, m)) of the problems `rows` at their M (len(rows), d, d)."""
        s, c = (self.start, self.choices) if self.shared else (self.start[rows], self.choices[rows])
        log_sigma = choice_model.choice_log_probabilities(matrices[:, None], s, c, self.continuous)
        return (choice_model.kl_divergence(self.probs[rows], log_sigma) * self.weights[rows]).sum(-1), log_sigma

    def terms(self, theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss, KL, M) of the problems `rows` at parameters theta: (len(rows),), (len(rows),), (len(rows), d, d)."""
        matrices, log_prior = self._batched(theta) if self.sizes else self._parameterisation()
        matrices = matrices.expand(len(rows), self.dof, self.dof)
        kl = self._kl(matrices, rows)[0]
        return kl - log_prior, kl, matrices

    def _kl_hessian(self, sigma: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """The KL's Hessian in M's basis coordinates (len(rows), k, k) at choice probabilities sigma (len(rows), n, m):
        the distances are linear in them (derivatives `features`), and the log-sum-exp's Hessian in the distances
        is diag(sigma) - sigma sigma^T per question."""
        phi, w = self.features if self.shared else self.features[rows], self.weights[rows][..., None]
        mean = (sigma[..., None] * phi).sum(-2)  # (len(rows), n, k)
        return ((w * sigma)[..., None] * phi).flatten(-3, -2).mT @ phi.flatten(-3, -2) - (w * mean).mT @ mean

    def derivatives(self, theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss (len(rows),), gradient (len(rows), P), Hessian (len(rows), P, P)) of the problems `rows` at theta."""
        theta = theta.detach().requires_grad_(True)
        matrices, log_prior = self._batched(theta)
        at = matrices.detach().requires_grad_(True)
        kl, log_sigma = self._kl(at, rows)
        [kl_gradient] = torch.autograd.grad(kl.sum(), at)  # dKL/dM (len(rows), d, d); the problems are independent
        kl_hessian = self._kl_hessian(log_sigma.detach().exp(), rows)
        if self._shape_of is not None:
            gradient, hessian = self._closed_form(theta.detach(), kl_gradient, kl_hessian)
            if log_prior.requires_grad:  # the LKJ prior or parameter_sd: its derivatives through autograd
                [prior_gradient] = torch.autograd.grad(log_prior.sum(), theta, create_graph=True)
                prior_hessian = _hessian_rows(prior_gradient, theta, matrices.shape[-1]).transpose(0, 1)
                gradient, hessian = gradient - prior_gradient.detach(), hessian - prior_hessian
            return (kl - log_prior).detach(), gradient, (hessian + hessian.mT) / 2
        # the KL to second order in M at the current M, through the parameterisation: at theta its gradient and
        # Hessian in theta are the loss's own, and its graph is the parameterisation's alone, not the questions'
        shift = torch.einsum("kab,rab->rk", self.basis, matrices - at)  # zero, but it carries M's derivatives in theta
        model = (
            (kl_gradient * matrices).sum()
            + 0.5 * (shift[:, None, :] @ kl_hessian @ shift[..., None]).sum()
            - log_prior.sum()
        )
        [gradient] = torch.autograd.grad(model, theta, create_graph=True)
        hessian = _hessian_rows(gradient, theta, matrices.shape[-1]).transpose(0, 1)
        return (kl - log_prior).detach(), gradient.detach(), (hessian + hessian.mT) / 2

    def _closed_form(
        self, theta: torch.Tensor, kl_gradient: torch.Tensor, kl_hessian: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The KL's gradient (B, P) and Hessian (B, P, P) in theta from its gradient G (B, d, d) and Hessian K (B, k, k)
        in M, for M = E Sh(w) / ||Sh||_F: J^T K J + E d2[tr(G Sh) / ||Sh||_F] (`shape_derivatives`), the scale's
        row and column from E's derivatives. theta's order is `names`; w's is (raw_costs[, raw_correlations])."""
        parts = self.parameters_of(theta)
        tau = parts.get("metric.log_scale")
        tau = None if tau is None else tau[:, 0]
        shape = self._shape_of(parts)
        jacobian = scaled_jacobian(shape, tau)  # dM/d(w, tau) (B, d, d, P)
        _, gradient, curvature = scaled_contraction(shape, kl_gradient, tau)
        coordinates = torch.einsum("kab,rabw->rkw", self.basis, jacobian)  # M's basis coordinates' Jacobian
        hessian = coordinates.mT @ kl_hessian @ coordinates + curvature
        order = self._closed_form_order
        return gradient[:, order], hessian[:, order][:, :, order]

    def gradients(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss (B,), KL (B,), M (B, d, d), gradient (B, P)) of every problem at theta (B, P), detached: one
        pass with a gradient, no Hessian."""
        theta = theta.detach().requires_grad_(bool(self.sizes))
        loss, kl, matrices = self.terms(theta, torch.arange(self.problems, device=theta.device))
        gradient = torch.autograd.grad(loss.sum(), theta)[0] if self.sizes else torch.zeros_like(theta)
        return loss.detach(), kl.detach(), matrices.detach().clone(), gradient
