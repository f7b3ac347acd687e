"""A mixture with a conditional component (M(q_s)): its constant limit is the full component's mixture, and it
recovers a group judging by a start-dependent metric beside a Euclidean-minded one."""

from __future__ import annotations

import json

import pytest
import torch

from metriclearn.cli.evaluate import run as evaluate
from metriclearn.cli.train import run as train
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.mixture_bootstrap import MixtureBootstrap
from metriclearn.evaluation.participant_cv import FittedModel, marginal_log_likelihood
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.learning.mixture import MixtureData, fit_mixture, parse_components
from metriclearn.model.choice_model import choice_log_probabilities, choice_probabilities, kl_divergence
from metriclearn.model.metrics import Conditional

from checks import compose_config, gen
from simulated_datasets import single_thread

CONTINUOUS = (True, False, False)  # planar3: the shoulder is continuous


def test_a_conditional_component_without_its_basis_is_the_full_components_mixture():
    dataset = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
    with single_thread():
        full = fit_mixture(dataset, ["full", "euclidean"], seed=0, restarts=1)
        off = fit_mixture(dataset, ["conditional", "euclidean"], seed=0, restarts=1, options={"basis": "none"})
    assert abs(off.log_likelihood - full.log_likelihood) <= 1e-9 * abs(full.log_likelihood)
    assert torch.allclose(off.weights, full.weights, rtol=0, atol=1e-9)
    assert torch.allclose(off.components[0].matrix, full.components[0].matrix, rtol=0, atol=1e-7)
    assert off.parameters == full.parameters  # the basis off: the full metric's entries
    assert off.components[0].question_matrices.shape == (18, 3, 3)


def _questions(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = gen(seed)
    start = (2 * torch.rand(n, 3, generator=g, dtype=torch.float64) - 1) * torch.pi
    return start, start[:, None] + 0.7 * torch.randn(n, 4, 3, generator=g, dtype=torch.float64)


def _planted() -> Conditional:
    """A planar3 metric whose elbow cost and shoulder-elbow correlation follow the shoulder angle."""
    metric = Conditional(3, list(CONTINUOUS), "free", joints=[0])
    with torch.no_grad():
        metric.raw_costs.copy_(torch.tensor([0.3, -0.2, 0.0]))
        metric.raw_correlations.copy_(torch.tensor([0.2, 0.4, -0.3]))
        metric.log_scale.fill_(1.5)
        metric.coefficients[1] = torch.tensor([0.8, 0.0])
        metric.coefficients[3] = torch.tensor([0.0, 1.2])
    return metric.requires_grad_(False)


def test_a_start_dependent_group_beside_a_euclidean_one_is_recovered():
    planted = _planted()
    start, choices = _questions(60, seed=3)
    dependent = choice_probabilities(planted.matrix(start), start, choices, list(CONTINUOUS))
    euclidean = choice_probabilities(2.0 * torch.eye(3, dtype=torch.float64) / 3**0.5, start, choices, list(CONTINUOUS))
    groups = torch.tensor([True] * 6 + [False] * 6)  # True: answers by the planted M(q_s); exact-ish frequencies
    counts = 20.0 * torch.where(groups[:, None, None], dependent, euclidean)
    data = MixtureData(start, choices, counts, torch.ones(12, dtype=torch.float64), tuple(f"p{i}" for i in range(12)),
                       CONTINUOUS)  # fmt: skip
    with single_thread():
        fit = fit_mixture(data, ["conditional", "euclidean"], seed=0, restarts=1,
                          options={"joints": [0], "strength": 1e-3})  # fmt: skip
    assert torch.equal(fit.responsibilities[:, 0] > 0.5, groups)
    held_out = _questions(40, seed=4)[0]
    truth, fitted = planted.matrix(held_out), fit.components[0].start_metric.matrix(held_out)
    agreement = torch.stack([alignment(t, f[None])[0] for t, f in zip(truth, fitted)])
    assert float(agreement.min()) >= 0.95
    # the participant folds score a held-out participant by M at each question's start: here, the training LL
    fitted = FittedModel.of_mixture(fit)
    marginal = marginal_log_likelihood(counts, fitted.matrices, fitted.log_weights, start, choices, CONTINUOUS)
    assert fitted.matrices.shape == (2, 60, 3, 3)
    assert float(marginal.sum()) == pytest.approx(fit.log_likelihood, rel=1e-12)
    # the bootstrap's replicate of every participant once starts from the fit's parameters and stays there
    specs = parse_components(["conditional", "euclidean"], 3, options={"joints": [0], "strength": 1e-3})
    with single_thread():
        matrices, weights, log_likelihood, _, _ = MixtureBootstrap(data, specs, fit, "sew").replicate(
            torch.ones(12, dtype=torch.float64)
        )
    assert log_likelihood == pytest.approx(fit.log_likelihood, rel=1e-9)
    torch.testing.assert_close(matrices, fit.matrices, rtol=0, atol=1e-5)
    torch.testing.assert_close(weights, fit.weights, rtol=0, atol=1e-6)


def test_a_conditional_component_refuses_a_pin_and_a_strength_chosen_within_the_fit():
    with pytest.raises(MetricLearnError, match="cannot be pinned"):
        fit_mixture(MixtureData.of(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness",
                                                     "contraction")),
                    [{"family": "conditional", "beta": 1.0}])  # fmt: skip
    with pytest.raises(MetricLearnError, match="strength='auto'"):
        fit_mixture(PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction"),
                    ["conditional"], options={"strength": "auto"})  # fmt: skip


