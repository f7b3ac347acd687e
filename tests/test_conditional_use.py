"""A start-dependent metric M(q_s) used: by `project` (one M per problem), the effects and their tiles, the held-out
KL, the participant bootstrap and the participant folds, each against an independent reference (the per-start
matrices passed explicitly, the constant full family when the basis is off, the fitted module's own distances)."""

from __future__ import annotations

import glob
import importlib.util
import json
import math
from pathlib import Path

import pandas as pd
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import metriclearn
from metriclearn.analysis import EffectSettings, measure_effects, named_metric
from metriclearn.analysis.conditional_tiles import start_tiles
from metriclearn.analysis.families import NamedMetric, from_checkpoint
from metriclearn.analysis.solution_examples import question_solutions
from metriclearn.analysis.start_dependence import REGIONS
from metriclearn.cli.evaluate import run
from metriclearn.cli.train import run as train
from metriclearn.constraints import EndEffectorPosition
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import bootstrap_rows
from metriclearn.evaluation.heldout import Model, cross_validate, fold_masks
from metriclearn.evaluation.participant_cv import candidates, participant_cross_validate
from metriclearn.evaluation.reference_starts import reference_starts
from metriclearn.geometry.scene import dataset_scene
from metriclearn.learning.checkpoint import add_checksum
from metriclearn.learning.conditional_fit import fit_conditional
from metriclearn.learning.mixture import MixtureData, parse_components
from metriclearn.model import choice_model
from metriclearn.model.likelihood import answer_log_likelihood
from metriclearn.model.metrics import Conditional, Full
from metriclearn.reports.sweep_report import build_report

from checks import compose_config

PLANAR_CONTINUOUS = [True, False, False]


def conditional(robot, seed: int, scale: float = 0.5, **options) -> Conditional:
    """A conditional metric for `robot` whose M clearly changes with the start (seeded random coefficients)."""
    metric = Conditional(robot.dof, robot.continuous, "frobenius", **options)
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for parameter in metric.parameters():
            parameter.copy_(scale * torch.randn(parameter.shape, generator=generator, dtype=torch.float64))
    return metric.requires_grad_(False)


@pytest.fixture(scope="module")
def cell():
    return PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")


# -- project ---------------------------------------------------------------------------------------------------------
def test_project_with_a_conditional_metric_is_project_with_its_matrices_per_start(planar3, jaco7):
    for robot, count, options in ((planar3, 4, {}), (jaco7, 2, {"n_starts": 1, "table_starts": 1})):
        metric = conditional(robot, seed=1, joints=[0, 2] if robot.dof == 7 else None)
        starts = robot.sample(count, torch.Generator().manual_seed(2))
        target = EndEffectorPosition(robot.end_effector(robot.sample(count, torch.Generator().manual_seed(3))))
        matrices = metric.matrix(starts)
        assert (matrices[0] - matrices[1]).abs().max() > 1e-3  # the starts have different metrics
        given = metriclearn.project(robot, metric, starts, target, **options)
        explicit = metriclearn.project(robot, matrices, starts, target, **options)
        for field in ("q", "cost", "residual", "feasible", "runner_up_q", "runner_up_cost"):
            assert torch.equal(getattr(given, field), getattr(explicit, field)), field


def test_project_with_a_constant_module_is_project_with_its_matrix(planar3):
    matrix = torch.tensor([[2.0, 0.5, 0.0], [0.5, 1.0, 0.3], [0.0, 0.3, 1.0]], dtype=torch.float64)
    metric = Full.from_matrix(matrix, PLANAR_CONTINUOUS, "free")
    starts = planar3.sample(4, torch.Generator().manual_seed(4))
    target = EndEffectorPosition(planar3.end_effector(planar3.sample(4, torch.Generator().manual_seed(5))))
    given = metriclearn.project(planar3, metric, starts, target)
    explicit = metriclearn.project(planar3, metric.matrix().detach(), starts, target)
    assert torch.equal(given.q, explicit.q) and torch.equal(given.cost, explicit.cost)


def test_project_refuses_a_start_of_the_wrong_dimension_and_a_metric_of_another_robot(planar3, jaco7):
    metric = conditional(planar3, seed=6)
    target = EndEffectorPosition(torch.tensor([0.6, 0.9], dtype=torch.float64))
    with pytest.raises(MetricLearnError, match=r"q_start has shape \(2,\); expected \(\.\.\., 3\)"):
        metriclearn.project(planar3, metric, torch.zeros(2, dtype=torch.float64), target)
    with pytest.raises(MetricLearnError, match="Conditional metric of 3 joints.*expected jaco7's 7 joints"):
        metriclearn.project(
            jaco7, metric, reference_starts(jaco7)["joint_3=0"], EndEffectorPosition(torch.ones(3).double())
        )


