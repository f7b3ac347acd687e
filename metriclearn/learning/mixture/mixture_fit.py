"""`fit_mixture`: a mixture of metrics fitted by EM over participants, from seeded restarts, labels in canonical order.

The restarts start from data-driven candidate metrics: each free family's free-scale fit to
everyone's pooled answers, perturbed by seeded noise (standard deviation `spread` in the
family's raw parameters). Restart 0 keeps the first component of each family at the pooled fit
(the others perturbed, so that components of one family differ); every later restart perturbs
all. The weights start equal and the first E-step assigns every participant by the likelihood of
their own answers, so the start, and every later step, treats participants alike: relabelling
them (a permutation of who is who) permutes the responsibilities and changes nothing else. The
noise is drawn from a generator seeded with `seed`: a fit is deterministic for a seed.

With `initial` (an earlier fit of the same specification, e.g. of the answers before the last few came) one
more run starts from that fit's EM state (`MixtureFit.state`: its free components' parameters, its weights and
lapses; the first E-step reassigns every participant, so the participants need not be the same), after the
seeded restarts, whose draws it leaves as they were. It competes with them on the same terms: the kept run is
the one of largest final log-likelihood, EM's objective for constant components (a conditional component's
prior aside, as for the restarts), a restart on ties. So a warm-started fit ends no lower than the restarts
alone would, and where the earlier optimum is still the best one found it stays there instead of jumping
to whichever optimum the restarts reach from the pooled fit.

The restarts run in lockstep (`run_together`: each M-step of the restarts still going one batched fit,
each restart with its own E-steps, extrapolations and stopping rule), so that a fit takes about the
longest restart's M-steps rather than their sum; each restart ends where it would alone (to rounding). The run
with the largest log-likelihood is kept (the first of equals). Its components are then
put in canonical order: in the order the specification lists them, components of the same
specification by decreasing weight (then by their order in the run).

>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> dataset = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
>>> fit = fit_mixture(dataset, components=["full", "euclidean"], seed=0, restarts=2)
>>> [c.label for c in fit.components], fit.responsibilities.shape, fit.parameters
(['full', 'euclidean'], torch.Size([23, 2]), 8)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from metriclearn.data import PreferenceDataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.conditional_fit import fit_conditional_batched
from metriclearn.learning.mixture.components import Component, parse_components
from metriclearn.learning.mixture.expectation_maximization import (
    ExpectationMaximization,
    free_groups,
    run_together,
)
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.learning.mixture.mixture_result import MixtureComponent, MixtureFit, MixtureState, component_metric
from metriclearn.model.metrics import METRICS

__all__ = ["MixtureOptions", "canonical_order", "fit_mixture", "pooled_starts", "restart_parameters", "warm_run"]


@dataclass(frozen=True)
class MixtureOptions:
    """`restarts` (>= 1), at most `max_iter` EM iterations (>= 1) each, `tolerance` (> 0) on the
    log-likelihood's relative change, `spread` (>= 0) of the restarts' perturbations, `seed` (an int),
    `lapse` (a bool: each component answers with a lapse of its own, estimated)."""

    restarts: int = 4
    max_iter: int = 500
    tolerance: float = 1e-9
    spread: float = 1.0
    seed: int = 0
    lapse: bool = False

    def __post_init__(self) -> None:
        for name, least in (("restarts", 1), ("max_iter", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise MetricLearnError(f"{name}={value!r}; expected an int >= {least}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise MetricLearnError(f"seed={self.seed!r}; expected an int")
        if not isinstance(self.lapse, bool):
            raise MetricLearnError(
                f"lapse={self.lapse!r}; expected true or false (whether each component's lapse is estimated)"
            )
        for name, positive in (("tolerance", True), ("spread", False)):
            value = getattr(self, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not number or value < 0 or (positive and value == 0):
                raise MetricLearnError(f"{name}={value!r}; expected a finite number {'>' if positive else '>='} 0")


def canonical_order(components: Sequence[Component], weights: torch.Tensor) -> list[int]:
    """order[k]: the run's component that goes to position k. Each position keeps its specification;
    positions of one specification take its components by decreasing weight (stable)."""
    order = list(range(len(components)))
    for spec in dict.fromkeys(components):
        positions = [k for k, component in enumerate(components) if component == spec]
        ranked = sorted(positions, key=lambda k: -float(weights[k]))
        for position, source in zip(positions, ranked):
            order[position] = source
    return order


def pooled_starts(
    data: MixtureData, groups: dict[str, list[int]], options: Mapping[str, Mapping[str, object]] | None = None
) -> dict[str, torch.Tensor]:
    """Each free family's free-scale fit to everyone's pooled answers: family -> (1, P) parameters; a conditional
    family's (`fit_conditional_batched`, warm-started from the constant full fit) with its `options[family]`."""
    pooled = torch.einsum("p,pnm->nm", data.multiplicity, data.counts)
    totals = pooled.sum(-1)
    problem = (data.dof, data.start, data.choices, (pooled / totals[:, None])[None], (totals / totals.mean())[None])
    starts = {}
    for family in groups:
        if METRICS[family].conditional:
            family_options = (options or {}).get(family)
            fit, _ = fit_conditional_batched(*problem, data.continuous, "free", family_options)
        else:
            fit = fit_batched(family, *problem, data.continuous, "free")
        starts[family] = fit.parameters
    return starts


def restart_parameters(
    starts: dict[str, torch.Tensor], groups: dict[str, list[int]], restart: int, generator, spread: float
) -> dict[str, torch.Tensor]:
    """Restart `restart`'s parameters: the pooled fits, perturbed (restart 0: all but each family's first)."""
    parameters = {}
    for family, rows in groups.items():
        start = starts[family].expand(len(rows), -1)
        noise = torch.randn(start.shape, generator=generator, dtype=torch.float64)
        if restart == 0:
            noise[0] = 0.0
        parameters[family] = start + spread * noise
    return parameters


