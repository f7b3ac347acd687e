"""The conditional metric M(q_s): its constant limit, its objective's derivatives, recovery of a planted M(q_s),
the errors, and training and checkpoints through MetricLearner and load_metric."""

from __future__ import annotations

import pytest
import torch
from learner_fits import fit_learner

from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.recovery_scores import alignment
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.checkpoint import load_metric
from metriclearn.learning.conditional_fit import SELECTION_CHANGE, fit_conditional, question_folds, selection_rule
from metriclearn.learning.conditional_objective import ConditionalObjective
from metriclearn.learning.levenberg_marquardt import ConvergenceRule
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.model.metrics import Conditional, Full, build_metric
from metriclearn.model.objective import per_question_kl

from checks import assert_close, gen

CONTINUOUS = [True, False, False]  # planar3: the shoulder is continuous


def _questions(n: int, m: int = 4, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = gen(seed)
    start = (2 * torch.rand(n, 3, generator=g, dtype=torch.float64) - 1) * torch.pi
    choices = start[:, None] + 0.7 * torch.randn(n, m, 3, generator=g, dtype=torch.float64)
    return start, choices


def _randomise(metric: torch.nn.Module, seed: int, scale: float = 0.8) -> None:
    g = gen(seed)
    with torch.no_grad():
        for p in metric.parameters():
            p.copy_(scale * torch.randn(p.shape, generator=g, dtype=torch.float64))


@pytest.mark.parametrize("normalization", ["frobenius", "free"])
@pytest.mark.parametrize("off", [{"basis": "none"}, {"frequencies": 0}, {"basis": "mlp", "frequencies": 0}])
def test_a_conditional_without_its_basis_is_the_constant_full_metric(normalization, off):
    full = Full(3, CONTINUOUS, normalization, lkj_eta=2.0)
    _randomise(full, 1)
    conditional = Conditional(3, CONTINUOUS, normalization, lkj_eta=2.0, **off)
    assert conditional.size == 0
    conditional.load_state_dict(full.state_dict(), strict=False)
    start, choices = _questions(5)
    assert_close(conditional.matrix(start), full.matrix().expand(5, 3, 3), atol=1e-12)
    assert_close(conditional.log_prior(), full.log_prior(), atol=1e-12)
    assert_close(conditional.sq_dist(start, choices[:, 0], start), full.sq_dist(start, choices[:, 0]), atol=1e-12)


@pytest.mark.parametrize("normalization", ["frobenius", "free"])
def test_the_fit_without_a_basis_is_the_constant_full_fit(normalization):
    start, choices = _questions(12)
    probs = torch.softmax(torch.randn(12, 4, generator=gen(3), dtype=torch.float64), -1)
    full = fit_batched("full", 3, start, choices, probs[None], continuous=CONTINUOUS, normalization=normalization)
    fit = fit_conditional(
        3, start, choices, probs, continuous=CONTINUOUS, normalization=normalization, basis="none", warm_start=False
    )
    assert fit.converged and bool(full.converged[0])
    assert abs(fit.kl - float(full.kl[0])) < 1e-9
    assert_close(fit.metric.matrix(start), full.matrices[0].expand(12, 3, 3), atol=1e-9)


@pytest.mark.parametrize(
    ("options", "normalization", "per_problem"),
    [
        ({"joints": [0, 2], "frequencies": 2, "strength": 0.5, "lkj_eta": 2.0}, "free", False),
        ({"basis": "mlp", "hidden": 3, "joints": [1]}, "frobenius", True),
    ],
)
def test_the_objectives_derivatives_are_autograds(options, normalization, per_problem):
    start, choices = _questions(10, seed=4)
    probs = torch.softmax(torch.randn(2, 10, 4, generator=gen(5), dtype=torch.float64), -1)
    weights = torch.rand(2, 10, generator=gen(6), dtype=torch.float64)
    weights[:, ::4] = 0.0  # questions no problem counts: left out of the Hessian pass, kept in `terms`
    weights[0, 1] = 0.0  # one that only one problem leaves out
    if per_problem:
        start, choices = torch.stack([start, start.flip(0)]), torch.stack([choices, choices.flip(0)])
    objective = ConditionalObjective(3, start, choices, probs, weights, CONTINUOUS, normalization, options)
    theta = objective.initial() + 0.4 * torch.randn(2, objective.size, generator=gen(7), dtype=torch.float64)
    loss, gradient, hessian = objective.derivatives(theta, torch.arange(2))
    for b in range(2):
        rows = torch.tensor([b])

        def f(t, rows=rows):
            return objective.terms(t[None], rows)[0].sum()

        assert_close(loss[b], f(theta[b]), atol=1e-12)
        assert_close(gradient[b], torch.func.grad(f)(theta[b]), atol=1e-10)
        assert_close(hessian[b], torch.autograd.functional.hessian(f, theta[b]), atol=1e-10)


def _planted() -> Conditional:
    """A planar3 metric whose shoulder-elbow correlation and elbow cost follow the shoulder angle."""
    metric = Conditional(3, CONTINUOUS, "free", joints=[0])
    with torch.no_grad():
        metric.raw_costs.copy_(torch.tensor([0.3, -0.2, 0.0]))
        metric.raw_correlations.copy_(torch.tensor([0.2, 0.4, -0.3]))
        metric.log_scale.fill_(1.0)
        metric.coefficients[1] = torch.tensor([0.8, 0.0])  # elbow's raw cost ~ 0.8 sin q_0
        metric.coefficients[3] = torch.tensor([0.0, 1.2])  # shoulder-elbow partial correlation ~ 1.2 cos q_0
    return metric.requires_grad_(False)


def test_the_fit_recovers_a_planted_start_dependence_at_held_out_starts():
    planted = _planted()
    start, choices = _questions(200, seed=8)
    probs = choice_probabilities(planted.matrix(start), start, choices, CONTINUOUS)  # exact frequencies
    fit = fit_conditional(3, start, choices, probs, continuous=CONTINUOUS, normalization="free", joints=[0],
                          strength=1e-3)  # fmt: skip
    held_out = _questions(50, seed=9)[0]
    truth, fitted = planted.matrix(held_out), fit.metric.matrix(held_out)
    agreement = torch.stack([alignment(t, f[None])[0] for t, f in zip(truth, fitted)])
    assert fit.converged and float(agreement.min()) >= 0.95
    # and no constant metric gets there: the planted correlations change sign with the shoulder
    constant = fit_batched("full", 3, start, choices, probs[None], continuous=CONTINUOUS, normalization="free")
    assert fit.kl < 0.1 * float(constant.kl[0])


def test_bad_input_is_one_clear_error():
    metric = Conditional(3, CONTINUOUS)
    with pytest.raises(MetricLearnError, match=r"depends on the start: pass q_start of shape \(\.\.\., 3\)"):
        metric.matrix()
    with pytest.raises(MetricLearnError, match=r"q_start of shape \(4, 2\) .*expected starts of shape \(\.\.\., 3\)"):
        metric.matrix(torch.zeros(4, 2, dtype=torch.float64))
    with pytest.raises(MetricLearnError, match=r"q_start of shape \(2,\) .*\(\.\.\., 3\)"):
        Full(3).matrix(torch.zeros(2, dtype=torch.float64))
    with pytest.raises(MetricLearnError, match=r"basis='wavelet'; expected one of \['fourier', 'mlp'"):
        build_metric("conditional", 3, basis="wavelet")
    with pytest.raises(MetricLearnError, match=r"strength must be a finite number >= 0, got -1.0"):
        build_metric("conditional", 3, strength=-1.0)
    with pytest.raises(MetricLearnError, match=r"frequencies must be an int >= 0, got -1"):
        build_metric("conditional", 3, frequencies=-1)
    with pytest.raises(MetricLearnError, match=r"joints=\[3\]; expected None .* in \[0, 2\]"):
        build_metric("conditional", 3, joints=[3])
    start, choices = _questions(4)
    with pytest.raises(MetricLearnError, match=r"probs must be \(n, m\) answer frequencies, got shape \(1, 4, 4\)"):
        fit_conditional(3, start, choices, torch.full((1, 4, 4), 0.25, dtype=torch.float64))


def test_training_and_the_checkpoint_give_fit_conditionals_metric(planar3_dataset, tmp_path):
    datamodule = PreferenceDataModule(planar3_dataset, "naturalness", "contraction")
    options = {"joints": [0], "strength": 10.0, "frequencies": 1}
    learner = MetricLearner(metric="conditional", dof=3, continuous=CONTINUOUS, metric_options=options)
    trainer = fit_learner(learner, datamodule, max_epochs=200)
    batch = datamodule.train_dataset.batch()
    # the learner starts at the Euclidean metric; fit_conditional from there takes the same solver's steps
    fit = fit_conditional(3, batch["start"], batch["choices"], batch["probs"], continuous=CONTINUOUS,
                          warm_start=False, **options)  # fmt: skip
    kl = per_question_kl(learner.metric, batch).sum().item()
    assert learner.converged and fit.converged and abs(kl - fit.kl) < 1e-9
    assert learner.stationarity_residual is None and learner.hessian_condition_number is None
    path = tmp_path / "metric.ckpt"
    trainer.save_checkpoint(path, weights_only=True)
    metric = load_metric(path)
    assert isinstance(metric, Conditional) and metric.joints == [0] and metric.strength == 10.0
    assert torch.equal(metric.matrix(batch["start"]), learner.metric.matrix(batch["start"]).detach())
    assert not metric.matrix(batch["start"]).requires_grad


def test_auto_strength_chooses_by_held_out_kl_and_refits_at_it():
    planted = _planted()
    start, choices = _questions(80, seed=10)
    probs = choice_probabilities(planted.matrix(start), start, choices, CONTINUOUS)
    fit = fit_conditional(3, start, choices, probs, continuous=CONTINUOUS, normalization="free", joints=[0],
                          strength="auto", strengths=[1000.0, 0.01], folds=2)  # fmt: skip
    selection = fit.selection
    assert selection.strengths == (1000.0, 0.01) and selection.heldout.shape == (2, 2)
    # the planted metric changes with the start: the weak prior predicts the held-out questions better
    assert bool((selection.heldout[1] < selection.heldout[0]).all()) and selection.best == 0.01
    assert fit.strength == 0.01 and fit.metric.strength == 0.01 and fit.converged
    # the fold fits stop under the selection rule; the final fit starts from their mean at the chosen strength and
    # meets the full rule: the fit at that strength from the constant full fit, to the rule's precision
    assert selection.parameters.shape == (2, fit.metric.coefficients.numel() + 3 + 3 + 1)
    direct = fit_conditional(3, start, choices, probs, continuous=CONTINUOUS, normalization="free", joints=[0],
                             strength=0.01)  # fmt: skip
    assert abs(fit.loss - direct.loss) < 1e-9 and fit.gradient_norm < 1e-6
    assert selection_rule(ConvergenceRule()).tolerance_change == SELECTION_CHANGE > ConvergenceRule().tolerance_change
    train, test = question_folds(80, 2, 0)
    assert torch.equal(train + test, torch.ones(2, 80, dtype=torch.float64)) and torch.equal(test.sum(0), train.sum(0))
    with pytest.raises(MetricLearnError, match=r"folds=1; expected an int from 2 to the 80 questions"):
        question_folds(80, 1, 0)


def test_from_matrix_is_that_metric_at_every_start_and_extreme_parameters_stay_spd():
    m = torch.tensor([[2.0, 0.5, 0.0], [0.5, 1.0, 0.3], [0.0, 0.3, 1.0]], dtype=torch.float64)
    start = _questions(6)[0]
    metric = Conditional.from_matrix(m, CONTINUOUS, "free", joints=[0], frequencies=2)
    assert_close(metric.matrix(start), m.expand(6, 3, 3), atol=1e-12)
    for scale in (50.0, 1e8):
        extreme = Conditional(3, CONTINUOUS, "free", basis="mlp", hidden=4)
        _randomise(extreme, 11, scale)
        matrices = extreme.matrix(start).detach()
        assert bool(torch.isfinite(matrices).all()) and bool((torch.linalg.eigvalsh(matrices) > 0).all())
