"""`ExpectationMaximization`: one EM run of a mixture of metrics over participants, its state explicit.

Participant p's answers c_p (n, m) all come from one component k, chosen with probability
pi_k; under component k they have log-likelihood L_pk = sum c_p log sigma(M_k)
(`metriclearn.model.likelihood`). The marginal log-likelihood is

    LL = sum_p w_p logsumexp_k (log pi_k + L_pk),        w_p: how many times p counts.

- E-step: the posterior r_pk = softmax_k(log pi_k + L_pk) of every participant (float64, log-sum-exp).
- M-step: pi_k = sum_p w_p r_pk / sum_p w_p; for each free component, the responsibility-weighted
  pooled counts C_k = sum_p w_p r_pk c_p (n, m) make its objective sum_ij C_kij log sigma_ij(M_k),
  which is minus a weighted KL, sum_i q_ki KL(C_ki / q_ki || sigma_i), q_ki = sum_j C_kij, up to a
  constant: a `fit_batched` problem with frequencies C_k / q_k and question weights q_k (scaled to
  mean 1, which moves no optimum). All free components of one family are one `fit_batched` call.

A conditional component (M(q_s), `metriclearn.model.metrics.Conditional`) is measured at each question's start:
with one, `matrices` are (K, n, d, d), the constant components' M repeated over the n questions, and its M-step
fit is a `ConditionalObjective` problem (`metriclearn.learning.mixture.joint_fit`). Its prior on W makes that
fit a penalised one, so with a prior strength > 0 EM raises the penalised likelihood and LL itself may dip
by about the prior's change.

With `lapse` every component answers by (1 - eps_k) sigma(M_k) + eps_k / m, its own lapse eps_k
(`lapses`, starting at 0; `metriclearn.learning.mixture.lapse`): L_pk includes it, and the M-step
fits each free metric to its counts C_k weighted by each answer's posterior of coming from the
metric, then sets eps_k to the maximum of sum_ij C_kij log((1 - eps) sigma_ij(M_k) + eps / m) over
[0, LAPSE_MAX] (0 for a pinned beta = 0 component, whose answers are random whatever eps).

Each M-step starts from the previous parameters and its solver takes only steps that lower its
loss, so no M-step lowers the expected complete-data log-likelihood, and LL never falls from one
iteration to the next (`trace`). The run stops once the relative change of LL over an M-step from
an EM state (not from an extrapolated one) is within `tolerance` (converged, if that M-step's fits
converged too) or after `max_iter` M-steps.

The lapse's own missing information (which answers were random) makes EM with lapses converge
slowly, so `run` accelerates it by default (`metriclearn.learning.mixture.acceleration`: every two
M-steps a SQUAREM extrapolation of `state`, kept only where its LL is at least the current one's,
so the trace still never falls and the fixed points are EM's own); without lapses, plain EM.

>>> import torch
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> from metriclearn.learning.mixture.components import parse_components
>>> from metriclearn.learning.mixture.mixture_data import MixtureData
>>> data = MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"))
>>> components = parse_components(["euclidean", {"family": "euclidean", "beta": 0.0}], dof=3)
>>> em = ExpectationMaximization(data, components, {"euclidean": torch.zeros(1, 1, dtype=torch.float64)})
>>> em.run(max_iter=200, tolerance=1e-10)
>>> em.converged, all(b >= a for a, b in zip(em.trace, em.trace[1:]))
(True, True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_objective import BatchedObjective
from metriclearn.learning.mixture.acceleration import extrapolate, trial_lengths
from metriclearn.learning.mixture.components import Component
from metriclearn.learning.mixture.joint_fit import FitShare, fit_jointly
from metriclearn.learning.mixture.lapse import LAPSE_MAX, maximize_lapse, metric_counts
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.model.choice_model import choice_log_probabilities
from metriclearn.model.likelihood import answer_log_likelihood

__all__ = ["ExpectationMaximization", "free_groups", "maximize_together", "run_together"]


def free_groups(components: Sequence[Component]) -> dict[str, list[int]]:
    """The free components' indices by family, each list in component order: one `fit_batched` call each."""
    groups: dict[str, list[int]] = {}
    for k, component in enumerate(components):
        if component.free:
            groups.setdefault(component.family, []).append(k)
    return groups


