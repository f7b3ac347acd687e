"""Participant bootstrap of a mixture: resampled participants refitted from the full fit, labels matched to it.

A replicate draws as many participants as the data have, with replacement
(`resample_participants`, seeded by (seed, replicate)), and refits the mixture to them, each
drawn participant counted as often as drawn (`MixtureData.multiplicity`). Every replicate's EM
starts from the fit to the data as collected (its EM state, `MixtureFit.state`: its components' parameters,
weights and lapses; a warm start, one run, no restarts), so it climbs to the nearby optimum of the resampled likelihood.

A mixture's labels are arbitrary up to a permutation of components of the same specification,
so each replicate's components are matched to the full fit's (`match_labels`): of the
permutations that keep every position's specification, the one of least
sum_k ||M_k - M'_k||_F^2 + (pi_k - pi'_k)^2 (all K! are tried; K is small; with a conditional component
the M at every question's start, ||.||_F^2 averaged over the questions). The replicate's
quantities (`mixture_quantities`) are then those of the matched components:

- ``c<k>.weight``: component k's weight (K > 1);
- ``c<k>.beta``: its decisiveness ||M_k||_F (free components);
- ``c<k>.lapse``: its lapse (a fit with lapses, `MixtureFit.lapse`: each replicate's EM estimates them
  too, starting from the full fit's; not for a component that answers at random);
- ``c<k>.M[a,b]``, ``c<k>.cost[a]``, ``c<k>.corr[a,b]``: the entries, costs and correlations of
  its unit matrix M_k / beta_k (free components of a family with more than one entry, as
  `matrix_quantities` names them).

A conditional component (M(q_s)) reports, as the fit does (`metriclearn.learning.mixture.mixture_result`), beta
the scale its M(q_s) share and the entries, costs and correlations of its mean M over the questions' starts.

>>> import torch
>>> from metriclearn.learning.mixture import parse_components
>>> specs = parse_components(["full", "full"], dof=2)
>>> reference = torch.stack([torch.eye(2), 2 * torch.eye(2)]).double()
>>> match_labels(specs, reference, torch.tensor([0.6, 0.4]), reference.flip(0), torch.tensor([0.4, 0.6]))
[1, 0]
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import pandas as pd
import torch

from metriclearn.evaluation.bootstrap import resample_participants
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.learning.mixture import Component, MixtureData, MixtureFit
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization

__all__ = ["MixtureBootstrap", "match_labels", "mixture_quantities"]


def match_labels(
    specs: Sequence[Component],
    reference: torch.Tensor,
    reference_weights: torch.Tensor,
    matrices: torch.Tensor,
    weights: torch.Tensor,
) -> list[int]:
    """order[k]: the replicate's component matched to the reference's component k (module doc). matrices (K, d, d)
    (or (K, n, d, d), M at each question's start), weights (K,) for both; the first of equally good permutations
    (in itertools order)."""
    k = len(specs)
    distance = ((reference[:, None] - matrices[None]) ** 2).sum((-2, -1))
    distance = distance.mean(-1) if distance.ndim == 3 else distance
    distance = distance + (reference_weights.double()[:, None] - weights.double()[None]) ** 2
    best, best_cost = list(range(k)), float("inf")
    for order in itertools.permutations(range(k)):
        if any(specs[position] != specs[source] for position, source in enumerate(order)):
            continue
        cost = float(sum(distance[position, source] for position, source in enumerate(order)))
        if cost < best_cost:
            best, best_cost = list(order), cost
    return best


def mixture_quantities(
    specs: Sequence[Component],
    matrices: torch.Tensor,
    weights: torch.Tensor,
    joint_names: Sequence[str],
    lapses: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The named quantities (module doc) of B mixtures: matrices (B, K, d, d) (or (B, K, n, d, d), M at each
    question's start), weights (B, K), lapses (B, K; None: a fit without lapses) -> name -> (B,)."""
    values: dict[str, torch.Tensor] = {}
    per_question = matrices.ndim == 5
    for k, spec in enumerate(specs):
        prefix = f"c{k + 1}."
        if len(specs) > 1:
            values[f"{prefix}weight"] = weights[:, k]
        if lapses is not None and not spec.random:
            values[f"{prefix}lapse"] = lapses[:, k]
        if not spec.free:
            continue
        norms = torch.linalg.matrix_norm(matrices[:, k])
        values[f"{prefix}beta"] = norms.mean(-1) if per_question else norms
        if spec.family != "euclidean":
            mean = matrices[:, k].mean(-3) if per_question else matrices[:, k]
            entries = matrix_quantities(mean, joint_names, spec.family == "diagonal")
            values.update({prefix + name: value for name, value in entries.items()})
    return values


class MixtureBootstrap:
    """The bootstrap of the mixture `fit` (specification `specs`, fitted to `data`): `rows(replicates, seed)` refits
    resampled participants from it (EM at most `max_iter` iterations, `tolerance` as `fit_mixture`'s)."""

    def __init__(
        self,
        data: MixtureData,
        specs: Sequence[Component],
        fit: MixtureFit,
        joint_names: Sequence[str],
        max_iter: int = 500,
        tolerance: float = 1e-9,
    ):
        self.data, self.specs, self.fit, self.joint_names = data, tuple(specs), fit, list(joint_names)
        self.max_iter, self.tolerance = max_iter, tolerance
        self.reference = fit.matrices
        self.lapses = fit.state.lapses

    def estimates(self) -> dict[str, float]:
        """Every quantity of the fit to the data as collected."""
        lapses = self.lapses[None] if self.fit.lapse else None
        values = mixture_quantities(self.specs, self.reference[None], self.fit.weights[None], self.joint_names, lapses)
        return {name: float(value[0]) for name, value in values.items()}

    def replicate(self, multiplicity: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, float, bool, torch.Tensor]:
        """The refit to participants drawn `multiplicity` (P,) times, labels matched: (matrices (K, d, d) or
        (K, n, d, d), weights (K,),
        its log-likelihood, converged, lapses (K,), zeros for a fit without lapses)."""
        data, keep = self.data, (multiplicity > 0).nonzero().flatten().tolist()
        drawn = MixtureData(
            data.start,
            data.choices,
            data.counts[keep],
            multiplicity[keep],
            tuple(data.participant_ids[p] for p in keep),
            data.continuous,
        )
        state = self.fit.state
        parameters = {family: theta.clone() for family, theta in state.parameters.items()}
        em = ExpectationMaximization(
            drawn, self.specs, parameters, state.log_weights, lapse=self.fit.lapse, lapses=self.lapses
        )
        em.run(self.max_iter, self.tolerance)
        weights = em.log_weights.exp()
        order = match_labels(self.specs, self.reference, self.fit.weights, em.matrices, weights)
        return em.matrices[order], weights[order], em.trace[-1], em.converged, em.lapses[order]

    def rows(self, replicates: Sequence[int], seed: int) -> pd.DataFrame:
        """One row per replicate: replicate, participants (``p07*2``: drawn twice), converged, log_likelihood, the
        quantities."""
        draws = resample_participants(len(self.data.participant_ids), replicates, seed)
        fitted = [self.replicate(row) for row in draws]
        values = mixture_quantities(
            self.specs,
            torch.stack([f[0] for f in fitted]),
            torch.stack([f[1] for f in fitted]),
            self.joint_names,
            torch.stack([f[4] for f in fitted]) if self.fit.lapse else None,
        )
        ids = self.data.participant_ids
        rows = pd.DataFrame({name: value.numpy() for name, value in values.items()})
        rows.insert(0, "log_likelihood", [f[2] for f in fitted])
        rows.insert(0, "converged", [f[3] for f in fitted])
        rows.insert(
            0,
            "participants",
            [";".join(f"{p}*{int(w)}" if w > 1 else p for p, w in zip(ids, row.tolist()) if w > 0) for row in draws],
        )
        rows.insert(0, "replicate", list(replicates))
        return rows
