"""Held-out KL, the participant bootstrap, quantities and claims (`metriclearn.evaluation`)."""

from __future__ import annotations

import pytest
import scipy.special
import torch

from metriclearn import MetricLearnError
from metriclearn.cli.bootstrap_run import claims_of
from metriclearn.cli.cv_run import GAPS
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.evaluation import (
    Claim,
    EvaluationData,
    bootstrap_rows,
    cross_validate,
    fold_masks,
    matrix_quantities,
    paper_claims,
    parse_folds,
    resample_participants,
)
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.metrics import Full
from metriclearn.model.objective import per_question_kl

from checks import gen


@pytest.fixture(scope="module")
def planar3_contraction() -> EvaluationData:
    return EvaluationData.load("datasets/planar3_sim", "naturalness", "contraction", "full")


@pytest.mark.parametrize("n, folds", [(18, 2), (18, 6), (18, 18), (7, 3), (36, 5)])
def test_folds_never_share_a_question_and_cover_them_all(n, folds):
    masks = fold_masks(n, folds, seed=3)
    assert masks.shape == (folds, n)
    assert (masks.sum(0) == 1).all()  # every question held out exactly once
    sizes = masks.sum(1)
    assert int(sizes.max() - sizes.min()) <= 1  # near-equal folds
    assert parse_folds("loqo", n) == n


def test_a_folds_fit_never_sees_its_held_out_questions(planar3_contraction):
    data = planar3_contraction
    masks = fold_masks(18, 6, seed=0)
    counts = data.counts[None].clone()
    changed = counts.clone()
    changed[0, masks[2]] = changed[0, masks[2]].flip(-1) * 3 + 1  # other answers to fold 2's questions only
    first, second = (cross_validate(data.model, data.start, data.choices, c, masks) for c in (counts, changed))
    # fold 2's questions are scored by the fit without them: the same fit, so their KL changes only through their answers;
    # every other question is scored by a fit that saw fold 2's new answers
    same_fit = fit_batched(
        "full",
        3,
        data.start,
        data.choices,
        (changed / changed.sum(-1, keepdim=True)),
        (~masks[2]).double()[None],
        data.model.continuous,
    )
    expected = per_question_kl(
        same_fit.matrices[0],
        {
            "start": data.start[masks[2]],
            "choices": data.choices[masks[2]],
            "probs": (changed / changed.sum(-1, keepdim=True))[0, masks[2]],
        },
        data.model.continuous,
    )
    torch.testing.assert_close(second.heldout["learned"][0, masks[2]], expected, rtol=1e-7, atol=1e-9)
    assert not torch.allclose(first.heldout["learned"][0, ~masks[2]], second.heldout["learned"][0, ~masks[2]])


def test_baselines_on_the_same_questions(planar3_contraction):
    data = planar3_contraction
    references = {"truth": data.truth, "uniform": torch.full((18, 4), 0.25, dtype=torch.float64)}
    result = cross_validate(data.model, data.start, data.choices, data.counts[None], fold_masks(18, 6), references)
    batch = {"start": data.start, "choices": data.choices, "probs": data.counts / data.counts.sum(-1, keepdim=True)}
    euclidean = per_question_kl(torch.eye(3, dtype=torch.float64) / 3**0.5, batch, data.model.continuous)
    torch.testing.assert_close(result.heldout["euclidean"][0], euclidean, rtol=1e-12, atol=0.0)
    # a reference is scored as given, nothing fitted: KL(f || p) per question (SciPy's relative entropy)
    truth = torch.from_numpy(scipy.special.rel_entr(batch["probs"].numpy(), data.truth.numpy()).sum(-1))
    torch.testing.assert_close(result.heldout["truth"][0], truth, rtol=1e-12, atol=0.0)
    torch.testing.assert_close(result.train["truth"][0], truth, rtol=1e-12, atol=0.0)
    torch.testing.assert_close(result.heldout["uniform"][0], result.heldout["chance"][0], rtol=1e-12, atol=0)
    # chance: KL(f || 1/m) = sum f log f + log m
    f = batch["probs"]
    chance = torch.special.xlogy(f, f).sum(-1) + torch.log(torch.tensor(4.0, dtype=torch.float64))
    torch.testing.assert_close(result.heldout["chance"][0], chance, rtol=1e-12, atol=1e-15)
    # the learned fit on every question is the training fit the paper reports
    alone = fit_batched("full", 3, data.start, data.choices, batch["probs"][None], continuous=data.model.continuous)
    assert abs(result.train["learned"][0].sum().item() - alone.kl.item()) <= 1e-9 * alone.kl.item()


