"""The mixture's evaluation: leave-participants-out folds, the marginal held-out likelihood against a direct
computation, selection on two constructed groups, label matching in the bootstrap, and the config errors."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import pandas as pd
import pytest
import torch
from matplotlib.image import imread
from mixture_studies import PLANTED_2D, euclidean_metric, mixture_study

from metriclearn import MetricLearnError
from metriclearn.cli.evaluate import run
from metriclearn.evaluation.heldout import fold_masks
from metriclearn.evaluation.mixture_bootstrap import MixtureBootstrap, match_labels
from metriclearn.evaluation.participant_cv import Candidate, candidates, participant_cross_validate, subset
from metriclearn.learning.mixture import MixtureData, fit_mixture, parse_components
from metriclearn.model.choice_model import choice_probabilities
from metriclearn.plots import interval_figure

from checks import compose_config


@dataclass(frozen=True)
class _Recording(Candidate):
    """The free single model, recording whom every fit saw."""

    seen: list = field(default_factory=list)

    def fit(self, data: MixtureData, family: str, seed: int, restarts: int, lapse: bool = False, options=None):
        self.seen.append(set(data.participant_ids))
        return super().fit(data, family, seed, restarts, lapse, options)


def test_participant_folds_never_fit_a_held_out_participants_answers():
    data = mixture_study([(PLANTED_2D, 7), (euclidean_metric(2.0, 2), 6)], questions=5, m=3, seed=1)
    recording = _Recording("free")
    result = participant_cross_validate(data, [recording], "full", folds=4, seed=3, restarts=1)
    ids = data.participant_ids
    held = [{ids[p] for p in (result.fold == k).nonzero().flatten().tolist()} for k in range(4)]
    assert sorted(len(h) for h in held) == [3, 3, 3, 4] and set().union(*held) == set(ids)
    assert len(recording.seen) == 5 and recording.seen[-1] == set(ids)  # the folds' fits, then the fit on everyone
    for fold, seen in zip(held, recording.seen):
        assert seen == set(ids) - fold
    assert result.fold.tolist() == fold_masks(len(ids), 4, 3).double().argmax(0).tolist()


def _direct_marginal(
    counts: torch.Tensor, matrices: torch.Tensor, weights: torch.Tensor, data: MixtureData, lapses=None
) -> float:
    """log sum_k pi_k prod_ij sigma_kij^c_ij, by products of probabilities (no log-sum-exp); sigma with the lapses."""
    total = 0.0
    for k in range(len(weights)):
        lapse = 0.0 if lapses is None else float(lapses[k])
        sigma = choice_probabilities(matrices[k], data.start, data.choices, lapse=lapse)
        total += float(weights[k]) * math.prod(
            s**c for s, c in zip(sigma.flatten().tolist(), counts.flatten().tolist())
        )
    return math.log(total)


def test_the_held_out_marginal_likelihood_is_the_direct_one():
    data = mixture_study([(PLANTED_2D, 6), (euclidean_metric(2.0, 2), 6)], questions=4, m=3, seed=2)
    components = ({"family": "full", "matrix": PLANTED_2D.tolist()}, {"family": "euclidean", "beta": 2.0})
    spec = Candidate("pinned+euclidean", components)
    result = participant_cross_validate(data, [spec], "full", folds=3, seed=0, restarts=1)
    masks = fold_masks(12, 3, 0)
    for mask in masks:
        fit = fit_mixture(subset(data, ~mask), list(components), seed=0, restarts=1)
        matrices = torch.stack([c.matrix for c in fit.components])
        for p in mask.nonzero().flatten().tolist():
            direct = _direct_marginal(data.counts[p], matrices, fit.weights, data)
            assert result.heldout["pinned+euclidean"][p].item() == pytest.approx(direct, rel=1e-9)
    per_answer = sum(result.heldout["pinned+euclidean"].tolist()) / float(data.counts.sum())
    assert result.per_answer("pinned+euclidean") == pytest.approx(per_answer, rel=1e-12)


def test_held_out_participants_are_scored_with_the_fitted_lapses():
    data = mixture_study([(PLANTED_2D, 6), (euclidean_metric(2.0, 2), 6)], questions=4, m=3, seed=2, lapse=0.2)
    components = ({"family": "full", "matrix": PLANTED_2D.tolist()}, {"family": "euclidean", "beta": 2.0})
    models = [Candidate("pinned+euclidean", components)]
    result = participant_cross_validate(data, models, "full", folds=3, seed=0, restarts=1, lapse=True)
    for mask in fold_masks(12, 3, 0):
        fit = fit_mixture(subset(data, ~mask), list(components), seed=0, restarts=1, lapse=True)
        matrices = torch.stack([c.matrix for c in fit.components])
        lapses = [c.lapse for c in fit.components]
        assert max(lapses) > 0
        for p in mask.nonzero().flatten().tolist():
            direct = _direct_marginal(data.counts[p], matrices, fit.weights, data, lapses)
            assert result.heldout["pinned+euclidean"][p].item() == pytest.approx(direct, rel=1e-9)
    # free is then the mixture of one with a lapse: one parameter more than without
    lapsed, plain = (Candidate("free").fit(data, "full", 0, 1, lapse) for lapse in (True, False))
    assert lapsed.lapses.shape == (1,) and lapsed.lapses[0] > 0 and plain.lapses is None
    assert lapsed.parameters == plain.parameters + 1 and lapsed.log_likelihood > plain.log_likelihood


def test_selection_picks_the_mixture_on_two_groups_and_reports_bic():
    data = mixture_study([(3 * PLANTED_2D, 10), (euclidean_metric(3.0, 2), 10)], questions=8, m=3, seed=8)
    two = Candidate("two groups", ({"family": "full", "matrix": (3 * PLANTED_2D).tolist()}, "euclidean"))
    models = [*(c for c in candidates("full") if c.name in ("paper", "free")), two]
    result = participant_cross_validate(data, models, "full", folds=4, seed=0, restarts=1)
    scores = {c.name: result.per_answer(c.name) for c in models}
    assert result.best == max(scores, key=scores.get) == "two groups"
    assert result.chosen == "two groups" and result.standard_error("two groups") == 0.0
    assert scores["two groups"] - scores["free"] > result.standard_error("free") > 0
    assert result.chosen_by_bic == "two groups" and result.full["paper"].parameters == 2


def test_bootstrap_label_matching_ignores_the_replicates_component_order():
    specs = parse_components(["full", "full", "full", "euclidean"], dof=2)
    reference = torch.stack([PLANTED_2D, 3 * torch.eye(2), torch.diag(torch.tensor([1.0, 4.0])), torch.eye(2)])
    weights = torch.tensor([0.4, 0.3, 0.2, 0.1])
    replicate = reference + 0.05 * torch.randn(4, 2, 2, generator=torch.Generator().manual_seed(0))
    replicate_weights = weights + torch.tensor([0.02, -0.01, 0.0, -0.01])
    for order in ([0, 1, 2, 3], [2, 0, 1, 3], [1, 2, 0, 3]):
        matched = match_labels(specs, reference, weights, replicate[order], replicate_weights[order])
        assert torch.equal(replicate[order][matched], replicate) and matched[3] == 3  # the Euclidean one stays


def test_a_replicate_of_every_participant_once_is_the_full_fit():
    data = mixture_study([(euclidean_metric(3.0, 2), 6), (euclidean_metric(0.0, 2), 6)], questions=5, m=3, seed=4)
    components = ["euclidean", {"family": "euclidean", "beta": 0.0}]
    fit = fit_mixture(data, components, seed=0, restarts=1)
    bootstrap = MixtureBootstrap(data, parse_components(components, 2), fit, ["a", "b"])
    matrices, weights, log_likelihood, _, lapses = bootstrap.replicate(torch.ones(12, dtype=torch.float64))
    assert log_likelihood == pytest.approx(fit.log_likelihood, rel=1e-9)
    torch.testing.assert_close(weights, fit.weights, atol=1e-3, rtol=0)  # EM goes on from the converged fit
    torch.testing.assert_close(matrices[0], fit.components[0].matrix, atol=1e-3, rtol=0)
    assert list(bootstrap.estimates()) == ["c1.weight", "c1.beta", "c2.weight"] and (lapses == 0).all()
    rows = bootstrap.rows([0, 1], seed=0)
    assert rows["replicate"].tolist() == [0, 1] and rows["converged"].all()


def test_the_bootstrap_of_a_mixture_with_lapses_refits_its_lapses():
    data = mixture_study(
        [(euclidean_metric(3.0, 2), 6), (euclidean_metric(0.0, 2), 6)], questions=5, m=3, seed=4, lapse=0.2
    )
    components = ["euclidean", {"family": "euclidean", "beta": 0.0}]
    fit = fit_mixture(data, components, seed=0, restarts=1, lapse=True)
    assert fit.components[0].lapse > 0
    bootstrap = MixtureBootstrap(data, parse_components(components, 2), fit, ["a", "b"])
    _, _, log_likelihood, _, lapses = bootstrap.replicate(torch.ones(12, dtype=torch.float64))
    assert log_likelihood == pytest.approx(fit.log_likelihood, rel=1e-9)  # scored with the lapses, as the fit is
    assert lapses[0].item() == pytest.approx(fit.components[0].lapse, abs=1e-3) and lapses[1] == 0.0
    assert list(bootstrap.estimates()) == ["c1.weight", "c1.lapse", "c1.beta", "c2.weight"]  # at random: no lapse
    rows = bootstrap.rows([0, 1], seed=0)
    assert rows["c1.lapse"].between(0, 0.5).all()


def _compose(*overrides: str):
    return compose_config("evaluate", "logger=none", "progress=false", *overrides)


def test_participant_cv_writes_the_chosen_model_into_cv_json_and_metrics_json(tmp_path, capsys):
    overrides = ["evaluation.folds=participants", "evaluation.participant_folds=3", "evaluation.models=[paper,free]"]
    record = run(_compose("evaluation=cv", *overrides), tmp_path, overrides)
    cv = json.loads((tmp_path / "cv.json").read_text())
    assert (
        record["chosen_model"]
        == cv["chosen_model"]
        == max(("paper", "free"), key=lambda name: record[f"ll_heldout_per_answer_{name}"])
    )
    assert sorted(p for fold in cv["fold_participants"] for p in fold) == sorted(cv["participant_ids"])
    for name in ("paper", "free"):
        total = sum(cv["heldout_ll_per_participant"][name])
        assert record[f"ll_heldout_per_answer_{name}"] == pytest.approx(total / 414, rel=1e-12)  # 23 x 18 answers
    assert f"{record['chosen_model']}; by BIC" in capsys.readouterr().out
    assert record["lapse"] is False and json.loads((tmp_path / "metrics.json").read_text())["lapse"] is False


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["evaluation=cv", "evaluation.folds=participants", "evaluation.participant_folds=1"],
            r"^evaluation.participant_folds=1; expected an integer in 2..23",
        ),
        (
            ["evaluation=cv", "evaluation.folds=participants", "evaluation.models=[paper,mixture_9]"],
            r"^evaluation.models=\['paper', 'mixture_9'\]; expected a list of some of \['paper', 'free', ",
        ),
        (
            ["evaluation=cv", "evaluation.folds=participants", "evaluation.restarts=0"],
            r"^evaluation.restarts=0; expected an integer >= 1",
        ),
        (
            ["evaluation=cv", "evaluation.folds=participants", "evaluation.lapse=0.05"],
            r"^evaluation.lapse=0.05; expected true or false \(each mixture component with a lapse of its own\)",
        ),
        (
            ["evaluation=recovery", "evaluation.families=[full]", "evaluation.lapse=true"],
            r"^mixture_lapse=True but families=\['full'\]: the lapses are the mixture's",
        ),
        (
            ["evaluation=bootstrap", "evaluation.components=[full,fancy]", "evaluation.paper_claims=false"],
            r"^components\[1\]: unknown component family 'fancy'",
        ),
        (
            ["metric=mixture", "evaluation=cv"],
            r"^metric=mixture with evaluation=cv evaluation.folds=6: .*expected evaluation.folds=participants",
        ),
        (
            ["metric=mixture", "evaluation=recovery", "evaluation.components=[euclidean]"],
            r"^components=\['euclidean'\]: a recovery scores the mixture's free metric; expected a free full or",
        ),
        (
            ["evaluation=recovery", "evaluation.components=[full,euclidean]", "evaluation.families=[full]"],
            r"^components=\['full', 'euclidean'\] but families=\['full'\]: the components are the mixture's",
        ),
        (
            ["metric=mixture", "evaluation=recovery", "evaluation.restarts=0"],
            r"^restarts=0; expected an integer >= 1 \(EM restarts per study's fit\)",
        ),
        (
            ["evaluation=bootstrap", "evaluation.components=[full,euclidean]", "evaluation.claims=['cost[wrist] < 1']"],
            r"^evaluation.claims=\['cost\[wrist\] < 1'\] with evaluation.components=\['full', 'euclidean'\]: claims",
        ),
    ],
)
def test_bad_mixture_evaluation_keys_are_one_clear_error(tmp_path, overrides, message):
    with pytest.raises(MetricLearnError, match=message):
        run(_compose(*overrides), tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_recovery_with_metric_mixture_fits_the_mixture_first_and_the_single_model_beside_it(tmp_path, capsys):
    record = run(
        _compose(
            "metric=mixture",
            "evaluation=recovery",
            "evaluation.participants=[16]",
            "evaluation.questions=[10]",
            "evaluation.at_questions=10",
            "evaluation.replicates=1",
            "evaluation.restarts=1",
            "evaluation.families=[]",
        ),
        tmp_path,
    )
    assert record["families"] == ["mixture", "full"] and record["components"] == ["full", "euclidean"]
    table = pd.read_csv(tmp_path / "recovery.csv")
    assert table["family"].tolist() == ["mixture", "full"]
    # the mixture's row has its Euclidean weight (a single model has none) and its own alignments
    assert 0.0 < table["euclidean_weight_mean"][0] < 1.0 and math.isnan(table["euclidean_weight_mean"][1])
    assert table["alignment_mean"][0] != table["alignment_mean"][1]
    assert [r["family"] for r in record["reached"]] == ["mixture", "full"]
    assert json.loads((tmp_path / "metrics.json").read_text())["settings"]["families"] == ["mixture", "full"]
    assert (tmp_path / "recovery.png").read_bytes().startswith(b"\x89PNG")
    assert "mixture ['full', 'euclidean']: its free metric scored, beside ['full']" in capsys.readouterr().out


def test_the_mixture_bootstrap_draws_each_components_intervals_into_intervals_png(tmp_path):
    overrides = ["evaluation.replicates=3", "evaluation.chunk=3", "evaluation.paper_claims=false", "metric.restarts=1"]
    run(_compose("metric=mixture", "evaluation=bootstrap", *overrides), tmp_path)
    intervals = pd.read_csv(tmp_path / "intervals.csv")
    figure = interval_figure(intervals, families=["full", "euclidean"])  # as the run draws intervals.png
    titles = [axes.get_title() for axes in figure.axes]
    assert titles == [
        "mixing weights",
        "decisiveness beta (||M_k||_F)",
        "component 1 (full): entries of M off the diagonal (||M||_F = 1)",
        "component 1 (full): joint costs (M's diagonal)",
        "component 1 (full): correlations",
    ]
    rows = [[tick.get_text() for tick in axes.get_yticklabels()] for axes in figure.axes]
    assert rows[0] == ["c1.weight", "c2.weight"] and rows[1] == ["c1.beta", "c2.beta"]  # every weight and beta
    assert sum(len(r) for r in rows) == len(intervals) - 3  # all but M[a,a], the same numbers as cost[a]
    image = imread(tmp_path / "intervals.png")  # the run's figure, drawn headless (no display, Agg)
    assert image.shape[0] == round(figure.get_figheight() * 120) and image.shape[1] == round(
        figure.get_figwidth() * 120
    )