def warm_run(
    data: MixtureData,
    components: Sequence[Component],
    starts: dict[str, torch.Tensor],
    initial: MixtureFit,
    lapse: bool = False,
) -> ExpectationMaximization:
    """The EM run from `initial`'s state on `data`; MetricLearnError unless `initial` is a fit of `components` (their
    labels, each free family's parameter shape as `starts` (family -> (1, P)) has it) with the same `lapse`."""
    state, groups = initial.state, free_groups(components)
    labels = [c.label for c in components]
    expected = {family: (len(rows), starts[family].shape[-1]) for family, rows in groups.items()}
    shapes = {family: tuple(theta.shape) for family, theta in state.parameters.items()}
    if [c.label for c in initial.components] != labels or shapes != expected or initial.lapse != lapse:
        raise MetricLearnError(
            f"initial fit of components {[c.label for c in initial.components]} with parameters {shapes}, "
            f"lapse={initial.lapse}; expected a fit of {labels} with parameters {expected}, lapse={lapse}"
        )
    return ExpectationMaximization(data, components, state.parameters, state.log_weights, lapse, state.lapses)


def _state(em: ExpectationMaximization, order: list[int]) -> MixtureState:
    """The run's EM state, its components in `order`."""
    parameters = {}
    for family, rows in em.groups.items():
        parameters[family] = em.parameters[family][[rows.index(order[k]) for k in rows]].clone()
    return MixtureState(parameters, em.log_weights[order].clone(), em.lapses[order].clone())


def _result(em: ExpectationMaximization, order: list[int], restarts: list[float]) -> MixtureFit:
    """The kept run as a `MixtureFit`, its components in `order`."""
    data, components = em.data, em.components
    weights = em.log_weights.exp()[order]
    fitted = []
    for position, k in enumerate(order):
        component = components[k]
        names, theta = (), torch.zeros(0, dtype=torch.float64)
        if component.free:
            rows = em.groups[component.family]
            names, theta = em.names[component.family], em.parameters[component.family][rows.index(k)]
        metric = component_metric(component, data.dof, data.continuous, names, theta)
        summary = MixtureComponent.of(
            component, metric, em.matrices[k].clone(), float(weights[position]), float(em.lapses[k])
        )
        fitted.append(summary)
    parameters = sum(c.free_parameters(data.dof, em.lapse) for c in components) + len(components) - 1
    log_likelihood = em.trace[-1]
    return MixtureFit(
        components=tuple(fitted),
        weights=weights,
        participant_ids=data.participant_ids,
        responsibilities=em.responsibilities[:, order].clone(),
        log_likelihood=log_likelihood,
        log_likelihood_per_answer=log_likelihood / data.answers,
        answers=data.answers,
        participants=data.participants,
        parameters=parameters,
        bic=MixtureFit.information_criterion(log_likelihood, parameters, data.participants),
        iterations=em.iterations,
        converged=em.converged,
        trace=tuple(em.trace),
        restart_log_likelihoods=tuple(restarts),
        state=_state(em, order),
        lapse=em.lapse,
    )


def fit_mixture(
    dataset: PreferenceDataset | MixtureData,
    components: int | Sequence = 2,
    family: str = "full",
    seed: int = 0,
    restarts: int = 4,
    max_iter: int = 500,
    tolerance: float = 1e-9,
    spread: float = 1.0,
    lapse: bool = False,
    options: Mapping[str, object] | None = None,
    initial: MixtureFit | None = None,
) -> MixtureFit:
    """Fit a mixture of metrics to the answers of `dataset`'s participants (those with answers in it).

    `components`: an int K (K free components of `family`) or a list (`parse_components`), e.g.
    ["full", "euclidean"] or ["full", {"family": "euclidean", "beta": 0.0}]. `lapse`: each component
    answers by (1 - eps_k) sigma(M_k) + eps_k / m, eps_k in [0, 0.5] estimated (docs/mixture.md); off, the
    model without lapses. `options`: the conditional components' family options (basis, frequencies, joints,
    hidden, strength (a number), lkj_eta, seed; `metriclearn.model.metrics.Conditional`). `initial`: an earlier fit
    of the same components and lapse setting, one more run's start (module doc; its final log-likelihood last in
    `restart_log_likelihoods`). The other arguments are `MixtureOptions`' fields. MetricLearnError, quoting the
    input, for a bad specification or option, an `initial` fit of other components, or more components than
    participants.
    """
    settings = MixtureOptions(restarts, max_iter, tolerance, spread, seed, lapse)
    data = dataset if isinstance(dataset, MixtureData) else MixtureData.of(dataset)
    specs = parse_components(components, data.dof, family, options)
    if len(specs) > len(data.participant_ids):
        raise MetricLearnError(
            f"components={components!r}: {len(specs)} components for {len(data.participant_ids)} participants "
            "with answers; expected at most one component per participant"
        )
    groups = free_groups(specs)
    starts = pooled_starts(data, groups, {f: specs[rows[0]].metric_options() for f, rows in groups.items()})
    generator = torch.Generator().manual_seed(settings.seed)
    runs = [
        ExpectationMaximization(
            data, specs, restart_parameters(starts, groups, r, generator, settings.spread), lapse=settings.lapse
        )
        for r in range(settings.restarts)
    ]
    if initial is not None:
        runs.append(warm_run(data, specs, starts, initial, settings.lapse))
    run_together(runs, settings.max_iter, settings.tolerance)
    scores = [run.trace[-1] for run in runs]
    best = runs[scores.index(max(scores))]
    return _result(best, canonical_order(specs, best.log_weights.exp()), scores)