class ExpectationMaximization:
    """EM from `parameters` (family -> (B_f, P_f), the free components' of that family in component
    order, as `fit_batched` orders them) and `log_weights` (K,; None: equal weights); `lapse`: whether the
    components answer with a lapse of their own (module doc), starting from `lapses` (K,; None: zeros).

    State: `parameters`, `matrices` (K, d, d), or (K, n, d, d) with a conditional component (`per_question`), `log_weights` (K,), `lapses` (K,; zeros without `lapse`),
    `responsibilities` (P, K) of the last E-step, `pooled` (K, n, m) their weighted counts, `trace` (the LL of
    every E-step), `iterations` (M-steps taken), `converged`; in a run, `accelerate` and `states` (the EM states
    since the last extrapolation). The M-step's fits share one solver with those of other runs when the runs go
    in lockstep (`run_together`).
    """

    def __init__(
        self,
        data: MixtureData,
        components: Sequence[Component],
        parameters: Mapping[str, torch.Tensor],
        log_weights: torch.Tensor | None = None,
        lapse: bool = False,
        lapses: torch.Tensor | None = None,
    ):
        self.data, self.components, self.lapse = data, tuple(components), lapse
        self.groups = free_groups(self.components)
        if set(parameters) != set(self.groups):
            raise MetricLearnError(f"parameters for {sorted(parameters)}; the free families are {sorted(self.groups)}")
        k = len(self.components)
        self.log_weights = torch.full((k,), -torch.log(torch.tensor(float(k))).item(), dtype=torch.float64)
        if log_weights is not None:
            self.log_weights = log_weights.detach().to(torch.float64).clone()
        self.per_question = any(c.conditional for c in self.components)
        questions = (data.start.shape[0],) if self.per_question else ()
        self.matrices = torch.zeros(k, *questions, data.dof, data.dof, dtype=torch.float64)
        self.lapses = torch.zeros(k, dtype=torch.float64)
        self.lapsing = torch.tensor([lapse and not c.random for c in self.components])  # which lapses are estimated
        if lapses is not None:
            self.lapses = torch.where(self.lapsing, lapses.detach().to(torch.float64), 0.0)
        for index, component in enumerate(self.components):
            if not component.free:
                self._place([index], component.matrix()[None])
        self.parameters: dict[str, torch.Tensor] = {}
        self.names: dict[str, tuple[str, ...]] = {}
        self.objectives: dict[str, tuple[BatchedObjective, torch.Tensor]] = {}  # family -> (objective, its rows)
        self.damping = {
            family: torch.full((len(rows),), float("nan"), dtype=torch.float64) for family, rows in self.groups.items()
        }
        self.fits_stopped = self.fits_converged = True
        pooled = torch.einsum("p,pnm->nm", data.multiplicity, data.counts)
        for family, rows in self.groups.items():  # the matrices at the given parameters: a fit of no iterations
            counts = pooled.expand(len(rows), -1, -1)
            initial, damping = [parameters[family]], [self.damping[family]]
            self.absorb(family, fit_jointly(data, family, [counts], initial, damping, 0, self.options(family))[0])
        self.responsibilities = torch.full((len(data.participant_ids), k), float("nan"), dtype=torch.float64)
        self.trace: list[float] = []
        self.iterations, self.converged = 0, False
        self.accelerate, self.states = lapse, []
        self.pooled = torch.zeros(k, *data.counts.shape[1:], dtype=torch.float64)

    def options(self, family: str) -> dict[str, object]:
        """The family options of the free components of `family` (a conditional family's; {} for a constant one)."""
        return self.components[self.groups[family][0]].metric_options()

    def _place(self, rows: Sequence[int], matrices: torch.Tensor) -> None:
        """Set the matrices of components `rows` from (len(rows), d, d), or (len(rows), n, d, d) per question."""
        if self.per_question and matrices.ndim == 3:
            matrices = matrices[:, None].expand(-1, self.matrices.shape[1], -1, -1)
        self.matrices[list(rows)] = matrices

    def absorb(self, family: str, share: FitShare) -> None:
        """Take the fits of the free components of `family` (`fit_jointly`'s share of this run)."""
        self.objectives[family], self.damping[family] = (share.objective, share.rows), share.damping
        self.parameters[family], self.names[family] = share.parameters, share.parameter_names
        self._place(self.groups[family], share.matrices)
        self.fits_stopped = self.fits_stopped and bool(share.stopped.all())
        self.fits_converged = self.fits_converged and bool(share.converged.all())

    def start_from(self, responsibilities: torch.Tensor) -> None:
        """Start from given classes instead of the parameters: the responsibilities (P, K) (rows summing to 1, e.g.
        a simulation's recorded groups, one-hot) and an M-step from them; `run` goes on with an E-step."""
        shape = (len(self.data.participant_ids), len(self.components))
        rows = responsibilities.sum(-1) if responsibilities.shape == shape else None
        if rows is None or not bool((responsibilities >= 0).all()) or not torch.allclose(rows, torch.ones_like(rows)):
            raise MetricLearnError(
                f"responsibilities of shape {tuple(responsibilities.shape)}; expected {shape} probabilities, "
                "each row summing to 1"
            )
        self.responsibilities = responsibilities.to(torch.float64).clone()
        self.maximization()

    def component_log_likelihoods(self) -> torch.Tensor:
        """L_pk: every participant's answers under every component, (P, K)."""
        d = self.data
        lapse = self.lapses if self.lapse else None
        return answer_log_likelihood(
            d.counts[:, None], self.matrices, d.start, d.choices, d.continuous, lapse, self.per_question
        )

    def _log_sigma(self) -> torch.Tensor:
        """log sigma(M_k) without the lapse, every component's: (K, n, m)."""
        d = self.data
        matrices = self.matrices if self.per_question else self.matrices[:, None]
        return choice_log_probabilities(matrices, d.start, d.choices, d.continuous)

    def _posterior(self) -> tuple[torch.Tensor, float]:
        """(responsibilities (P, K), LL) at the current parameters."""
        joint = self.log_weights + self.component_log_likelihoods()
        marginal = torch.logsumexp(joint, dim=-1)
        return torch.exp(joint - marginal[:, None]), float((self.data.multiplicity * marginal).sum())

    def expectation(self) -> None:
        """The posterior classes at the current parameters; their LL joins `trace`."""
        self.responsibilities, log_likelihood = self._posterior()
        self.trace.append(log_likelihood)

    def state(self) -> torch.Tensor:
        """The parameters as one vector: the log weights (K,), the lapses (K,), each family's parameters (flat)."""
        return torch.cat([self.log_weights, self.lapses, *(self.parameters[f].flatten() for f in self.groups)])

    def restore(self, state: torch.Tensor) -> None:
        """Set the parameters from a `state` vector: the log weights normalised, the lapses clipped to
        [0, LAPSE_MAX] (0 where not estimated), the free components' matrices from their parameters."""
        k = len(self.components)
        self.log_weights = state[:k] - torch.logsumexp(state[:k], dim=0)
        self.lapses = torch.where(self.lapsing, state[k : 2 * k].clamp(0.0, LAPSE_MAX), 0.0)
        offset = 2 * k
        for family, rows in self.groups.items():
            shape = self.parameters[family].shape
            theta = state[offset : offset + shape.numel()].reshape(shape)
            offset += shape.numel()
            objective, objective_rows = self.objectives[family]
            with torch.no_grad():
                self._place(rows, objective.terms(theta, objective_rows)[2])
            self.parameters[family] = theta.clone()

    def maximization(self, max_iter: int = 1000) -> None:
        """New weights, family by family new free components, then (with `lapse`) new lapses, from the current
        responsibilities (at most `max_iter` solver iterations each: fewer make a generalised EM step, which still
        lowers no likelihood)."""
        maximize_together([self], max_iter)

    def weigh(self) -> torch.Tensor:
        """The M-step's first part: new weights from the current responsibilities; the counts (K, n, m) each
        component's metric is fitted to (`maximize_together` fits them, `finish_maximization` ends the M-step)."""
        weighted = self.data.multiplicity[:, None] * self.responsibilities
        shares = weighted.sum(0)
        self.log_weights = torch.log(shares / shares.sum())
        self.pooled = torch.einsum("pk,pnm->knm", weighted, self.data.counts)
        self.fits_stopped = self.fits_converged = True
        return metric_counts(self.pooled, self._log_sigma(), self.lapses) if self.lapse else self.pooled

    def finish_maximization(self) -> None:
        """The M-step's last part, after the fits: (with `lapse`) new lapses."""
        if self.lapse:
            self.lapses = torch.where(self.lapsing, maximize_lapse(self.pooled, self._log_sigma()), 0.0)
        self.iterations += 1

    def _accelerate(self, states: list[torch.Tensor]) -> None:
        """From the last three EM states (`states`, the current one last, its E-step done), the first SQUAREM
        extrapolation (`metriclearn.learning.mixture.acceleration`) whose LL is at least the current one's; the
        current state kept where none is."""
        current, responsibilities = states[-1], self.responsibilities
        for alpha in trial_lengths(*states):
            self.restore(extrapolate(*states, alpha))
            trial, log_likelihood = self._posterior()
            if log_likelihood >= self.trace[-1]:
                self.responsibilities = trial
                self.trace.append(log_likelihood)
                return
        self.restore(current)
        self.responsibilities = responsibilities

    def begin(self, accelerate: bool | None = None) -> None:
        """Start a run (`run`): an E-step, the state it starts from; `accelerate` None: with `lapse`."""
        self.accelerate = self.lapse if accelerate is None else accelerate
        self.expectation()
        self.states = [self.state()]

    def proceed(self, tolerance: float) -> bool:
        """After an M-step of a run: an E-step and the convergence test (True: the run has ended), else, every
        two M-steps with `accelerate`, an extrapolation (`run`)."""
        self.expectation()
        settled = abs(self.trace[-1] - self.trace[-2]) <= tolerance * abs(self.trace[-1])
        if self.fits_stopped and settled and len(self.states) > 0:
            self.converged = self.fits_converged
            return True
        self.states.append(self.state())
        if self.accelerate and len(self.states) == 3:
            self._accelerate(self.states)
            self.states = []
        return False

    def run(self, max_iter: int, tolerance: float, fit_iterations: int = 1000, accelerate: bool | None = None) -> None:
        """E-steps and M-steps (each fit at most `fit_iterations` solver iterations) until the LL's relative
        change is within `tolerance` after an M-step whose fits stopped by their own rule, or `max_iter` M-steps.

        With `accelerate` (None: with `lapse`), after every two M-steps a SQUAREM extrapolation where it does not
        lower the LL, then an M-step from it before the next test (module doc)."""
        run_together([self], max_iter, tolerance, fit_iterations, accelerate)


