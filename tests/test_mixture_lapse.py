"""A mixture's lapses: a lapse of 0 is the model without one, the M-step's lapse is SciPy's 1-D maximum, EM with
lapses never lowers the likelihood (scored as `answer_log_likelihood` scores it), and bad values give one error."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study
from scipy.optimize import minimize_scalar

from metriclearn import MetricLearnError
from metriclearn.learning import fit_mixture
from metriclearn.learning.mixture import parse_components
from metriclearn.learning.mixture.expectation_maximization import ExpectationMaximization, free_groups
from metriclearn.learning.mixture.lapse import LAPSE_MAX, maximize_lapse
from metriclearn.learning.mixture.mixture_fit import pooled_starts, restart_parameters
from metriclearn.model.choice_model import choice_log_probabilities, lapsed_log_probabilities
from metriclearn.model.likelihood import answer_log_likelihood

from checks import gen


def _study(lapse: float):
    return mixture_study(
        [(PLANTED_2D, 6), (euclidean_metric(2.0, 2), 6)], questions=10, m=3, seed=4, answers=3, lapse=lapse
    )


def _ems(data, specs=("full", "euclidean")) -> tuple[ExpectationMaximization, ExpectationMaximization]:
    """EM without and with lapses from the same start (restart 0 of `fit_mixture`)."""
    components = parse_components(list(specs), dof=2)
    groups = free_groups(components)
    parameters = restart_parameters(pooled_starts(data, groups), groups, 0, gen(0), 1.0)
    return tuple(ExpectationMaximization(data, components, parameters, lapse=lapse) for lapse in (False, True))


def test_a_lapse_of_zero_is_the_model_without_one():
    data = _study(0.1)
    matrices = torch.stack([PLANTED_2D, euclidean_metric(2.0, 2)])
    without = answer_log_likelihood(data.counts[:, None], matrices, data.start, data.choices)
    zero = answer_log_likelihood(data.counts[:, None], matrices, data.start, data.choices, lapse=torch.zeros(2))
    assert torch.allclose(zero, without, rtol=1e-12, atol=0)
    off, on = _ems(data)
    assert torch.allclose(on.component_log_likelihoods(), off.component_log_likelihoods(), rtol=1e-12, atol=0)
    for em in (off, on):  # the lapses start at 0: the first E-step and M-step fit the same metrics
        em.expectation()
        em.maximization()
    assert torch.allclose(on.matrices, off.matrices, rtol=1e-12, atol=1e-12)
    assert torch.allclose(on.log_weights, off.log_weights, rtol=1e-12, atol=0)
    assert (off.lapses == 0).all() and (on.lapses > 0).all()  # then the lapses are estimated


def test_the_m_steps_lapse_is_scipys_one_dimensional_maximum():
    data = _study(0.2)
    em = _ems(data)[1]
    em.expectation()
    em.maximization()
    pooled = torch.einsum("pk,pnm->knm", em.responsibilities, data.counts)
    log_sigma = choice_log_probabilities(em.matrices[:, None], data.start, data.choices)
    for k in range(2):

        def minus(eps: float, k: int = k) -> float:
            sigma = (1 - eps) * log_sigma[k].exp() + eps / 3
            return -float((pooled[k] * sigma.log()).sum())

        best = minimize_scalar(minus, bounds=(0.0, LAPSE_MAX), method="bounded", options={"xatol": 1e-12})
        assert 0 < best.x < LAPSE_MAX
        assert em.lapses[k].item() == pytest.approx(best.x, abs=1e-7)
    # the bounds: no rise from 0 gives exactly 0, a rise at the bound exactly the bound
    sigma = torch.tensor([[[0.5, 0.3, 0.2]]], dtype=torch.float64)
    sharp, flat = torch.tensor([[[5.0, 0.0, 0.0]]]), torch.tensor([[[1.0, 3.0, 3.0]]])
    assert maximize_lapse(torch.cat([sharp, flat]).double(), sigma.log().expand(2, -1, -1)).tolist() == [0.0, 0.5]


def test_em_with_lapses_never_lowers_the_likelihood_and_scores_it_as_the_likelihood_does():
    data = mixture_study(
        [(PLANTED_2D, 5), (euclidean_metric(2.0, 2), 5)], questions=8, m=3, seed=5, answers=3, lapse=0.15
    )
    fit = fit_mixture(data, ["full", "euclidean"], seed=1, restarts=1, max_iter=12, lapse=True)
    steps = np.diff(fit.trace)
    assert fit.lapse and (steps >= -1e-12 * abs(fit.log_likelihood)).all() and steps.max() > 0
    lapses = torch.tensor([c.lapse for c in fit.components], dtype=torch.float64)
    assert ((lapses >= 0) & (lapses <= LAPSE_MAX)).all() and lapses.max() > 0
    matrices = torch.stack([c.matrix for c in fit.components])
    per = answer_log_likelihood(data.counts[:, None], matrices, data.start, data.choices, lapse=lapses)
    assert torch.logsumexp(per + fit.weights.log(), -1).sum().item() == pytest.approx(fit.log_likelihood, rel=1e-10)
    assert fit.parameters == 3 + 1 + 2 + 1  # M_1's entries, beta_2, two lapses, one weight
    assert fit.bic == pytest.approx(-2 * fit.log_likelihood + fit.parameters * math.log(10), rel=1e-12)
    assert [c["lapse"] for c in fit.record()["components"]] == lapses.tolist() and fit.record()["lapse"] is True


def test_a_component_that_answers_at_random_has_no_lapse():
    em = _ems(_study(0.1), ("full", {"family": "euclidean", "beta": 0.0}))[1]
    em.expectation()
    em.maximization()
    assert em.lapses[0] > 0 and em.lapses[1] == 0.0


@pytest.mark.parametrize("value", ["yes", 0.05, None, 1])
def test_a_lapse_option_that_is_not_a_bool_gives_one_clear_error(value):
    with pytest.raises(MetricLearnError, match=r"^lapse=.*; expected true or false"):
        fit_mixture(_study(0.0), ["full", "euclidean"], restarts=1, lapse=value)


@pytest.mark.parametrize("lapse", [-0.1, 1.5, float("nan")])
def test_a_lapse_outside_zero_to_one_gives_one_clear_error(lapse):
    log_sigma = torch.tensor([0.5, 0.5], dtype=torch.float64).log()
    with pytest.raises(MetricLearnError, match=r"^lapse=.*expected probabilities of a random answer in \[0, 1\]"):
        lapsed_log_probabilities(log_sigma, lapse)
