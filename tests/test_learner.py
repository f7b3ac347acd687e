"""MetricLearner under Lightning: the solver's iterations, convergence, MAP prior, the Euclidean baseline, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from learner_fits import fit_learner
from lightning.pytorch.loggers import Logger
from scipy.special import logsumexp
from torch.utils.data import DataLoader

import metriclearn
from metriclearn.errors import MetricLearnError
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.learning.checkpoint import add_checksum, load_metric
from metriclearn.learning.fit_checks import MAX_CONDITION_NUMBER, WARN_CONDITION_NUMBER
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.iterate_scalars import CALLBACK_SCALARS
from metriclearn.learning.lightning.learner import MetricLearner
from metriclearn.model.metrics import Full, MetricOptionError
from metriclearn.model.objective import per_question_kl

from simulated_datasets import single_thread

CONTINUOUS = [True, False, False]  # planar3: the shoulder is continuous


def _max_abs_grad(learner: MetricLearner, batch) -> float:
    grads = torch.autograd.grad(learner.loss(batch), [p for p in learner.metric.parameters() if p.requires_grad])
    return max(g.abs().max().item() for g in grads)


@pytest.fixture(scope="module")
def datamodule(planar3_dataset):
    return PreferenceDataModule(planar3_dataset, "naturalness", "contraction")


@pytest.fixture(scope="module")
def batch(datamodule):
    return datamodule.train_dataset.batch()


def test_public_names():
    assert metriclearn.MetricLearner is MetricLearner and metriclearn.load_metric is load_metric


@pytest.mark.parametrize("family", ["diagonal", "full"])
def test_the_fit_converges_to_a_stationary_point_below_euclidean(family, datamodule, batch):
    learner = MetricLearner(metric=family, dof=3, continuous=CONTINUOUS)
    trainer = fit_learner(learner, datamodule)
    assert learner.converged
    # one solver iteration per Lightning step, and it stopped before the Trainer's last epoch
    assert learner.iterations == trainer.current_epoch < 50
    assert _max_abs_grad(learner, batch) < 1e-4
    values = learner.evaluate(batch)
    assert values["kl"] < values["kl_euclidean"]
    assert values["kl"] == pytest.approx(per_question_kl(learner.metric, batch).sum().item(), rel=1e-14)
    assert values["kl_mean"] == pytest.approx(values["kl"] / batch["probs"].shape[0], rel=1e-14)
    euclidean = torch.eye(3, dtype=torch.float64) / 3**0.5
    assert values["kl_euclidean"] == pytest.approx(
        per_question_kl(euclidean, batch, continuous=CONTINUOUS).sum().item(), rel=1e-14
    )
    assert abs(torch.linalg.matrix_norm(learner.metric.matrix()).item() - 1.0) < 1e-14
    # callbacks see the few monitored scalars of the point reached (the logger gets them all)
    logged = trainer.callback_metrics
    assert set(logged) == set(CALLBACK_SCALARS)
    assert logged["train/kl"].item() == pytest.approx(values["kl"], rel=1e-6)  # Lightning keeps them in float32
    assert logged["train/kl_euclidean"].item() == pytest.approx(values["kl_euclidean"], rel=1e-6)


class _Recorded(Logger):
    """Every `log_metrics` call's step and scalars, in order."""

    def __init__(self):
        super().__init__()
        self.calls: list[tuple[int, dict[str, float]]] = []

    @property
    def name(self) -> str:
        return "recorded"

    @property
    def version(self) -> int:
        return 0

    def log_hyperparams(self, params, *args, **kwargs) -> None:
        pass

    def log_metrics(self, metrics, step=None) -> None:
        self.calls.append((step, dict(metrics)))


