"""The learner finds the convex optimum: compared with cvxpy (PSD cone, exponential cone; Clarabel).

The objective sum_i [sum_j f_ij log f_ij + sum_j f_ij d_ij + logsumexp_j(-d_ij)], d_ij linear in
M, is convex over the PSD cone. The "free" model is that problem; the "frobenius" model
restricts it to the sphere ||M||_F = 1, which is not convex, but when the unconstrained optimum
lies outside the unit ball the optimum over the convex ball {||M||_F <= 1, M PSD} lies on the
sphere, so the two agree there (checked: the ball constraint is active).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import cvxpy as cp
import lightning as L
import numpy as np
import pytest

from metriclearn.data import load_dataset
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner

from simulated_datasets import single_thread

SHIPPED = Path(__file__).resolve().parents[1] / "datasets" / "planar3_sim"
CONTINUOUS = np.array([True, False, False])


@pytest.fixture(scope="module")
def dataset(planar3_dataset):
    """The shipped planar3_sim when present, else the simulated test dataset."""
    return SHIPPED if (SHIPPED / "metadata.yaml").is_file() else planar3_dataset


def _cvxpy_optimum(batch, family: str, ball: bool) -> tuple[float, np.ndarray]:
    diff = (batch["start"][:, None, :] - batch["choices"]).numpy()
    diff[..., CONTINUOUS] = np.angle(np.exp(1j * diff[..., CONTINUOUS]))  # wrap to (-pi, pi]
    f = batch["probs"].numpy()
    n, m, d = diff.shape
    if family == "full":
        matrix = cp.Variable((d, d), PSD=True)
        rows = np.einsum("nmi,nmj->nmij", diff, diff).reshape(n, m, d * d)
        dist = [rows[i] @ cp.vec(matrix, order="C") for i in range(n)]
    else:
        costs = cp.Variable(d, nonneg=True)
        matrix = cp.diag(costs)
        dist = [(diff[i] ** 2) @ costs for i in range(n)]
    entropy = float(np.sum(f[f > 0] * np.log(f[f > 0])))
    objective = entropy + sum(f[i] @ dist[i] + cp.log_sum_exp(-dist[i]) for i in range(n))
    problem = cp.Problem(cp.Minimize(objective), [cp.norm(matrix, "fro") <= 1] if ball else [])
    problem.solve(solver="CLARABEL")
    assert problem.status == cp.OPTIMAL, problem.status
    value = matrix.value if family == "full" else np.diag(costs.value)
    return problem.value, value


def _learned_optimum(dataset, criterion, task, family, normalization):
    datamodule = PreferenceDataModule(dataset, criterion, task)
    learner = MetricLearner(metric=family, dof=3, continuous=CONTINUOUS.tolist(), normalization=normalization)
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=1000,  # the shipped trainer's: one solver iteration per epoch
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
        deterministic=True,
    )
    with warnings.catch_warnings(), single_thread():
        warnings.filterwarnings("ignore", message=".*LeafSpec.*")
        trainer.fit(learner, datamodule=datamodule)
    assert learner.converged
    batch = datamodule.train_dataset.batch()
    return batch, learner.loss(batch).item(), learner.metric.matrix().detach().numpy()


def _cases(dataset_criteria):
    return [(dataset_criteria[0], "contraction"), (dataset_criteria[-1], "expansion")]


@pytest.mark.parametrize("case", [0, 1])
@pytest.mark.parametrize("family", ["full", "diagonal"])
def test_free_model_reaches_the_convex_optimum(dataset, case, family):
    criterion, task = _cases(load_dataset(dataset).criteria)[case]
    batch, learned, matrix = _learned_optimum(dataset, criterion, task, family, "free")
    optimum, reference = _cvxpy_optimum(batch, family, ball=False)
    assert np.linalg.norm(reference) < 1e3  # a finite optimum (the answers are not separable)
    assert learned == pytest.approx(optimum, rel=1e-5)
    np.testing.assert_allclose(matrix, reference, atol=1e-3 * np.linalg.norm(reference))


@pytest.mark.parametrize("case", [0, 1])
def test_frobenius_model_reaches_the_optimum_on_the_active_ball(planar3_dataset, case):
    """On the simulated test data (beta = 4): the free optimum lies outside the unit ball. (The
    shipped data use beta = 1 and lapses, so their free optimum lies inside it and the sphere
    problem is a different, non-convex one.)"""
    criterion, task = _cases(["naturalness", "closeness"])[case]
    batch, learned, matrix = _learned_optimum(planar3_dataset, criterion, task, "full", "frobenius")
    optimum, reference = _cvxpy_optimum(batch, "full", ball=True)
    assert np.linalg.norm(reference) == pytest.approx(1.0, abs=1e-6), "the ball constraint must be active to compare"
    assert learned == pytest.approx(optimum, rel=1e-5)
    np.testing.assert_allclose(matrix, reference, atol=1e-4)