def test_metriclearn_train_fits_and_prints_a_mixture_with_a_conditional_component(tmp_path, capsys):
    overrides = ["metric=mixture", "metric.components=[conditional,euclidean]", "+metric.options.joints=[0]",
                 "+metric.options.strength=10.0", "metric.restarts=1", "logger=none"]  # fmt: skip
    with single_thread():
        record = train(compose_config("config", "trainer.enable_progress_bar=false", *overrides), tmp_path, overrides)
    assert record == json.loads((tmp_path / "metrics.json").read_text())
    conditional, euclidean = record["components"]
    questions = torch.tensor(conditional["question_matrices"], dtype=torch.float64)
    assert questions.shape == (18, 3, 3) and "question_matrices" not in euclidean
    assert torch.allclose(torch.tensor(conditional["matrix"], dtype=torch.float64), questions.mean(0), atol=1e-12)
    assert conditional["beta"] == pytest.approx(float(torch.linalg.matrix_norm(questions)[0]), rel=1e-9)
    # the mixture's predicted frequencies measure each question at its own start
    fit_matrices = torch.stack([questions, torch.tensor(euclidean["matrix"], dtype=torch.float64).expand(18, 3, 3)])
    cell = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
    batch = cell.batch()
    log_sigma = choice_log_probabilities(fit_matrices, batch["start"], batch["choices"], list(CONTINUOUS))
    mixed = torch.logsumexp(
        torch.tensor(record["weights"], dtype=torch.float64).log()[:, None, None] + log_sigma, dim=0
    )
    assert record["kl_learned"] == pytest.approx(float(kl_divergence(batch["probs"], mixed).sum()), rel=1e-9)
    assert record["options"] == {"joints": [0], "strength": 10.0}
    at_starts = conditional["matrices_at_starts"]  # M at planar3's reference starts of a metric reading the shoulder
    assert list(at_starts) == ["shoulder=0", "shoulder=1.571", "shoulder=3.142"]
    for matrix in at_starts.values():
        assert float(torch.linalg.matrix_norm(torch.tensor(matrix, dtype=torch.float64))) == pytest.approx(
            conditional["beta"], rel=1e-9
        )
    printed = capsys.readouterr().out
    assert "M / ||M||_F (M the mean of M(q_s) over the questions' starts)" in printed
    assert "component 1 M at shoulder=1.571 =" in printed


@pytest.mark.parametrize(
    ("command", "overrides", "message"),
    [
        (
            "evaluate",
            ["metric=mixture", "metric.components=[conditional,euclidean]", "evaluation=recovery"],
            r"^metric=mixture with metric.components=\['conditional', 'euclidean'\] and evaluation=recovery: a "
            "recovery plants one constant metric",
        ),
        (
            "evaluate",
            [
                "metric=conditional",
                "metric.options.strength=auto",
                "evaluation=cv",
                "evaluation.folds=participants",
                "evaluation.models=[paper,conditional+euclidean]",
            ],  # fmt: skip
            r"^evaluation.models=\['paper', 'conditional\+euclidean'\] \(evaluation.lapse=False\) with "
            r"metric.options.strength=auto: the mixtures \['conditional\+euclidean'\] need a numeric strength",
        ),
        (
            "config",
            ["metric=mixture", "metric.components=[conditional,euclidean]", "+metric.options.joints=[7]"],
            r"^metric\.options\.joints=\[7\]; expected None \(null in YAML: every joint\) or distinct joint indices in \[0, 2\]",
        ),
    ],
)
def test_what_a_conditional_mixture_cannot_do_is_one_clear_error(command, overrides, message, tmp_path):
    cfg = compose_config(command, "logger=none", *overrides)
    with pytest.raises(MetricLearnError, match=message):
        (evaluate if command == "evaluate" else train)(cfg, tmp_path / "run", overrides)
    assert not (tmp_path / "run" / "metrics.json").exists()