@pytest.mark.parametrize("dataset, family", [("planar3_sim", "full"), ("jaco7_sim", "diagonal")])
def test_the_fair_euclidean_is_never_worse_than_the_papers_on_its_training_data(dataset, family):
    for criterion in ("naturalness", "similarity", "closeness", "predictability"):
        for task in ("contraction", "expansion"):
            data = EvaluationData.load(f"datasets/{dataset}", criterion, task, family)
            result = cross_validate(
                data.model, data.start, data.choices, data.counts[None], fold_masks(len(data.question_ids), 3)
            )
            assert result.train["fair_euclidean"].sum() <= result.train["euclidean"].sum() + 1e-12, (criterion, task)
            assert bool(result.converged.all())


def test_the_bootstrap_resamples_participants_not_answer_rows(planar3_contraction):
    data = planar3_contraction
    weights = resample_participants(len(data.participant_ids), [0, 1, 2], seed=5)
    assert (weights == weights.round()).all() and (weights.sum(-1) == len(data.participant_ids)).all()
    assert (weights == 0).any(-1).all()  # with replacement: somebody is left out of each replicate ...
    assert (weights >= 2).any(-1).all()  # ... and somebody drawn twice
    counts = torch.einsum("bp,pnm->bnm", weights, data.participant_counts)
    # each drawn participant answers every question: every question has exactly P answers (answer rows resampled would not)
    assert (counts.sum(-1) == len(data.participant_ids)).all()
    full = load_dataset("datasets/planar3_sim")
    for b in range(3):
        drawn = [p for p, w in zip(data.participant_ids, weights[b].tolist()) for _ in range(int(w))]
        expected = PreferenceDataset(full, "naturalness", "contraction", participants=drawn).batch()["counts"]
        torch.testing.assert_close(counts[b], expected, rtol=0.0, atol=0.0)
    # replicate r's draw is its own: the same alone or among others
    torch.testing.assert_close(resample_participants(23, [2], seed=5)[0], weights[2], rtol=0.0, atol=0.0)
    assert not torch.equal(resample_participants(23, [2], seed=6)[0], weights[2])


def test_bootstrap_rows_are_the_fits_of_the_resampled_answers(planar3_contraction):
    data = planar3_contraction
    masks = fold_masks(18, 3)
    rows = bootstrap_rows(
        data.model,
        data.start,
        data.choices,
        data.participant_counts,
        data.participant_ids,
        data.joint_names,
        [4, 7],
        seed=1,
        masks=masks,
    )
    assert rows["replicate"].tolist() == [4, 7]
    weights = resample_participants(23, [4, 7], seed=1)
    counts = torch.einsum("bp,pnm->bnm", weights, data.participant_counts)
    fit = fit_batched(
        "full", 3, data.start, data.choices, counts / counts.sum(-1, keepdim=True), continuous=data.model.continuous
    )
    quantities = matrix_quantities(fit.matrices, data.joint_names)
    for name in ("cost[elbow]", "corr[shoulder,wrist]", "M[elbow,wrist]"):
        torch.testing.assert_close(torch.tensor(rows[name].to_numpy()), quantities[name], rtol=1e-6, atol=1e-7)
    assert (rows["kl_gap_heldout"] == rows["kl_heldout_euclidean"] - rows["kl_heldout_learned"]).all()
    assert rows["participants"][0].count(";") + 1 == int((weights[0] > 0).sum())