def _euclidean_kl(batch, continuous) -> np.ndarray:
    """The per-question KL (n,) of the answer frequencies from the choice model of M = I / sqrt(d), in NumPy."""
    start, choices, probs = (batch[key].numpy() for key in ("start", "choices", "probs"))
    diff = start[:, None, :] - choices  # (n, m, d)
    diff[..., continuous] = np.angle(np.exp(1j * diff[..., continuous]))  # wrapped to (-pi, pi]
    log_p = -(diff**2).sum(-1) / np.sqrt(start.shape[-1])
    log_p -= logsumexp(log_p, axis=-1, keepdims=True)
    terms = np.where(probs > 0, probs * (np.log(np.where(probs > 0, probs, 1.0)) - log_p), 0.0)
    return terms.sum(-1)


def test_every_logged_iterate_carries_the_fixed_euclidean_baseline(datamodule, batch):
    logger = _Recorded()
    cell = {"criterion": "naturalness", "task": "contraction"}  # the data module's, as hparams must agree
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS, **cell)
    fit_learner(learner, datamodule, logger=logger, log_every_n_steps=1)
    train = [(step, values) for step, values in logger.calls if "train/kl_euclidean" in values]
    assert [step for step, _ in train] == list(range(learner.iterations + 1)) and learner.iterations > 2
    expected = _euclidean_kl(batch, CONTINUOUS)
    for _, values in train:
        assert values["train/kl_euclidean"] == pytest.approx(expected.sum(), rel=1e-12)
        assert values["train/kl_euclidean_mean"] == pytest.approx(expected.mean(), rel=1e-12)
    assert train[0][1]["train/kl"] == pytest.approx(expected.sum(), rel=1e-12)  # the fit starts Euclidean
    assert train[-1][1]["train/kl"] < expected.sum()


@pytest.mark.parametrize("family", ["diagonal", "full"])
def test_the_fit_takes_fit_batcheds_iterations_bit_for_bit(family, datamodule, batch):
    learner = MetricLearner(metric=family, dof=3, continuous=CONTINUOUS)
    fit_learner(learner, datamodule)
    with single_thread():
        fit = fit_batched(family, 3, batch["start"], batch["choices"], batch["probs"][None], continuous=CONTINUOUS)
    parameters = torch.cat([p.detach().reshape(-1) for p in learner.metric.parameters() if p.requires_grad])
    assert torch.equal(parameters, fit.parameters[0]) and learner.iterations == fit.iterations.item()
    assert learner.gradient_norm == fit.gradient_norm.item() and learner.converged == fit.converged.item()


def test_exhausted_budget_warns_and_reports_not_converged(datamodule):
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    with pytest.warns(
        RuntimeWarning,
        match=r"did not stop within 2 iteration\(s\) \(trainer.max_epochs=2, one iteration per epoch\)",
    ):
        fit_learner(learner, datamodule, max_epochs=2)
    assert not learner.converged and learner.iterations == 2


def test_a_second_fit_starts_where_the_first_ended(datamodule, batch):
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    fit_learner(learner, datamodule)
    first, iterations = learner.evaluate(batch)["kl"], learner.iterations
    fit_learner(learner, datamodule)  # from the optimum: at most one step, too small to count
    assert learner.converged and learner.iterations <= 1 < iterations
    assert learner.evaluate(batch)["kl"] == pytest.approx(first, rel=1e-13)


def test_a_second_training_batch_is_an_error(batch):
    with pytest.raises(MetricLearnError, match=r"the training loader gave a second batch \(batch_idx 1\)"):
        fit_learner(
            MetricLearner(metric="diagonal", dof=3, continuous=CONTINUOUS), DataLoader([batch, batch], batch_size=None)
        )


def test_frobenius_euclidean_has_nothing_to_fit(datamodule, batch):
    learner = MetricLearner(metric="euclidean", dof=3, continuous=CONTINUOUS)
    fit_learner(learner, datamodule)
    values = learner.evaluate(batch)
    assert learner.converged and learner.iterations == 0 and values["kl"] == values["kl_euclidean"]


def test_free_euclidean_learns_only_a_scale(datamodule, batch):
    learner = MetricLearner(metric="euclidean", dof=3, continuous=CONTINUOUS, normalization="free")
    fit_learner(learner, datamodule)
    m = learner.metric.matrix().detach()
    assert torch.equal(m, torch.diag(m.diagonal())) and torch.allclose(m.diagonal(), m[0, 0].expand(3), rtol=0, atol=0)
    values = learner.evaluate(batch)
    assert learner.converged and values["kl"] < values["kl_euclidean"]