def test_example_solutions_take_each_questions_own_metric(planar3, cell):
    metric = conditional(planar3, seed=9)
    shown = question_solutions(planar3, cell, metric, count=2)
    scene = dataset_scene(cell.data.metadata, planar3)
    explicit = metriclearn.project(
        planar3,
        metric.matrix(shown.starts),
        shown.starts,
        EndEffectorPosition(shown.targets),
        collision_free=True,
        scene=scene,
    )
    torch.testing.assert_close(shown.learned, explicit.q, rtol=0, atol=1e-6)  # solved in another batch: refined apart
    constant = Full.from_matrix(named_metric(planar3, "cheap_elbow:10").matrix, PLANAR_CONTINUOUS)
    by_module = question_solutions(planar3, cell, constant, count=1)
    assert torch.equal(
        by_module.learned, question_solutions(planar3, cell, constant.matrix().detach(), count=1).learned
    )


# -- effects and tiles -----------------------------------------------------------------------------------------------
def test_the_reference_starts_span_the_start_dependence_regions(jaco7):
    starts = reference_starts(jaco7)
    joint, _, _ = REGIONS["yaw 0"]
    assert [float(s[joint]) for s in starts.values()] == [centre for _, centre, _ in REGIONS.values()]
    others = torch.stack(list(starts.values()))
    others[:, joint] = 0
    assert bool((others == others[0]).all())


def test_effects_of_a_conditional_metric_with_its_basis_off_are_the_constant_metrics(planar3):
    matrix = named_metric(planar3, "cheap_elbow:10").matrix
    off = Conditional.from_matrix(matrix, PLANAR_CONTINUOUS, basis="none")
    settings = EffectSettings(n_starts=6, n_targets=1, draws=2)
    constant = measure_effects(planar3, [NamedMetric("m", "given", matrix)], settings, progress=False)
    started = measure_effects(planar3, [NamedMetric("m", "given", None, off)], settings, progress=False)
    numbers = constant.select_dtypes("number").columns
    pd.testing.assert_frame_equal(constant[numbers], started[numbers], rtol=0, atol=1e-9)


def write_checkpoint(folder: Path, metric: Conditional, options: dict) -> Path:
    """A checkpoint of `metric` as metriclearn-train writes one (hyper-parameters, state dict, checksum)."""
    checkpoint = {
        "hyper_parameters": {
            "metric": "conditional",
            "dof": metric.dof,
            "continuous": metric.continuous.tolist(),
            "normalization": metric.normalization,
            "metric_options": options,
        },
        "state_dict": {f"metric.{k}": v for k, v in metric.state_dict().items()},
    }
    add_checksum(checkpoint)
    path = folder / "metric.ckpt"
    torch.save(checkpoint, path)
    return path