def maximize_together(runs: Sequence[ExpectationMaximization], max_iter: int = 1000) -> None:
    """An M-step of every run (of one data set and one specification), each family's fits of all of them one
    `fit_jointly` call (each run's fits its own problems, at most `max_iter` solver iterations each)."""
    first = runs[0]
    if any(run.data is not first.data or run.components != first.components for run in runs):
        raise MetricLearnError("runs fitted together must share one MixtureData and one component specification")
    counts = [run.weigh() for run in runs]
    for family, rows in first.groups.items():
        blocks = [c[rows] for c in counts]
        initial, damping = [run.parameters[family] for run in runs], [run.damping[family] for run in runs]
        shares = fit_jointly(first.data, family, blocks, initial, damping, max_iter, first.options(family))
        for run, share in zip(runs, shares):
            run.absorb(family, share)
    for run in runs:
        run.finish_maximization()


def run_together(
    runs: Sequence[ExpectationMaximization],
    max_iter: int,
    tolerance: float,
    fit_iterations: int = 1000,
    accelerate: bool | None = None,
) -> None:
    """Every run's `ExpectationMaximization.run` in lockstep: each M-step of the runs still going one
    `maximize_together`, the E-steps, tests and extrapolations each run's own; a run leaves once it has converged
    or taken `max_iter` M-steps. Each run ends where it would alone (its fits are its own problems), up to the
    batch's rounding (`metriclearn.learning.mixture.joint_fit`)."""
    for run in runs:
        run.begin(accelerate)
    going = [run for run in runs if run.iterations < max_iter]
    while going:
        maximize_together(going, fit_iterations)
        going = [run for run in going if not run.proceed(tolerance) and run.iterations < max_iter]