def test_lkj_prior_is_a_map_term_that_shrinks_correlations(datamodule, batch):
    ml = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    fit_learner(ml, datamodule)
    map_ = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS, metric_options={"lkj_eta": 500.0})
    fit_learner(map_, datamodule)
    assert map_.loss(batch).item() == pytest.approx(
        per_question_kl(map_.metric, batch).sum().item() - map_.metric.log_prior().item(), rel=1e-14
    )

    def strongest(learner):
        r = learner.metric.correlations().detach()
        return (r - torch.eye(3, dtype=torch.float64)).abs().max().item()

    assert strongest(map_) < 0.5 * strongest(ml)
    assert map_.evaluate(batch)["kl"] > ml.evaluate(batch)["kl"]  # the prior costs fit


def test_bad_arguments_are_errors():
    with pytest.raises(MetricLearnError, match="unknown metric family 'cholesky'"):
        MetricLearner(metric="cholesky")
    expected = r"; expected a str, int, float, bool or None \(null in YAML\), or a list of them$"
    with pytest.raises(
        MetricOptionError, match=r"^metric_options\['lkj_eta'\]=\{'nested': 1\.0\} is a dict" + expected
    ):
        MetricLearner(metric_options={"lkj_eta": {"nested": 1.0}})
    with pytest.raises(MetricOptionError, match=r"^metric_options\['joints'\]=\[\[0\]\] is a list of list" + expected):
        MetricLearner(metric="conditional", metric_options={"joints": [[0]]})
    with pytest.raises(
        MetricOptionError, match=r"^metric_options\['joints'\]=\[0, \{1\}\] is a list of set"
    ) as refusal:
        MetricLearner(metric="conditional", metric_options={"strength": 1.0, "joints": (0, {1})})
    assert refusal.value.option == "joints"
    with pytest.raises(MetricLearnError, match=r"^tolerance_grad=-1; expected a finite number >= 0$"):
        MetricLearner(tolerance_grad=-1)
    with pytest.raises(MetricLearnError, match=r"^tolerance_change=nan; expected a finite number >= 0$"):
        MetricLearner(tolerance_change=float("nan"))
    with pytest.raises(MetricLearnError, match=r"^gradient_tolerance=0.0; expected a finite number > 0$"):
        MetricLearner(gradient_tolerance=0.0)


def test_checkpoint_round_trip_gives_the_same_metric(datamodule, tmp_path):
    learner = MetricLearner(
        metric="full",
        dof=3,
        continuous=CONTINUOUS,
        metric_options={"lkj_eta": 2.0},
        joint_names=["shoulder", "elbow", "wrist"],
        robot="planar3",
    )
    trainer = fit_learner(learner, datamodule)
    path = tmp_path / "metric.ckpt"
    trainer.save_checkpoint(path, weights_only=True)
    loaded = MetricLearner.load_from_checkpoint(path, weights_only=True)
    assert torch.equal(loaded.metric.matrix(), learner.metric.matrix())
    assert isinstance(loaded.metric, Full) and loaded.metric.lkj_eta == 2.0
    assert loaded.hparams.joint_names == ["shoulder", "elbow", "wrist"] and loaded.hparams.robot == "planar3"
    metric = load_metric(path)
    assert torch.equal(metric.matrix(), learner.metric.matrix().detach()) and not metric.matrix().requires_grad
    with pytest.raises(MetricLearnError, match="does not exist"):
        load_metric(tmp_path / "missing.ckpt")
    (tmp_path / "junk.ckpt").write_text("not a checkpoint")
    with pytest.raises(
        MetricLearnError,
        match=r"junk.ckpt' is damaged or not a metriclearn checkpoint \(not a torch file.*written by metriclearn-train",
    ):
        load_metric(tmp_path / "junk.ckpt")
    other = {"hyper_parameters": {"metric": "cholesky"}, "state_dict": {}}
    add_checksum(other)  # intact, but not a metric's checkpoint
    torch.save(other, tmp_path / "other.ckpt")
    with pytest.raises(
        MetricLearnError, match=r"other.ckpt' is damaged or not a metriclearn checkpoint \(KeyError: 'dof'\)"
    ):
        load_metric(tmp_path / "other.ckpt")


