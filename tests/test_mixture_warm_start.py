"""`fit_mixture(..., initial=...)`: a warm start from an earlier fit is one more run, which ends at that fit's
optimum when started there, and the kept run never has a lower likelihood than the seeded restarts alone (to the
rounding of the lockstep batch, in which a restart ends where it would alone up to the last bits)."""

from __future__ import annotations

import pytest
import torch
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study

from metriclearn import MetricLearnError
from metriclearn.learning import MixtureData, fit_mixture
from metriclearn.model.likelihood import answer_log_likelihood

COMPONENTS = ["full", "euclidean"]
ROUNDING = 1e-12  # relative: a restart run beside the warm one, against the same restart alone


def _at_least(value: float, reference: float) -> bool:
    return value >= reference - ROUNDING * abs(reference)


def _study(seed: int) -> MixtureData:
    return mixture_study([(PLANTED_2D, 4), (euclidean_metric(1.0, 2), 4)], questions=6, m=3, seed=seed)


def _marginal(fit, data: MixtureData) -> float:
    """The marginal log-likelihood of the data at the fit's matrices and weights, computed here."""
    per = answer_log_likelihood(data.counts[:, None], fit.matrices, data.start, data.choices)
    return float(torch.logsumexp(per + fit.weights.log(), dim=-1).sum())


def test_a_warm_start_at_a_fits_own_optimum_ends_there():
    data = _study(0)
    fit = fit_mixture(data, COMPONENTS, seed=0, restarts=1, tolerance=1e-12)
    again = fit_mixture(data, COMPONENTS, seed=0, restarts=1, tolerance=1e-12, initial=fit)
    cold, warm = again.restart_log_likelihoods
    assert abs(cold - fit.log_likelihood) <= ROUNDING * abs(cold)  # the seeded restart as it was, the warm run more
    assert _at_least(warm, fit.log_likelihood)
    assert again.log_likelihood == max(cold, warm)
    assert abs(_marginal(again, data) - again.log_likelihood) <= 1e-9 * abs(again.log_likelihood)
    assert torch.allclose(again.matrices, fit.matrices, rtol=1e-5, atol=1e-8)
    for family, theta in fit.state.parameters.items():
        assert theta.shape == again.state.parameters[family].shape


def test_the_warm_start_is_kept_where_it_is_better_and_never_lowers_the_cold_fit():
    data = _study(1)
    converged = fit_mixture(data, COMPONENTS, seed=0, restarts=1, tolerance=1e-12)
    # cold: the restart cut off after 2 EM iterations, short of the optimum; the warm run starts at the optimum
    cold = fit_mixture(data, COMPONENTS, seed=0, restarts=1, max_iter=2)
    warm = fit_mixture(data, COMPONENTS, seed=0, restarts=1, max_iter=2, initial=converged)
    assert cold.log_likelihood < converged.log_likelihood - 1e-6
    assert abs(warm.restart_log_likelihoods[0] - cold.log_likelihood) <= ROUNDING * abs(cold.log_likelihood)
    assert _at_least(warm.log_likelihood, converged.log_likelihood)
    assert abs(_marginal(warm, data) - warm.log_likelihood) <= 1e-9 * abs(warm.log_likelihood)
    # a warm start from another study's fit, far from this one's optimum: the restart still stands
    elsewhere = fit_mixture(_study(2), COMPONENTS, seed=0, restarts=1, max_iter=2)
    kept = fit_mixture(data, COMPONENTS, seed=0, restarts=1, max_iter=2, initial=elsewhere)
    assert _at_least(kept.log_likelihood, cold.log_likelihood)
    assert kept.log_likelihood == max(kept.restart_log_likelihoods)


def test_a_warm_start_from_a_fit_of_other_components_is_refused():
    data = _study(0)
    fit = fit_mixture(data, ["diagonal", "euclidean"], seed=0, restarts=1, max_iter=1)
    with pytest.raises(MetricLearnError, match=r"initial fit of components \['diagonal', 'euclidean'\]"):
        fit_mixture(data, COMPONENTS, seed=0, restarts=1, max_iter=1, initial=fit)
    with pytest.raises(MetricLearnError, match=r"lapse=False; expected a fit of .* lapse=True"):
        fit_mixture(data, ["diagonal", "euclidean"], restarts=1, max_iter=1, lapse=True, initial=fit)
