"""`MixtureFit`: a fitted mixture of metrics, its JSON record and its participants table.

Each component reports M (d, d) with its scale, beta = ||M||_F (the decisiveness the paper's
normalisation fixes at 1), its lapse (the share of its answers at random; 0 in a mixture without lapses), the unit-norm matrix M / beta, the joint costs (M's diagonal) and the
correlations, as a single model's metrics.json does (`Metric.costs`, `Metric.correlations`). A
pinned beta = 0 component (answers at random) has M = 0 and its family's unit matrix.
Its `state` is the kept run's EM state in canonical order, which `fit_mixture(..., initial=fit)` starts one more
run from. `record()` is JSON-ready; `write_participants(path)` writes participants.csv: participant_id,
then the posterior probability of each component (columns ``posterior_<k>_<family>``, k from 1).

A conditional component (M(q_s)) reports as M the mean of its M(q_s) over the questions' starts (as
cv.json's ``matrix`` of a conditional model), its unit matrix, costs and correlations those of that mean, beta the
scale ||M(q_s)||_F that every start shares, and keeps M at each question's start (`question_matrices`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from metriclearn.learning.mixture.components import Component
from metriclearn.model.metrics import METRICS, Metric, build_metric

__all__ = ["MixtureComponent", "MixtureFit", "MixtureState", "component_metric"]


def component_metric(
    component: Component, dof: int, continuous: tuple[bool, ...], names: tuple[str, ...], parameters: torch.Tensor
) -> Metric:
    """The component as a free-scale metric of its family: a free one at its fitted `parameters` (P,) named
    `names` (`BatchedFit.parameter_names`), a pinned one from its matrix (beta = 0: the family's unit matrix)."""
    if component.free:
        metric = build_metric(component.family, dof, continuous, "free", **component.metric_options())
        with torch.no_grad():
            sizes = [metric.get_parameter(name.removeprefix("metric.")).numel() for name in names]
            for name, value in zip(names, torch.split(parameters, sizes)):
                target = metric.get_parameter(name.removeprefix("metric."))
                target.copy_(value.view_as(target))
        return metric
    matrix = component.matrix()
    if float(matrix.norm()) == 0.0:
        return build_metric(component.family, dof, continuous, "free")
    return METRICS[component.family].from_matrix(matrix, continuous, "free")


@dataclass(frozen=True)
class MixtureComponent:
    """One fitted component: its spec `label`, `family`, `pinned`, `weight`, `matrix` M (d, d), `beta` = ||M||_F,
    `unit_matrix` (d, d), `costs` (d,), `correlations` (d, d), `lapse` (0 without one) and, for a conditional
    component, `question_matrices` (n, d, d), M at each question's start (`matrix` their mean; module doc), and
    `start_metric`, the fitted `Conditional` (free scale), whose `matrix(q_start)` gives M at any start."""

    label: str
    family: str
    pinned: bool
    weight: float
    matrix: torch.Tensor
    beta: float
    unit_matrix: torch.Tensor
    costs: torch.Tensor
    correlations: torch.Tensor
    lapse: float = 0.0
    question_matrices: torch.Tensor | None = None
    start_metric: Metric | None = None

    @classmethod
    def of(
        cls, component: Component, metric: Metric, matrix: torch.Tensor, weight: float, lapse: float = 0.0
    ) -> MixtureComponent:
        """The summary of `component`, fitted at `matrix` (d, d; (n, d, d) in a mixture with a conditional
        component, the M at each question's start) and `lapse`, `metric` its `component_metric`."""
        questions = matrix if component.conditional else None
        with torch.no_grad():
            if questions is not None:
                matrix = questions.mean(0)
                beta = float(torch.linalg.matrix_norm(questions).mean())
                correlations = matrix / torch.outer(matrix.diagonal(), matrix.diagonal()).sqrt()
            else:
                matrix = matrix[0] if matrix.ndim == 3 else matrix
                beta = float(matrix.norm())
                correlations = metric.correlations().detach().clone()
            norm = float(matrix.norm())  # beta, or for a conditional component its mean M's norm
            unit = matrix / norm if norm > 0 else metric.matrix() / metric.scale()
        return cls(
            component.label,
            component.family,
            not component.free,
            weight,
            matrix,
            beta,
            unit,
            matrix.diagonal(),
            correlations,
            lapse,
            questions,
            metric.requires_grad_(False) if questions is not None else None,
        )

    def record(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "family": self.family,
            "pinned": self.pinned,
            "weight": self.weight,
            "beta": self.beta,
            "lapse": self.lapse,
            "matrix": self.matrix.tolist(),
            "unit_matrix": self.unit_matrix.tolist(),
            "costs": self.costs.tolist(),
            "correlations": self.correlations.tolist(),
            **({} if self.question_matrices is None else {"question_matrices": self.question_matrices.tolist()}),
        }


@dataclass(frozen=True)
class MixtureState:
    """An EM state a fit can start from: each free family's raw `parameters` (B_f, P_f), its free components' in
    component order (as `fit_batched` orders them), the `log_weights` (K,) and the `lapses` (K,; zeros without)."""

    parameters: Mapping[str, torch.Tensor]
    log_weights: torch.Tensor
    lapses: torch.Tensor


@dataclass(frozen=True)
class MixtureFit:
    """A mixture fitted by EM (`fit_mixture`), components in canonical order.

    `components` (K,), `weights` (K,), `responsibilities` (P, K) (participant p's posterior class
    probabilities; rows in the order of `participant_ids`), `log_likelihood` (the marginal LL of the
    answers), `log_likelihood_per_answer` (nats), `answers` and `participants` (repeats counted),
    `parameters` (free parameters: the free components' matrix entries, the lapses and K - 1 weights), `bic` =
    -2 LL + parameters log(participants), `iterations`, `converged`, `trace` (the LL at every E-step
    of the kept run, never decreasing), `restart_log_likelihoods` (every restart's final LL, in order),
    `lapse` (whether the components have lapses, each counted as a parameter), `state` (the kept run's EM state,
    components in canonical order: what `fit_mixture(..., initial=...)` starts a run from).
    """

    components: tuple[MixtureComponent, ...]
    weights: torch.Tensor
    participant_ids: tuple[str, ...]
    responsibilities: torch.Tensor
    log_likelihood: float
    log_likelihood_per_answer: float
    answers: float
    participants: float
    parameters: int
    bic: float
    iterations: int
    converged: bool
    trace: tuple[float, ...]
    restart_log_likelihoods: tuple[float, ...]
    state: MixtureState
    lapse: bool = False

    @staticmethod
    def information_criterion(log_likelihood: float, parameters: int, participants: float) -> float:
        """BIC = -2 LL + parameters log(participants): the participants are the independent units."""
        return -2.0 * log_likelihood + parameters * math.log(participants)

    @property
    def matrices(self) -> torch.Tensor:
        """Every component's M: (K, d, d), or with a conditional component (K, n, d, d), M at each question's start
        (the constant components' repeated over the questions)."""
        questions = next((c.question_matrices for c in self.components if c.question_matrices is not None), None)
        if questions is None:
            return torch.stack([c.matrix for c in self.components])
        return torch.stack([c.matrix.expand_as(questions) if c.question_matrices is None else c.question_matrices
                            for c in self.components])  # fmt: skip

    @property
    def euclidean_positions(self) -> list[int]:
        """The Euclidean-minded components: family euclidean with beta > 0, free or pinned (a pinned beta = 0
        component answers at random and is not one of them)."""
        return [k for k, c in enumerate(self.components) if c.family == "euclidean" and c.beta > 0]

    def euclidean_classes(self) -> torch.Tensor:
        """(P,) bool: the participants whose posterior of the Euclidean-minded components is above 0.5."""
        return self.responsibilities[:, self.euclidean_positions].sum(-1) > 0.5

    @property
    def columns(self) -> list[str]:
        """participants.csv's posterior columns: ``posterior_<k>_<family>``, k = 1..K."""
        return [f"posterior_{k}_{c.family}" for k, c in enumerate(self.components, start=1)]

    def record(self) -> dict[str, Any]:
        """Everything but the responsibilities, JSON-ready (floats, lists, bools)."""
        return {
            "components": [component.record() for component in self.components],
            "weights": self.weights.tolist(),
            "log_likelihood": self.log_likelihood,
            "log_likelihood_per_answer": self.log_likelihood_per_answer,
            "answers": self.answers,
            "participants": self.participants,
            "parameters": self.parameters,
            "bic": self.bic,
            "iterations": self.iterations,
            "converged": self.converged,
            "trace": list(self.trace),
            "restart_log_likelihoods": list(self.restart_log_likelihoods),
            "lapse": self.lapse,
        }

    def write_participants(self, path: str | Path) -> None:
        """participants.csv: participant_id, then each component's posterior probability (full float precision)."""
        with Path(path).open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(["participant_id", *self.columns])
            for who, row in zip(self.participant_ids, self.responsibilities.tolist()):
                writer.writerow([who, *(repr(value) for value in row)])