def test_a_conditional_checkpoint_gives_its_metric_per_start_and_its_tiles(jaco7, tmp_path):
    options = {"joints": [2]}
    metric = conditional(jaco7, seed=7, **options)
    learned = from_checkpoint(jaco7, write_checkpoint(tmp_path, metric, options))
    assert learned.matrix is None
    starts = torch.stack(list(reference_starts(jaco7).values()))
    expected = metric.matrix(starts)
    torch.testing.assert_close(learned.at(starts), expected / torch.linalg.matrix_norm(expected)[:, None, None])
    tiles = start_tiles(jaco7, learned)
    assert [title for title, _ in tiles] == ["joint_3=0", "joint_3=1.571", "joint_3=3.142"]
    assert all(torch.equal(m, e) for (_, m), e in zip(tiles, learned.at(starts)))
    spec = importlib.util.spec_from_file_location("metric_effects", "scripts/metric_effects.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.write_tiles("jaco7", [tmp_path / "metric.ckpt"], tmp_path / "tiles.png")
    assert (tmp_path / "tiles.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- held-out KL, bootstrap, participant folds -------------------------------------------------------------------------
def test_answer_log_likelihood_per_question_is_each_questions_own(cell):
    batch = cell.batch()
    matrices = conditional(metriclearn.robots.load("planar3"), seed=8).matrix(batch["start"])
    together = answer_log_likelihood(
        batch["counts"], matrices, batch["start"], batch["choices"], PLANAR_CONTINUOUS, per_question=True
    )
    alone = sum(
        answer_log_likelihood(
            batch["counts"][i : i + 1],
            matrices[i],
            batch["start"][i : i + 1],
            batch["choices"][i : i + 1],
            PLANAR_CONTINUOUS,
        )  # fmt: skip
        for i in range(len(matrices))
    )
    torch.testing.assert_close(together, alone, rtol=0, atol=1e-12)


def test_cv_of_a_conditional_with_its_basis_off_is_the_full_familys(cell):
    batch, masks = cell.batch(), fold_masks(18, 3)
    counts = torch.stack([batch["counts"], batch["counts"].flip(-1)])
    off = Model(
        "conditional", 3, PLANAR_CONTINUOUS, options={"basis": "none"}, reference_starts={"a": batch["start"][0]}
    )
    full = cross_validate(Model("full", 3, PLANAR_CONTINUOUS), batch["start"], batch["choices"], counts, masks)
    started = cross_validate(off, batch["start"], batch["choices"], counts, masks)
    for table in ("heldout", "train"):
        for name, kl in getattr(full, table).items():
            torch.testing.assert_close(getattr(started, table)[name], kl, rtol=0, atol=1e-9)
    torch.testing.assert_close(started.matrices, full.matrices, rtol=0, atol=1e-9)
    torch.testing.assert_close(started.at_starts["a"], full.matrices, rtol=0, atol=1e-9)
    assert bool(started.converged.all())


def test_cv_of_a_conditional_scores_each_question_with_the_m_at_its_start(cell):
    batch = cell.batch()
    options = {"joints": [0], "strength": 10.0}
    starts = {"s": batch["start"][3]}
    model = Model("conditional", 3, PLANAR_CONTINUOUS, options=options, reference_starts=starts)
    result = cross_validate(model, batch["start"], batch["choices"], batch["counts"][None], fold_masks(18, 3))
    fit = fit_conditional(3, batch["start"], batch["choices"], batch["probs"], continuous=PLANAR_CONTINUOUS, **options)
    distances = fit.metric.sq_dist(batch["start"][:, None], batch["choices"], q_start=batch["start"][:, None])
    kl = choice_model.kl_divergence(batch["probs"], torch.log_softmax(-distances, dim=-1))
    torch.testing.assert_close(result.train["learned"][0], kl, rtol=0, atol=1e-7)
    torch.testing.assert_close(result.at_starts["s"][0], fit.metric.matrix(starts["s"]), rtol=0, atol=1e-7)
    assert (result.heldout["learned"] >= result.train["learned"] - 1e-9).sum() > 9  # held out: mostly worse


def test_bootstrap_of_a_conditional_with_its_basis_off_is_the_full_familys(cell):
    batch, masks = cell.batch(), fold_masks(18, 2)
    arguments = (batch["start"], batch["choices"], cell.participant_counts, cell.participant_ids, ["s", "e", "w"])
    starts = {"elbow=2": torch.tensor([0.0, 2.0, 3.0], dtype=torch.float64)}
    off = Model("conditional", 3, PLANAR_CONTINUOUS, options={"basis": "none"}, reference_starts=starts)
    full = bootstrap_rows(Model("full", 3, PLANAR_CONTINUOUS), *arguments, [0, 1], 5, masks)
    started = bootstrap_rows(off, *arguments, [0, 1], 5, masks)
    numbers = full.select_dtypes("number").columns
    pd.testing.assert_frame_equal(started[numbers], full[numbers], rtol=0, atol=1e-9)
    assert started["corr[s,w]@elbow=2"].tolist() == pytest.approx(full["corr[s,w]"].tolist(), abs=1e-9)
    assert started["participants"].tolist() == full["participants"].tolist()


def test_participant_folds_of_a_conditional_with_its_basis_off_are_the_full_familys(cell):
    data = MixtureData.of(cell)
    singles = [c for c in candidates("full") if c.name in ("paper", "free")]
    assert [c.name for c in candidates("conditional")][-2:] == ["mixture_4", "conditional+euclidean"]
    full = participant_cross_validate(data, singles, "full", folds=2, seed=0, restarts=1)
    off = participant_cross_validate(
        data, singles, "conditional", folds=2, seed=0, restarts=1, options={"basis": "none"}
    )
    for name in ("paper", "free"):
        torch.testing.assert_close(off.heldout[name], full.heldout[name], rtol=0, atol=1e-9)
        assert off.full[name].parameters == full.full[name].parameters
        assert math.isclose(off.bic(name), full.bic(name), abs_tol=1e-8)


def test_a_mixture_of_conditional_components_takes_the_familys_options():
    specs = parse_components(2, dof=3, family="conditional", options={"joints": [0], "strength": 10.0})
    assert [dict(c.options) for c in specs] == [{"joints": (0,), "strength": 10.0}] * 2
    with pytest.raises(MetricLearnError, match="joints"):
        parse_components(["conditional", "euclidean"], dof=3, options={"joints": [5]})


def test_evaluate_cv_of_a_conditional_and_its_report(cell, tmp_path):
    options = ["metric.family=conditional", "+metric.options.joints=[0]", "+metric.options.strength=10.0"]
    folder = tmp_path / "sweep" / "0"
    record = run(
        compose_config("evaluate", "logger=none", "progress=false", "evaluation=cv", "evaluation.folds=2", *options),
        folder,
    )
    cv = json.loads((folder / "cv.json").read_text())
    assert record["metric"] == "conditional" and list(cv["matrices_at_starts"]) == [
        "shoulder=0",
        "shoulder=1.571",
        "shoulder=3.142",
    ]
    batch = cell.batch()
    fit = fit_conditional(
        3, batch["start"], batch["choices"], batch["probs"], continuous=PLANAR_CONTINUOUS, joints=[0], strength=10.0
    )
    starts = torch.stack(list(reference_starts(metriclearn.robots.load("planar3"), reads=[0]).values()))
    at = torch.tensor(list(cv["matrices_at_starts"].values()), dtype=torch.float64)
    torch.testing.assert_close(at, fit.metric.matrix(starts), rtol=0, atol=1e-7)
    mean = fit.metric.matrix(batch["start"]).mean(0)
    torch.testing.assert_close(torch.tensor(cv["matrix"], dtype=torch.float64), mean, rtol=0, atol=1e-7)
    page = build_report(tmp_path / "sweep", examples=0)
    assert "the conditional metric M(q_s) at the reference starts" in page


def test_a_recovery_of_a_conditional_metric_is_refused_by_name(tmp_path):
    config = compose_config(
        "evaluate", "logger=none", "progress=false", "evaluation=recovery", "evaluation.families=[conditional]"
    )
    with pytest.raises(MetricLearnError, match=r"a recovery plants one constant metric"):
        run(config, tmp_path / "run")


def test_a_conditional_fit_with_its_strength_chosen_inside_is_fit_conditionals(cell):
    batch = {key: value[:8] for key, value in cell.batch().items() if key in ("start", "choices", "probs")}
    options = {"joints": [0], "strength": "auto", "strengths": [1.0, 100.0], "folds": 2}
    model = Model("conditional", 3, PLANAR_CONTINUOUS, options=options)
    fits = model.fit(batch["start"], batch["choices"], batch["probs"][None])
    fit = fit_conditional(3, batch["start"], batch["choices"], batch["probs"], continuous=PLANAR_CONTINUOUS, **options)
    assert fit.selection is not None and fit.strength == fit.selection.best
    torch.testing.assert_close(fits.matrices[0], fit.metric.matrix(batch["start"]), rtol=0, atol=1e-12)
    at = model.matrices_at(fits.parameters, fits.parameter_names, batch["start"][:2])
    torch.testing.assert_close(at[0], fit.metric.matrix(batch["start"][:2]), rtol=0, atol=1e-12)


def test_a_conditional_training_runs_example_solutions_in_tensorboard_and_the_report(tmp_path):
    overrides = ["metric=conditional", "metric.options.joints=[0]", "metric.options.strength=10.0"]
    folder = tmp_path / "sweep" / "0"
    train(compose_config("config", *overrides, "trainer.enable_progress_bar=false"), folder, overrides)
    [events] = glob.glob(str(folder / "tensorboard" / "events.out.tfevents.*"))
    accumulator = EventAccumulator(events, size_guidance={"images": 0})
    accumulator.Reload()
    assert {"metric/heatmap", "examples/solutions"} <= set(accumulator.Tags()["images"])
    metric = metriclearn.load_metric(folder / "metric.ckpt")
    page = build_report(tmp_path / "sweep", examples=1)
    assert "Example solutions" in page and "no example solutions" not in page
    cell = PreferenceDataset(load_dataset("datasets/planar3_sim"), "naturalness", "contraction")
    shown = question_solutions(metriclearn.robots.load("planar3"), cell, metric, count=3)
    assert not torch.equal(metric.matrix(shown.starts[0]), metric.matrix(shown.starts[1]))