def test_a_checkpoint_with_the_earlier_optimiser_keys_still_loads(datamodule, tmp_path):
    """Checkpoints written when the learner had an L-BFGS/Adam optimiser carry its keys (optimizer, lr, max_iter,
    history_size) among the hyper-parameters: both loaders give their metric, the learner without those keys."""
    learner = MetricLearner(metric="diagonal", dof=3, continuous=CONTINUOUS)
    trainer = fit_learner(learner, datamodule)
    path = tmp_path / "metric.ckpt"
    trainer.save_checkpoint(path, weights_only=True)
    checkpoint = torch.load(path, weights_only=True)
    earlier = {"optimizer": "lbfgs", "lr": 1.0, "max_iter": 20, "history_size": 20, "tolerance_change": 1e-10}
    checkpoint["hyper_parameters"] = {**checkpoint["hyper_parameters"], **earlier}
    add_checksum(checkpoint)
    torch.save(checkpoint, path)
    loaded = MetricLearner.load_from_checkpoint(path, weights_only=True)
    assert torch.equal(loaded.metric.matrix(), learner.metric.matrix()) and loaded.hparams.tolerance_change == 1e-10
    assert not {"optimizer", "lr", "max_iter", "history_size"} & set(loaded.hparams)
    assert torch.equal(load_metric(path).matrix(), learner.metric.matrix().detach())


# ----------------------------------------------------------------- convergence at a stationary point, identifiability


def test_a_fit_that_stops_far_from_a_stationary_point_is_not_converged(datamodule, batch):
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    with torch.no_grad():
        learner.metric.raw_correlations.fill_(30.0)  # every correlation 1 (tanh(30) = 1 in float64): a plateau
    with pytest.warns(
        RuntimeWarning,
        match=r"the Levenberg-Marquardt fit stopped away from a stationary point: gradient norm \S+, projected "
        r"gradient in M \S+, above gradient_tolerance 0.01; the KL may be far above the optimum",
    ):
        fit_learner(learner, datamodule)
    # the saturated parameterisation: its gradient (nearly) vanishes, the KL's gradient in M does not
    grads = torch.autograd.grad(learner.loss(batch), [p for p in learner.metric.parameters() if p.requires_grad])
    assert learner.gradient_norm == pytest.approx(torch.cat([g.reshape(-1) for g in grads]).norm().item(), rel=1e-6)
    assert learner.gradient_norm < 1e-6 and learner.stationarity_residual > 1.0 and not learner.converged
    assert learner.hessian_condition_number is not None and not any("identify" in w for w in learner.fit_warnings)
    fitted = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    fit_learner(fitted, datamodule)
    assert fitted.converged and fitted.stationarity_residual < 1e-3 and fitted.fit_warnings == []
    assert learner.evaluate(batch)["kl"] > 1.5 * fitted.evaluate(batch)["kl"]  # far from the optimum indeed


def test_stationarity_residual_of_an_interior_point_is_the_kl_gradient_in_m(datamodule, batch):
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS, normalization="free")
    with pytest.warns(RuntimeWarning, match="did not stop"):
        fit_learner(learner, datamodule, max_epochs=3)
    matrix = learner.metric.matrix().detach().requires_grad_(True)
    [gradient] = torch.autograd.grad(per_question_kl(matrix, batch, CONTINUOUS).sum(), matrix)
    # M well inside the PSD cone: the projection does nothing, the residual is the whole gradient
    assert learner.stationarity_residual == pytest.approx(torch.linalg.matrix_norm(gradient).item(), rel=1e-9)
    assert learner.stationarity_residual > 1e-2


