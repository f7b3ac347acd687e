"""`fit_batched`: B problems at once are B problems alone, per-problem questions, nothing to fit, bad shapes.

That metriclearn-train's Lightning fit reaches the same optima is tests/test_solver_agreement.py's.
"""

from __future__ import annotations

import pytest
import torch

from metriclearn import MetricLearnError, robots
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.metrics import Euclidean
from metriclearn.model.objective import per_question_kl

from checks import gen


def test_problems_fitted_together_are_the_problems_fitted_alone():
    data = load_dataset("datasets/planar3_sim")
    batch = PreferenceDataset(data, "closeness", "contraction").batch()
    noise = torch.rand(4, *batch["probs"].shape, generator=gen(3), dtype=torch.float64)
    probs = batch["probs"] + 0.3 * noise
    probs = probs / probs.sum(-1, keepdim=True)
    weights = (torch.rand(4, len(probs[0]), generator=gen(4), dtype=torch.float64) > 0.3).double()
    together = fit_batched("full", 3, batch["start"], batch["choices"], probs, weights, continuous=[True, False, False])
    for b in range(4):
        keep = weights[b] > 0
        alone = fit_batched(
            "full",
            3,
            batch["start"][keep],
            batch["choices"][keep],
            probs[b : b + 1, keep],
            continuous=[True, False, False],
        )
        assert abs(together.kl[b].item() - alone.kl.item()) <= 1e-9 * alone.kl.item()
        assert (together.matrices[b] - alone.matrices[0]).abs().max().item() <= 1e-6
        # the reported KL is the objective's own, on the kept questions
        direct = per_question_kl(
            together.matrices[b],
            {k: batch[k][keep] for k in ("start", "choices")} | {"probs": probs[b, keep]},
            [True, False, False],
        ).sum()
        assert abs(direct.item() - together.kl[b].item()) <= 1e-12 * direct.item()


def test_per_problem_questions_and_the_fair_euclidean():
    data = load_dataset("datasets/jaco7_sim")
    robot = robots.load("jaco7")
    batches = [PreferenceDataset(data, c, "contraction").batch() for c in ("naturalness", "predictability")]
    stacked = {k: torch.stack([b[k] for b in batches]) for k in ("start", "choices", "probs")}
    fair = fit_batched(
        "euclidean",
        7,
        stacked["start"],
        stacked["choices"],
        stacked["probs"],
        continuous=robot.continuous.tolist(),
        normalization="free",
    )
    paper = torch.stack([per_question_kl(Euclidean(7, robot.continuous), b).sum() for b in batches])
    assert bool(fair.converged.all()) and fair.parameters.shape == (2, 1)
    assert bool((fair.kl <= paper + 1e-12).all())  # I/sqrt(d) is one of the fair Euclidean's metrics
    # its optimum: the derivative of the KL in the scale vanishes (central difference around it)
    for b, batch in enumerate(batches):
        eye = fair.matrices[b]
        h = 1e-5
        up, down = (per_question_kl(eye * (1 + s), batch, robot.continuous).sum() for s in (h, -h))
        assert abs((up - down).item() / (2 * h)) <= 1e-6


def test_nothing_to_fit_and_bad_shapes():
    batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "expansion").batch()
    fixed = fit_batched(
        "euclidean", 3, batch["start"], batch["choices"], batch["probs"][None], continuous=[True, False, False]
    )
    assert fixed.parameters.shape == (1, 0) and bool(fixed.converged.all())
    assert abs(fixed.kl.item() - per_question_kl(Euclidean(3, [True, False, False]), batch).sum().item()) <= 1e-12
    with pytest.raises(MetricLearnError, match=r"probs must be \(B, n, m\)"):
        fit_batched("full", 3, batch["start"], batch["choices"], batch["probs"])
    with pytest.raises(MetricLearnError, match=r"expected start \(n, 3\)"):
        fit_batched("full", 3, batch["start"][:, :2], batch["choices"], batch["probs"][None])
    with pytest.raises(MetricLearnError, match=r"weights must be \(B, n\)"):
        fit_batched("full", 3, batch["start"], batch["choices"], batch["probs"][None], weights=torch.ones(2, 18))


def test_a_fit_started_from_given_parameters_ends_no_higher_and_at_the_same_optimum():
    batch = PreferenceDataset(load_dataset("datasets/planar3_sim"), "closeness", "contraction").batch()
    args = ("full", 3, batch["start"], batch["choices"], batch["probs"][None].expand(2, -1, -1))
    options = {"continuous": [True, False, False], "normalization": "free"}
    cold = fit_batched(*args, **options)
    start = cold.parameters + 0.5 * torch.randn(cold.parameters.shape, generator=gen(8), dtype=torch.float64)
    at_start = fit_batched(*args, **options, initial=start, max_iter=0)
    warm = fit_batched(*args, **options, initial=start)
    assert (warm.loss <= at_start.loss).all() and warm.converged.all()
    assert (warm.matrices - cold.matrices).abs().max().item() <= 1e-6
    again = fit_batched(*args, **options, initial=cold.parameters)
    assert (again.loss <= cold.loss).all() and (again.iterations <= 2).all()
