"""`fit_mixture`: a direct SciPy maximisation of the marginal likelihood, EM's monotone trace, canonical labels,
K = 1 as the free-scale single model, the configuration errors, and two constructed groups recovered."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import torch
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study
from scipy.optimize import minimize

from metriclearn import MetricLearnError
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.learning import MixtureData, fit_batched, fit_mixture
from metriclearn.model.likelihood import answer_log_likelihood

from checks import gen


def _marginal(theta: torch.Tensor, data: MixtureData) -> torch.Tensor:
    """The marginal LL of [full, euclidean] in a parameterisation of its own: M_1 = L L^T (L lower triangular, any
    real entries: PSD), M_2 = exp(s) I / sqrt(2), pi_1 = sigmoid(a)."""
    lower = torch.zeros(2, 2, dtype=torch.float64).index_put(
        (torch.tensor([0, 1, 1]), torch.tensor([0, 0, 1])), theta[:3]
    )
    matrices = torch.stack([lower @ lower.T, euclidean_metric(1.0, 2) * torch.exp(theta[3])])
    log_weights = torch.stack([torch.nn.functional.logsigmoid(theta[4]), torch.nn.functional.logsigmoid(-theta[4])])
    per = answer_log_likelihood(data.counts[:, None], matrices, data.start, data.choices)
    return torch.logsumexp(per + log_weights, dim=-1).sum()


def test_the_em_optimum_is_the_maximum_of_the_marginal_likelihood_found_by_scipy():
    data = mixture_study([(PLANTED_2D, 8), (euclidean_metric(1.5, 2), 8)], questions=10, m=3, seed=1, answers=2)
    fit = fit_mixture(data, ["full", "euclidean"], seed=0, restarts=1, tolerance=1e-13)

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        theta = torch.tensor(x, dtype=torch.float64, requires_grad=True)
        value = -_marginal(theta, data)
        [gradient] = torch.autograd.grad(value, theta)
        return value.item(), gradient.numpy()

    best = min(
        (
            minimize(objective, x0, jac=True, method="BFGS", options={"gtol": 1e-10})
            for x0 in ([1, 0, 1, 0, 0], [1.5, 0.5, 0.7, 0.4, 0.3])
        ),
        key=lambda result: result.fun,
    )
    assert abs(fit.log_likelihood - (-best.fun)) <= 1e-6 * abs(best.fun)
    lower = np.array([[best.x[0], 0.0], [best.x[1], best.x[2]]])
    assert np.abs(fit.components[0].matrix.numpy() - lower @ lower.T).max() <= 1e-3
    assert abs(fit.components[1].beta - math.exp(best.x[3])) <= 1e-3
    assert abs(fit.weights[0].item() - 1 / (1 + math.exp(-best.x[4]))) <= 1e-3


def test_em_never_lowers_the_likelihood_and_records_its_trace():
    data = mixture_study([(PLANTED_2D, 6), (euclidean_metric(0.3, 2), 6)], questions=10, m=3, seed=2, answers=3)
    fit = fit_mixture(data, ["euclidean", "full"], seed=3, restarts=1, tolerance=1e-12)
    assert [c.family for c in fit.components] == ["euclidean", "full"]  # the specification's order
    steps = np.diff(fit.trace)
    assert len(fit.trace) == fit.iterations + 1 and fit.trace[-1] == fit.log_likelihood
    assert (steps >= -1e-12 * abs(fit.log_likelihood)).all() and steps.max() > 0
    assert fit.restart_log_likelihoods == (fit.log_likelihood,)


def test_permuted_participants_give_the_same_fit_with_labels_in_canonical_order():
    data = mixture_study([(PLANTED_2D, 5), (euclidean_metric(0.3, 2), 7)], questions=10, m=3, seed=4, answers=3)
    permutation = torch.randperm(len(data.participant_ids), generator=gen(5))
    shuffled = MixtureData(
        data.start,
        data.choices,
        data.counts[permutation],
        data.multiplicity[permutation],
        tuple(data.participant_ids[i] for i in permutation.tolist()),
        data.continuous,
    )
    fit, again = (fit_mixture(d, components=2, family="diagonal", seed=7, restarts=2) for d in (data, shuffled))
    assert abs(fit.log_likelihood - again.log_likelihood) <= 1e-10 * abs(fit.log_likelihood)
    torch.testing.assert_close(again.weights, fit.weights, rtol=0, atol=1e-8)
    torch.testing.assert_close(again.responsibilities, fit.responsibilities[permutation], rtol=0, atol=1e-8)
    for a, b in zip(again.components, fit.components):
        torch.testing.assert_close(a.matrix, b.matrix, rtol=0, atol=1e-8)
    # components of one specification by decreasing weight; the groups (5 and 7) found
    assert fit.weights[0] > fit.weights[1]
    assert sorted((fit.responsibilities > 0.5).sum(0).tolist()) == [5, 7]


@pytest.mark.parametrize("family", ["full", "euclidean"])
def test_one_component_is_the_free_scale_single_model(family):
    dataset = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
    batch = dataset.batch()
    single = fit_batched(
        family,
        3,
        batch["start"],
        batch["choices"],
        batch["probs"][None],
        continuous=[True, False, False],
        normalization="free",
    )
    fit = fit_mixture(dataset, components=1, family=family, restarts=1)
    torch.testing.assert_close(fit.components[0].matrix, single.matrices[0], rtol=0, atol=1e-9)
    expected = answer_log_likelihood(
        batch["counts"], single.matrices[0], batch["start"], batch["choices"], [True, False, False]
    )
    assert abs(fit.log_likelihood - expected.item()) <= 1e-9 * abs(expected.item())
    assert fit.weights.tolist() == [1.0] and fit.converged
    assert fit.parameters == {"full": 6, "euclidean": 1}[family]
    assert abs(fit.bic - (-2 * fit.log_likelihood + fit.parameters * math.log(23))) <= 1e-9


BAD = [
    (0, r"components=0; expected K >= 1"),
    ([], r"components=\[\] has no component"),
    (5, r"components=5: 5 components for 4 participants"),
    (["full", "fulll"], r"components\[1\]: unknown component family 'fulll'; expected one of"),
    (
        [{"family": "euclidean", "beta": 0.0}, "full", {"family": "euclidean", "beta": 0}],
        r"components\[0\] and components\[2\] are the same pinned component",
    ),
    ([{"family": "euclidean", "beta": -1.0}], r"components\[0\]: beta=-1.0; expected a finite number >= 0"),
    ([{"family": "euclidean", "beta": float("nan")}], r"components\[0\]: beta=nan; expected a finite number >= 0"),
    ([{"family": "full", "beta": 1.0}], r"components\[0\] = .*'beta' pins a Euclidean component"),
    (
        [{"family": "diagonal", "matrix": [[1.0, 0.5], [0.5, 1.0]]}],
        r"components\[0\]: Diagonal.from_matrix expects a diagonal",
    ),
]


@pytest.mark.parametrize(("components", "message"), BAD, ids=[message[:30] for _, message in BAD])
def test_bad_configurations_give_one_clear_error(components, message):
    data = mixture_study([(PLANTED_2D, 4)], questions=3, m=3, seed=6)
    with pytest.raises(MetricLearnError, match=message):
        fit_mixture(data, components)


def test_two_constructed_groups_are_recovered():
    planted = torch.tensor([[3.0, -1.0, 1.5], [-1.0, 0.6, -0.4], [1.5, -0.4, 1.2]], dtype=torch.float64)
    data = mixture_study([(planted, 15), (euclidean_metric(3.0, 3), 15)], questions=18, m=4, seed=8)
    fit = fit_mixture(data, ["full", {"family": "euclidean"}], seed=0, restarts=1)
    truth = torch.arange(30) >= 15
    assert ((fit.responsibilities[:, 1] > 0.5) == truth).double().mean() >= 0.9
    assert abs(fit.weights[1].item() - 0.5) <= 0.15
    record = fit.record()
    assert [c["label"] for c in record["components"]] == ["full", "euclidean"] and record["converged"]


def test_pinned_components_and_the_written_record_and_participants_table(tmp_path):
    data = mixture_study([(PLANTED_2D, 4), (euclidean_metric(0.0, 2), 4)], questions=6, m=3, seed=9, answers=2)
    fit = fit_mixture(data, [{"family": "euclidean", "beta": 0.0}, {"family": "full", "matrix": PLANTED_2D.tolist()}])
    random, planted = fit.components
    assert random.pinned and random.beta == 0.0 and random.matrix.abs().max() == 0
    torch.testing.assert_close(random.unit_matrix, euclidean_metric(1.0, 2), rtol=0, atol=1e-15)
    torch.testing.assert_close(planted.matrix, PLANTED_2D, rtol=0, atol=0)
    torch.testing.assert_close(planted.correlations[0, 1], torch.tensor(1.2 / 3**0.5, dtype=torch.float64))
    assert fit.parameters == 1 and fit.converged  # only the weight is free
    record = json.loads(json.dumps(fit.record()))
    assert record["components"][0]["label"] == "euclidean (pinned, beta=0)" and record["bic"] == fit.bic
    fit.write_participants(tmp_path / "participants.csv")
    with (tmp_path / "participants.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["participant_id", "posterior_1_euclidean", "posterior_2_full"]
    assert [row[0] for row in rows[1:]] == list(data.participant_ids)
    written = torch.tensor([[float(x) for x in row[1:]] for row in rows[1:]], dtype=torch.float64)
    assert written.equal(fit.responsibilities)