def test_quantities_are_the_metrics_costs_and_correlations():
    metric = Full(3, normalization="free")
    with torch.no_grad():
        metric.raw_costs.copy_(torch.randn(3, generator=gen(1), dtype=torch.float64))
        metric.raw_correlations.copy_(torch.randn(3, generator=gen(2), dtype=torch.float64))
        metric.log_scale.fill_(1.3)
        matrix = metric.matrix()
        values = matrix_quantities(matrix[None], ["a", "b", "c"])
        normalised = matrix / torch.linalg.matrix_norm(matrix)
        torch.testing.assert_close(torch.stack([values[f"cost[{j}]"][0] for j in "abc"]), normalised.diagonal())
        assert abs(values["corr[a,c]"][0].item() - metric.correlations()[0, 2].item()) <= 1e-12
        assert abs(values["M[b,c]"][0].item() - normalised[1, 2].item()) <= 1e-15
    # a diagonal family's structural zeros are not quantities
    assert list(matrix_quantities(torch.eye(2, dtype=torch.float64)[None], ["a", "b"], diagonal=True)) == [
        "M[a,a]",
        "M[b,b]",
        "cost[a]",
        "cost[b]",
    ]


def test_claims():
    values = {
        "cost[a]": torch.tensor([1.0, 3.0, 2.0]),
        "cost[b]": torch.tensor([2.0, 2.0, 2.0]),
        "corr[a,b]": torch.tensor([0.6, -0.2, 0.5]),
        "kl_gap_heldout": torch.tensor([1.0, -1.0, 0.0]),
    }
    assert Claim.parse("cost[b] is largest").holds(values).tolist() == [True, False, False]  # ties are not "largest"
    assert Claim.parse("cost[a] is smallest").holds(values).tolist() == [True, False, False]
    assert Claim.parse("corr[a,b] > 0.5").holds(values).tolist() == [True, False, False]
    assert Claim.parse("corr[a,b] >= 0.5").holds(values).tolist() == [True, False, True]
    assert Claim.parse("cost[a] <= cost[b]").holds(values).tolist() == [True, False, True]
    assert Claim.parse("kl_gap_heldout > 0").holds(values).tolist() == [True, False, False]
    with pytest.raises(MetricLearnError, match=r"claim 'elbow is expensive' is not understood; expected"):
        Claim.parse("elbow is expensive")
    with pytest.raises(
        MetricLearnError, match=r"claim 'cost\[elbw\] > 0' names unknown quantity 'cost\[elbw\]'; the quantities are"
    ):
        Claim.parse("cost[elbw] > 0").holds(values)
    with pytest.raises(MetricLearnError, match=r"'is largest' needs a quantity of a kind"):
        Claim.parse("kl_gap_heldout is largest").holds(values)


@pytest.mark.parametrize(
    "robot, dataset, family", [("planar3", "planar3_sim", "full"), ("jaco7", "jaco7_sim", "diagonal")]
)
def test_the_papers_claims_name_real_quantities(robot, dataset, family):
    for criterion in ("naturalness", "similarity", "closeness", "predictability"):
        for task in ("contraction", "expansion", None):
            data = EvaluationData.load(f"datasets/{dataset}", criterion, task, family)
            claims = claims_of(data, {"paper_claims": True, "claims": []})
            assert claims and [c.text for c in claims] == paper_claims(robot, task, criterion)
    assert set(GAPS) <= {
        q for c in claims_of(data, {"claims": ["kl_gap_heldout_fair > kl_gap_heldout"]}) for q in c.quantities()
    }


def test_the_interval_figure_has_a_panel_per_kind_and_refuses_other_tables():
    import pandas as pd

    from metriclearn.plots import interval_figure

    names = ["M[a,a]", "M[a,b]", "M[b,b]", "cost[a]", "cost[b]", "corr[a,b]", "kl_gap_heldout"]
    table = pd.DataFrame({"quantity": names, "estimate": 0.5, "lower": 0.4, "upper": 0.6})
    figure = interval_figure(table, "title")
    assert [len(axes.get_yticklabels()) for axes in figure.axes] == [1, 2, 1, 1]  # M[a,a] and M[b,b] are the costs
    with pytest.raises(
        MetricLearnError, match=r"needs the columns quantity, estimate, lower, upper; \['lower'\] missing"
    ):
        interval_figure(table.drop(columns="lower"))


def test_folds_of_one_question_say_that_two_are_needed():
    from metriclearn.evaluation.heldout import parse_folds

    with pytest.raises(MetricLearnError, match=r"needs at least 2 questions, and the selection has 1"):
        parse_folds(2, 1)
