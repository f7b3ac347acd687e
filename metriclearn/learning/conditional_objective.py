"""`ConditionalObjective`: B problems of fitting a start-dependent (`Conditional`) metric, values and derivatives.

Problem b minimises sum_i w_bi KL(f_bi || softmax(-d_i(M_b(q_s,i)))) - log_prior(theta_b), each
question measured by the metric at its own start. It offers `BatchedObjective`'s interface
(`problems`, `size`, `names`, `parameters_of`, `terms`, `derivatives`, `gradients`), so the solver of
every fit (`metriclearn.learning.levenberg_marquardt`) runs on it unchanged; `BatchedFit.matrices`
are then (B, n, d, d), one M per question.

The exact Hessian is assembled in two steps:

1. each question's KL is a function of its own raw vector theta(q_s) (`Conditional.raw`,
   d(d+1)/2 [+ 1] values; `matrix_from_raw` takes it to M), so its value, gradient and R x R
   Hessian in it come in closed form (`metriclearn.learning.raw_derivatives`), for all the
   problems' questions at once; each problem's questions of weight 0 (another fold's or split's)
   are left out of it, their terms being 0 (problems that count fewer than others are padded
   with weight-0 questions);
2. through raw = theta_0 + W phi(q_s): sum_i J_i^T H_i J_i (J_i the raw vector's Jacobian in the
   parameters) plus the Hessian of sum_i g_i . raw_i(theta) - log_prior, which holds the basis'
   own second derivatives (the MLP's) and the prior's. For the Fourier basis (or none) raw is
   linear in the parameters, J_i = (1, phi(q_s,i)) on the grid of raw coordinates times features,
   so both sums are products of the questions' H_i and g_i with their features; the MLP's J_i
   comes from forward mode.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction").batch()
>>> objective = ConditionalObjective(3, batch["start"], batch["choices"], batch["probs"][None],
...                                  continuous=[True, False, False], options={"joints": [0]})
>>> objective.names, objective.size
(('metric.raw_costs', 'metric.raw_correlations', 'metric.coefficients'), 18)
>>> loss, gradient, hessian = objective.derivatives(objective.initial()[None], torch.arange(1))
>>> loss.shape, gradient.shape, hessian.shape
(torch.Size([1]), torch.Size([1, 18]), torch.Size([1, 18, 18]))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn
from torch.func import functional_call, grad, hessian, jacfwd, vmap

from metriclearn.learning.batched_objective import BatchedProblems, check_problems
from metriclearn.learning.raw_derivatives import question_derivatives
from metriclearn.model import choice_model
from metriclearn.model.metrics import Conditional
from metriclearn.model.metrics.conditional import Basis

__all__ = ["ConditionalObjective"]


class _Raw(nn.Module):
    """The metric's raw vectors at the starts and its log prior as one call, for `functional_call`."""

    def __init__(self, metric: Conditional):
        super().__init__()
        self.metric = metric

    def forward(self, start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.metric.raw(start), self.metric.log_prior()


class ConditionalObjective(BatchedProblems):
    """The B problems of fitting a `Conditional` metric: start (n, d) or (B, n, d), choices (n, m, d) or
    (B, n, m, d), probs (B, n, m), weights (B, n) (0 leaves a question out of a problem; None: all 1).

    `options` are the family's own (basis, frequencies, joints, hidden, strength, lkj_eta, seed). The
    parameters theta (B, P) are the metric's, flattened in the order of `names` (their names in a
    module holding the metric as its ``metric``, as `MetricLearner` does); `initial()` is the
    metric's initial point (W = 0, the Euclidean metric, and the MLP's seeded first layer).
    """

    def __init__(
        self,
        dof: int,
        start: torch.Tensor,
        choices: torch.Tensor,
        probs: torch.Tensor,
        weights: torch.Tensor | None = None,
        continuous: Sequence[bool] | None = None,
        normalization: str = "frobenius",
        options: Mapping[str, object] | None = None,
    ):
        metric = Conditional(dof, continuous, normalization, **dict(options or {}))
        self.start, self.choices, self.probs, self.weights = check_problems(start, choices, probs, weights, dof)
        self.dof, self.continuous = dof, metric.continuous.to(self.probs.device)
        self.metric = metric.to(self.probs.device)
        self._raw = _Raw(self.metric)
        free = [(name, p.numel()) for name, p in self._raw.named_parameters()]
        self.names: tuple[str, ...] = tuple(name for name, _ in free)
        self.sizes: list[int] = [size for _, size in free]
        self.shared = self.start.ndim == 2
        self._slots = None if self.metric.basis is Basis.MLP else self._linear_slots()

    def _linear_slots(self) -> torch.Tensor:
        """Each parameter's place (P,) in the grid (R, F + 1) of raw coordinate r times feature f (f = 0 the
        constant 1): raw = theta_0 + W phi(q_s) [+ the log-scale] is then grid . (1, phi(q_s))."""
        d, width = self.dof, self.metric.size + 1
        places = {
            "metric.raw_costs": torch.arange(d) * width,
            "metric.raw_correlations": torch.arange(d, d * (d + 1) // 2) * width,
            "metric.coefficients": torch.arange(d * (d + 1) // 2 * width).reshape(-1, width)[:, 1:].flatten(),
            "metric.log_scale": torch.tensor([d * (d + 1) // 2 * width]),
        }
        return torch.cat([places[name] for name in self.names]).to(self.probs.device)

    def initial(self) -> torch.Tensor:
        """The metric's parameters as built, flattened: (P,)."""
        return torch.cat([p.detach().reshape(-1) for _, p in self._raw.named_parameters()])

    def parameters_of(self, theta: torch.Tensor) -> dict[str, torch.Tensor]:
        """One problem's parameters (P,) by name, in their shapes."""
        shapes = [p.shape for _, p in self._raw.named_parameters()]
        return {n: v.reshape(s) for n, v, s in zip(self.names, torch.split(theta, self.sizes), shapes)}

    def _questions(self, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (self.start, self.choices) if self.shared else (self.start[rows], self.choices[rows])

    def _raw_of(self, theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(raw vectors (len(rows), n, R), log prior (len(rows),)) at parameters theta (len(rows), P)."""
        return vmap(self._raw_at, in_dims=(0, None if self.shared else 0))(theta, self._questions(rows)[0])

    def _raw_at(self, theta: torch.Tensor, start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One problem's (raw vectors (n, R), log prior ()) at theta (P,) and starts (n, d)."""
        return functional_call(self._raw, self.parameters_of(theta), (start,))

    def _kl(self, matrices: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(KL (len(rows),), log sigma (len(rows), n, m)) at one M per question (len(rows), n, d, d)."""
        s, c = self._questions(rows)
        log_sigma = choice_model.choice_log_probabilities(matrices, s, c, self.continuous)
        return (choice_model.kl_divergence(self.probs[rows], log_sigma) * self.weights[rows]).sum(-1), log_sigma

    def terms(self, theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss, KL, M) of the problems `rows` at theta: (len(rows),), (len(rows),), (len(rows), n, d, d)."""
        raw, log_prior = self._raw_of(theta, rows)
        matrices = self.metric.matrix_from_raw(raw)
        kl = self._kl(matrices, rows)[0]
        return kl - log_prior, kl, matrices

    def _chain(
        self, theta: torch.Tensor, start: torch.Tensor, raw_gradient: torch.Tensor, raw_hessian: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One problem's (gradient (P,), Hessian (P, P)) of its KL minus its log prior at theta (P,), from its
        questions' KL gradients (n, R) and Hessians (n, R, R) in their raw vectors at starts (n, d)."""

        jacobian = jacfwd(lambda t: self._raw_at(t, start)[0])(theta)  # (n, R, P)

        def linear(t: torch.Tensor) -> torch.Tensor:  # the KL to first order in raw, and the prior, exact in theta
            r, prior = self._raw_at(t, start)
            return (raw_gradient * r).sum() - prior

        curvature = torch.einsum("nrp,nrs,nsq->pq", jacobian, raw_hessian, jacobian) + hessian(linear)(theta)
        return grad(linear)(theta), (curvature + curvature.mT) / 2

    def _prior(self, theta: torch.Tensor) -> torch.Tensor:
        """One problem's log prior () at theta (P,)."""
        return self._raw_at(theta, self.start.new_zeros(0, self.dof))[1]

    def _linear_chain(
        self, theta: torch.Tensor, start: torch.Tensor, raw_gradient: torch.Tensor, raw_hessian: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """`_chain` of B problems at once where raw is linear in the parameters (the Fourier basis, or none): theta
        (B, P), start (B, n, d), raw_gradient (B, n, R), raw_hessian (B, n, R, R). With Phi_i = (1, phi(q_s,i)),
        the KL's gradient on the (r, f) grid is sum_i g_ir Phi_if and its Hessian sum_i H_irs Phi_if Phi_ig."""
        b, _, r = raw_gradient.shape
        features = torch.cat([torch.ones_like(start[..., :1]), self.metric.features(start)], dim=-1)  # (B, n, F+1)
        width = features.shape[-1]
        grid_gradient = (raw_gradient.mT @ features).flatten(1)
        outer = (features[..., :, None] * features[..., None, :]).flatten(-2)  # (B, n, (F+1)^2)
        grid = (raw_hessian.flatten(-2).mT @ outer).reshape(b, r, r, width, width)
        grid = grid.permute(0, 1, 3, 2, 4).reshape(b, r * width, r * width)
        prior_gradient, prior_hessian = vmap(lambda t: (grad(self._prior)(t), hessian(self._prior)(t)))(theta)
        curvature = grid[:, self._slots][:, :, self._slots] - prior_hessian
        return grid_gradient[:, self._slots] - prior_gradient, (curvature + curvature.mT) / 2

    def derivatives(self, theta: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss (len(rows),), gradient (len(rows), P), Hessian (len(rows), P, P)) of the problems `rows` at theta."""
        start, choices = self._questions(rows)
        probs, weights = self.probs[rows], self.weights[rows]
        counted = weights != 0  # (len(rows), n); the other questions' terms are 0
        k = int(counted.sum(-1).max())
        # each problem's counted questions first, the first k of them (the rest weight 0)
        order = torch.argsort((~counted).to(torch.int8), dim=-1, stable=True)[:, :k]
        problem = torch.arange(len(order), device=order.device)[:, None]
        start, choices = (x[order] if self.shared else x[problem, order] for x in (start, choices))
        probs, weights = probs[problem, order], weights[problem, order]
        with torch.no_grad():
            theta = theta.detach()
            raw, log_prior = vmap(self._raw_at)(theta, start)  # (len(rows), k, R), (len(rows),)
            kl, raw_gradient, raw_hessian = question_derivatives(
                self.metric, raw.flatten(0, 1), start.flatten(0, 1), choices.flatten(0, 1), probs.flatten(0, 1),
                weights.flatten(0, 1),
            )  # fmt: skip
            shape = raw.shape
            chain = vmap(self._chain) if self._slots is None else self._linear_chain
            gradient, curvature = chain(
                theta, start, raw_gradient.reshape(shape), raw_hessian.reshape(*shape, shape[-1])
            )
        return kl.reshape(shape[:2]).sum(-1) - log_prior, gradient, curvature

    def gradients(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss (B,), KL (B,), M (B, n, d, d), gradient (B, P)) of every problem at theta (B, P), detached."""
        theta = theta.detach().requires_grad_(True)
        loss, kl, matrices = self.terms(theta, torch.arange(self.problems, device=theta.device))
        [gradient] = torch.autograd.grad(loss.sum(), theta)
        return loss.detach(), kl.detach(), matrices.detach().clone(), gradient