def _fisher_condition_number(matrix: torch.Tensor, batch, frobenius: bool) -> float:
    """Reference: the Hessian of the summed KL in M's 6 free entries, from the Fisher formula (free), or (Frobenius)
    on the 5 directions tangent to the sphere from second differences of the KL along them, in numpy."""
    import numpy as np

    m0 = matrix.detach().numpy()
    delta = (batch["start"][:, None, :] - batch["choices"]).numpy()
    delta[..., 0] = np.mod(delta[..., 0] + np.pi, 2 * np.pi) - np.pi  # the shoulder wraps
    basis = []
    for i in range(3):
        for j in range(i, 3):
            b = np.zeros((3, 3))
            b[i, j] = b[j, i] = 1.0 if i == j else 2**-0.5
            basis.append(b)
    basis = np.array(basis)
    if not frobenius:
        phi = np.einsum("nmi,aij,nmj->nma", delta, basis, delta)
        logits = -np.einsum("nmi,ij,nmj->nm", delta, m0, delta)
        sigma = np.exp(logits - logits.max(-1, keepdims=True))
        sigma /= sigma.sum(-1, keepdims=True)
        hessian = sum(p.T @ (np.diag(s) - np.outer(s, s)) @ p for p, s in zip(phi, sigma))
    else:
        coordinates = np.einsum("aij,ij->a", basis, m0)
        tangent = np.linalg.svd(np.eye(6) - np.outer(coordinates, coordinates) / (coordinates @ coordinates))[0][:, :5]
        directions = np.einsum("ak,aij->kij", tangent, basis)

        def second(w: np.ndarray, t: float = 1e-4) -> float:
            kl = [per_question_kl(torch.tensor(m0 + s * t * w), batch, CONTINUOUS).sum().item() for s in (1, 0, -1)]
            return (kl[0] - 2 * kl[1] + kl[2]) / t**2

        hessian = np.array([[(second(a + b) - second(a - b)) / 4 for b in directions] for a in directions])
    eigenvalues = np.linalg.eigvalsh((hessian + hessian.T) / 2)
    return eigenvalues[-1] / eigenvalues[0]


@pytest.mark.parametrize("normalization", ["free", "frobenius"])
def test_hessian_condition_number_matches_an_independent_reference(normalization, datamodule, batch):
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS, normalization=normalization)
    fit_learner(learner, datamodule)
    reference = _fisher_condition_number(learner.metric.matrix(), batch, frobenius=normalization == "frobenius")
    assert learner.hessian_condition_number == pytest.approx(reference, rel=1e-8 if normalization == "free" else 1e-4)
    assert learner.hessian_condition_number < WARN_CONDITION_NUMBER and learner.fit_warnings == []


def test_answers_that_cannot_identify_m_warn_with_the_condition_number(datamodule, batch):
    one = {key: value[:1] for key, value in batch.items()}  # one question: 3 frequencies for 5 directions of a full M
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    assert learner.hparams.normalization == "frobenius"
    with pytest.warns(
        RuntimeWarning,
        match=r"the data do not identify M: the Hessian of the KL .* condition number 4.5e\+15 "
        r"\(> 6.71e\+07\); 1 question\(s\) of 4 choices give at most 3",
    ):
        fit_learner(learner, DataLoader([one], batch_size=None))
    assert learner.hessian_condition_number == MAX_CONDITION_NUMBER and len(learner.fit_warnings) == 1

    unanimous = {**batch, "probs": torch.nn.functional.one_hot(batch["probs"].argmax(-1), 4).to(torch.float64)}
    learner = MetricLearner(metric="full", dof=3, continuous=CONTINUOUS)
    with pytest.warns(
        RuntimeWarning,
        match=r"every one of the 18 question\(s\) was answered unanimously.*"
        r"\(Hessian condition number \S+\)",
    ):
        fit_learner(learner, DataLoader([unanimous], batch_size=None))
    assert any("unanimously" in w for w in learner.fit_warnings)
