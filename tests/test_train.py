"""The Hydra entry point: config groups, a run's files, TensorBoard contents, determinism, errors, trainer options."""

from __future__ import annotations

import glob
import json
import os
import re
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
import torch
from hydra.errors import MissingConfigException
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

from metriclearn.cli.config_overrides import RETIRED_KEYS, check_overrides
from metriclearn.cli.evaluate import main as evaluate_main
from metriclearn.cli.run_config import MAX_SEED
from metriclearn.cli.tensorboard_summary import RUN_CHOICES
from metriclearn.cli.train import (
    CONFIG_PACKAGE,
    DATASETS_PACKAGE,
    RunDirectoryCallback,
    _instantiate,
    command_line_errors,
    run,
)
from metriclearn.cli.train import main as train_main
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import load_metric
from metriclearn.learning.durable_files import file_sha256, write_atomic
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner
from metriclearn.learning.run_directory import LOCK_FILE, claim
from metriclearn.model.objective import per_question_kl

from checks import compose_config, hydra_in_process, job_folder

REPO = Path(__file__).resolve().parents[1]
GROUPS = {
    "dataset": ["jaco7_sim", "planar3_sim"],
    "metric": ["conditional", "diagonal", "euclidean", "full", "mixture"],
    "model": ["default"],
    "data": ["default"],
    "trainer": ["default"],
    "logger": ["none", "tensorboard"],
    "paths": ["default"],
}


def _compose(*overrides: str, return_hydra_config: bool = False):
    return compose_config("config", *overrides, return_hydra_config=return_hydra_config)


def _run(dataset: Path, output: Path, *overrides: str):
    cfg = _compose(f"dataset.path={dataset}", "trainer.enable_progress_bar=false", *overrides)
    return run(cfg, output, overrides)


def test_configs_and_datasets_are_the_top_level_folders_and_every_group_option_composes():
    config_dir = Path(str(resources.files(CONFIG_PACKAGE)))
    assert config_dir == REPO / "conf" and Path(str(resources.files(DATASETS_PACKAGE))) == REPO / "datasets"
    assert {g: sorted(p.stem for p in (config_dir / g).glob("*.yaml")) for g in GROUPS} == GROUPS
    for group, options in GROUPS.items():
        for option in options:
            cfg = _compose(f"{group}={option}")
            if group == "dataset":
                assert cfg.dataset.path == str(REPO / "datasets" / option) and cfg.dataset.robot == option.split("_")[0]
            if group == "metric" and option == "mixture":  # no normalization: each component's scale is free
                assert cfg.metric.family == option and list(cfg.metric.components) == ["full", "euclidean"]
            elif group == "metric":
                assert cfg.metric.family == option and cfg.metric.normalization == "frobenius"
            if group == "logger":
                assert (cfg.logger or {}).get("default_hp_metric", False) is False
                assert bool(cfg.logger) == (option == "tensorboard")
    cfg = _compose()
    assert (cfg.criterion, cfg.task, cfg.seed, cfg.metric.family, cfg.dataset.robot) == (
        "naturalness",
        "contraction",
        0,
        "full",
        "planar3",
    )
    assert cfg.trainer.accelerator == "cpu" and cfg.trainer.deterministic is True and cfg.threads == 1
    launcher = _compose("hydra/launcher=joblib", return_hydra_config=True).hydra
    assert launcher.launcher._target_.endswith("JoblibLauncher")
    assert launcher.job.env_set.OMP_NUM_THREADS == "1"


def test_model_and_data_groups_take_the_documented_keys(tmp_path):
    cfg = _compose(
        "metric=full",
        "metric.normalization=free",
        "metric.options.lkj_eta=2.0",
        "criterion=closeness",
        "task=expansion",
        "solver.tolerance_grad=1e-8",
        "solver.tolerance_change=1e-12",
        "seed=3",
        "folds=6",
        "fold=1",
        "dataset=jaco7_sim",
    )
    learner = _instantiate(
        cfg.model, dof=7, continuous=[True] * 7, joint_names=[f"j{i}" for i in range(7)], robot="jaco7"
    )
    assert isinstance(learner, MetricLearner)
    assert dict(learner.hparams) == {
        "metric": "full",
        "dof": 7,
        "continuous": [True] * 7,
        "normalization": "free",
        "metric_options": {"lkj_eta": 2.0},
        "tolerance_grad": 1e-8,
        "tolerance_change": 1e-12,
        "gradient_tolerance": 1e-2,
        "joint_names": [f"j{i}" for i in range(7)],
        "robot": "jaco7",
        "criterion": "closeness",
        "task": "expansion",
    }
    datamodule = _instantiate(cfg.data)
    assert isinstance(datamodule, PreferenceDataModule) and datamodule.robot_name == "jaco7"
    assert dict(datamodule.hparams) == {
        "path": str(REPO / "datasets" / "jaco7_sim"),
        "criterion": "closeness",
        "task": "expansion",
        "val_fraction": 0.0,
        "folds": 6,
        "fold": 1,
        "seed": 3,
    }
    with pytest.raises(
        MetricLearnError, match=r"^tolerance_change=-1; expected a finite number >= 0$"
    ):  # the target's own error, not Hydra's wrapper
        _instantiate(_compose("solver.tolerance_change=-1").model)


def test_unknown_choices_list_the_options(planar3_dataset, tmp_path):
    with pytest.raises(
        MissingConfigException, match=r"(?s)metric/cholesky.*Available options in 'metric'.*diagonal.*euclidean.*full"
    ):
        _compose("metric=cholesky")
    with pytest.raises(MetricLearnError, match=r"^criterion='beauty'; expected one of \['naturalness', 'closeness'\]"):
        _run(planar3_dataset, tmp_path, "criterion=beauty")
    with pytest.raises(MetricLearnError, match=r"^task='sideways'; expected one of \['contraction', 'expansion'\]"):
        _run(planar3_dataset, tmp_path, "task=sideways")
    with pytest.raises(
        MetricLearnError, match=r"unknown metric family 'cholesky'.*\['conditional', 'diagonal', 'euclidean', 'full'\]"
    ):
        _run(planar3_dataset, tmp_path, "metric.family=cholesky")
    with pytest.raises(MetricLearnError, match=r"dataset.robot='jaco7'.*says robot 'planar3'"):
        _run(planar3_dataset, tmp_path, "dataset=jaco7_sim")
    assert not (tmp_path / "metrics.json").exists()
    assert os.listdir(tmp_path) == []  # each failed run gave its claim on the folder back: no lock left


def test_a_run_writes_metrics_checkpoint_and_tensorboard(planar3_dataset, tmp_path, capsys):
    record = _run(planar3_dataset, tmp_path, "val_fraction=0.25")
    assert "KL Euclidean" in capsys.readouterr().out
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == record
    assert (record["robot"], record["criterion"], record["task"], record["metric"]) == (
        "planar3",
        "naturalness",
        "contraction",
        "full",
    )
    assert (record["n_questions"], record["n_train"], record["n_val"]) == (18, 14, 4) and record["converged"]
    assert record["overrides"][-1] == "val_fraction=0.25"
    # the checkpoint is the one metrics.json records; the fit ended at a stationary point of well-identified data
    assert record["checkpoint_sha256"] == file_sha256(tmp_path / "metric.ckpt")
    assert record["gradient_norm"] < 1e-4 and record["warnings"] == [] and 1 < record["hessian_condition_number"] < 1e6
    assert sorted(os.listdir(tmp_path)) == ["metric.ckpt", "metrics.json", "tensorboard"]

    # the record's KLs follow from its matrix on the training questions (recomputed here)
    train_ids = [q for q in range(18) if q not in _val_ids(record, planar3_dataset)]
    batch = PreferenceDataset(load_dataset(planar3_dataset), "naturalness", "contraction", train_ids).batch()
    matrix = torch.tensor(record["matrix"], dtype=torch.float64)
    assert per_question_kl(matrix, batch, continuous=[True, False, False]).sum().item() == pytest.approx(
        record["kl_learned"], rel=1e-12
    )
    assert record["kl_learned"] < record["kl_euclidean"]
    assert record["costs"] == torch.diagonal(matrix).tolist()

    # the checkpoint holds the same matrix, bit for bit
    assert torch.equal(load_metric(tmp_path / record["checkpoint"]).matrix(), matrix)

    events = glob.glob(str(tmp_path / "tensorboard" / "events.out.tfevents.*"))
    assert len(events) == 1
    ea = EventAccumulator(events[0], size_guidance={"images": 0, "scalars": 0})
    ea.Reload()
    scalars = set(ea.Tags()["scalars"])
    assert {
        "train/kl",
        "train/kl_mean",
        "train/kl_euclidean",
        "train/loss",
        "train/max_abs_grad",
        "val/kl",
        "val/kl_euclidean",
        "metric/condition_number",
        "metric/eigenvalue_0",
        "metric/eigenvalue_2",
        "epoch",
        "hp/train_kl",
        "hp/val_kl",
        "hp/train_kl_euclidean",
        "hp/converged",
    } <= scalars

    # every solver iteration once, one per epoch, from the initial (Euclidean) metric at step 0 down to the optimum
    iterations, epochs = record["iterations"], record["epochs"]
    kl = ea.Scalars("train/kl")
    assert [e.step for e in kl] == list(range(iterations + 1)) and iterations == epochs > 3
    assert kl[0].value == pytest.approx(record["kl_euclidean"], rel=1e-6)
    assert kl[-1].value == pytest.approx(record["kl_learned"], rel=1e-6) and min(e.value for e in kl) == kl[-1].value
    for tag in ("train/kl_euclidean", "train/loss", "train/max_abs_grad", "metric/condition_number", "epoch"):
        assert [e.step for e in ea.Scalars(tag)] == list(range(iterations + 1)), tag
    assert ea.Scalars("train/kl_euclidean")[-1].value == pytest.approx(record["kl_euclidean"], rel=1e-6)
    assert ea.Scalars("metric/condition_number")[-1].value == pytest.approx(record["condition_number"], rel=1e-6)
    assert ea.Scalars("train/max_abs_grad")[-1].value < 1e-4 < ea.Scalars("train/max_abs_grad")[0].value
    epoch = [e.value for e in ea.Scalars("epoch")]
    assert epoch[0] == 0 and epoch[-1] == epochs - 1 and set(epoch) == set(range(epochs)) and epoch == sorted(epoch)
    # validation once per epoch, at the iteration each epoch ended on
    val = ea.Scalars("val/kl")
    assert (
        len(val) == epochs
        and val[-1].step == iterations
        and val[-1].value == pytest.approx(record["val_kl_learned"], rel=1e-6)
    )

    image = ea.Images("metric/heatmap")[-1]
    assert image.encoded_image_string.startswith(b"\x89PNG") and image.width > 100 and image.step == iterations
    experiment = plugin_data_pb2.HParamsPluginData.FromString(
        ea.PluginTagToContent("hparams")["_hparams_/experiment"]
    ).experiment
    assert "hp/train_kl" in {m.name.tag for m in experiment.metric_infos}
    names = [h.name for h in experiment.hparam_infos]
    assert names[: len(RUN_CHOICES)] == list(RUN_CHOICES) == ["robot", "criterion", "task", "metric", "normalization"]
    assert {"tolerance_grad", "tolerance_change", "gradient_tolerance"} <= set(names[len(RUN_CHOICES) :])


def _val_ids(record, dataset) -> list[int]:
    from metriclearn.data import split_questions

    return split_questions(range(18), val_fraction=0.25, seed=record["seed"])[1]


def test_same_config_and_seed_give_the_same_metric_bit_for_bit(planar3_dataset, tmp_path):
    overrides = ("logger=none", "val_fraction=0.25", "seed=3", "criterion=closeness", "task=expansion")
    first = _run(planar3_dataset, tmp_path / "a", *overrides)
    second = _run(planar3_dataset, tmp_path / "b", *overrides)
    assert first["matrix"] == second["matrix"] and first["kl_learned"] == second["kl_learned"]
    a, b = (torch.load(tmp_path / d / "metric.ckpt", weights_only=True)["state_dict"] for d in ("a", "b"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    other_seed = _run(planar3_dataset, tmp_path / "c", *overrides[:-3], "seed=4", *overrides[-2:])
    assert other_seed["matrix"] != first["matrix"]  # the seed picks another validation split


# ----------------------------------------------------------------- config values, CLI errors, run folders


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "seed=-1",
            r"seed=-1; expected an integer in 0\.\.4294967295 \(the seeds Lightning's seed_everything accepts\)",
        ),
        ("seed=4294967296", r"seed=4294967296; expected an integer in 0\.\.4294967295"),
        ("seed=abc", r"seed='abc'; expected an integer in 0\.\.4294967295"),
        ("seed=1.5", r"seed=1\.5; expected an integer"),
        ("seed=true", r"seed=True; expected an integer"),
        ("threads=0", r"threads=0; expected an integer >= 1 \(torch threads\), or null"),
        ("threads=-2", r"threads=-2; expected an integer >= 1"),
        ("solver.tolerance_grad=-1e-9", r"solver\.tolerance_grad=-1e-09; expected a finite number >= 0"),
        ("solver.tolerance_grad=nan", r"solver\.tolerance_grad=nan; expected a finite number >= 0"),
        ("solver.tolerance_change=inf", r"solver\.tolerance_change=inf; expected a finite number >= 0"),
        ("solver.gradient_tolerance=0", r"solver\.gradient_tolerance=0; expected a finite number > 0"),
        ("val_fraction=1.0", r"val_fraction=1\.0; expected a number in \[0, 1\)"),
        ("folds=1", r"folds=1; expected an integer >= 2, or null"),
        ("fold=-1", r"fold=-1; expected an integer in 0\.\.folds-1, or null"),
        ("trainer.max_epochs=0", r"trainer\.max_epochs=0; expected an integer >= 1, or -1 for no limit"),
        ("overwrite=maybe", r"overwrite='maybe'; expected true or false"),
    ],
)
def test_bad_config_values_name_the_key_and_its_range_before_anything_is_written(
    override, message, planar3_dataset, tmp_path
):
    with pytest.raises(MetricLearnError, match=f"^{message}"):
        _run(planar3_dataset, tmp_path / "run", override)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            ["metric=conditional", "metric.options.strength=-1"],
            r"metric\.options\.strength must be a finite number >= 0",
        ),
        (["metric=conditional", "metric.options.basis=wave"], r"metric\.options\.basis='wave'; expected one of"),
        (
            ["metric=conditional", "metric.options.joints=[3]"],
            r"metric\.options\.joints=\[3\]; expected .* in \[0, 2\]",
        ),
        (
            ["metric=full", "metric.options.lkj_eta=0"],
            r"metric\.options\.lkj_eta must be a positive number or None \(null in YAML\), got 0$",
        ),
        (
            ["metric=full", "metric.options.lkj_eta={nested: 1.0}"],
            r"metric\.options\.lkj_eta=\{'nested': 1\.0\} is a dict; expected a str, int, float, bool or None",
        ),
        (
            ["metric=diagonal", "+metric.options.lkj_eta=2"],
            r"metric\.options\.lkj_eta=2: metric family 'diagonal' has no",
        ),
        (["metric.normalization=unit"], r"metric\.normalization='unit'; expected one of \['frobenius', 'free'\]"),
        (
            ["metric=mixture", "metric.components=[conditional]", "+metric.options.hidden=0"],
            r"metric\.options\.hidden must be an int >= 1, got 0",
        ),
        (
            ["metric=mixture", "metric.components=[conditional]", "+metric.options.strength=auto"],
            r"metric\.options\.strength='auto' \(chosen by held-out KL within one fit\) is not available",
        ),
    ],
)
def test_a_refused_metric_option_names_its_key(overrides, message, planar3_dataset, tmp_path):
    with pytest.raises(MetricLearnError, match=f"^{message}"):
        _run(planar3_dataset, tmp_path / "run", "logger=none", *overrides)
    assert not (tmp_path / "run" / "metrics.json").exists()


@pytest.mark.filterwarnings(
    "ignore:It is recommended to use `self.log:UserWarning"
)  # DDP's hint for multi-device logging
def test_trainer_accelerator_devices_and_strategy_reach_lightnings_trainer(planar3_dataset, tmp_path, monkeypatch):
    import lightning
    import torch.distributed

    built = []

    class Recorded(lightning.Trainer):
        def __init__(self, **arguments):
            super().__init__(**arguments)
            built.append((type(self.accelerator).__name__, self.num_devices, type(self.strategy).__name__))

    monkeypatch.setattr(lightning, "Trainer", Recorded)
    environment = dict(os.environ)  # DDP sets MASTER_PORT, LOCAL_RANK, OMP_NUM_THREADS, ... in this process
    try:
        single = _run(planar3_dataset, tmp_path / "auto", "logger=none")
        ddp = _run(
            planar3_dataset,
            tmp_path / "ddp",
            "logger=none",
            "trainer.strategy=ddp",
            "trainer.accelerator=cpu",
            "trainer.devices=1",
        )
    finally:
        if torch.distributed.is_initialized():  # a DDP fit leaves its (one-process) group behind
            torch.distributed.destroy_process_group()
        os.environ.clear()
        os.environ.update(environment)
    assert built == [("CPUAccelerator", 1, "SingleDeviceStrategy"), ("CPUAccelerator", 1, "DDPStrategy")]
    assert ddp["converged"] and ddp["kl_learned"] == pytest.approx(
        single["kl_learned"], rel=1e-9
    )  # DDP over one process


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "trainer.accelerator=nonsense",
            r"trainer\.accelerator='nonsense'; expected values lightning\.Trainer accepts on this "
            r"machine \(You selected an invalid accelerator name: .*Available names are: .*cpu",
        ),
        (
            "trainer.strategy=nonsense",
            r"trainer\.strategy='nonsense'; expected values lightning\.Trainer accepts .*ddp",
        ),
        (
            "trainer.devices=0",
            r"trainer\.accelerator='cpu', trainer\.devices=0; expected values lightning\.Trainer accepts",
        ),
        (
            "+trainer.no_such_option=1",
            r"trainer\.no_such_option=1; expected .*unexpected keyword argument 'no_such_option'",
        ),
    ],
)
def test_a_trainer_value_lightning_refuses_names_the_key(override, message, planar3_dataset, tmp_path):
    with pytest.raises(MetricLearnError, match=f"^{message}"):
        _run(planar3_dataset, tmp_path, override)
    assert os.listdir(tmp_path) == []  # the run gave its folder back: nothing written, no lock


def test_seed_range_is_lightnings():
    from lightning.fabric.utilities.seed import max_seed_value, min_seed_value

    assert (min_seed_value, max_seed_value) == (0, MAX_SEED)


def _command() -> list[str]:
    script = shutil.which("metriclearn-train")
    return [script] if script else [sys.executable, "-m", "metriclearn.cli.train"]


def test_command_line_errors_are_their_message_alone_on_one_line_with_exit_code_2(
    planar3_dataset, tmp_path, monkeypatch, capsys
):
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    result = subprocess.run(
        [*_command(), "seed=-1", f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (result.returncode, result.stderr) == (
        2,
        "seed=-1; expected an integer in 0..4294967295 (the seeds Lightning's seed_everything accepts)\n",
    )
    assert not (tmp_path / "run").exists()  # refused before Hydra made the folder
    # a sweep's bad job, refused by the dataset after its folder was claimed: the same one line; the job before it ran
    # (the console script's main in-process: the process's exit code and stderr are the case above)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.chdir(tmp_path)
    sweep = tmp_path / "sweep"
    with pytest.raises(SystemExit) as exit_info:
        hydra_in_process(
            train_main,
            "-m",
            "criterion=closeness,beauty",
            f"dataset.path={planar3_dataset}",
            "logger=none",
            "trainer.enable_progress_bar=false",
            f"hydra.sweep.dir={sweep}",
        )
    stderr = capsys.readouterr().err
    assert exit_info.value.code == 2 and stderr.count("\n") == 1, stderr
    assert stderr.startswith("criterion='beauty'; expected one of") and "naturalness" in stderr
    assert (job_folder(sweep, 0) / "metrics.json").exists() and sorted(os.listdir(job_folder(sweep, 1))) == [
        ".hydra",
        "train.log",
    ]
    # a second sweep into that folder is refused before its first job (the callback Hydra calls first)
    cfg = _compose(f"hydra.sweep.dir={sweep}", return_hydra_config=True)
    with pytest.raises(SystemExit, match="2"):
        RunDirectoryCallback().on_multirun_start(config=cfg)
    assert capsys.readouterr().err == (
        f"sweep directory '{sweep}' already holds 1 run(s) (e.g. '{job_folder(sweep, 0)}'); "
        "pass overwrite=true to replace them, or choose another hydra.sweep.dir\n"
    )
    cfg.overwrite = True
    RunDirectoryCallback().on_multirun_start(config=cfg)


def test_hydra_full_error_keeps_the_traceback(monkeypatch, capsys):
    with pytest.raises(SystemExit, match="2"), command_line_errors():
        raise MetricLearnError("bad\nvalue")
    assert capsys.readouterr().err == "bad value\n"
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(MetricLearnError, match="bad"), command_line_errors():
        raise MetricLearnError("bad")


def test_a_folder_that_holds_a_run_is_refused_unless_overwrite(planar3_dataset, tmp_path):
    first = _run(planar3_dataset, tmp_path, "logger=none")
    with pytest.raises(
        MetricLearnError,
        match=rf"^run directory '{re.escape(str(tmp_path))}' already holds a run "
        r"\(metrics.json, metric.ckpt\); pass overwrite=true to replace it",
    ):
        _run(planar3_dataset, tmp_path, "logger=none", "seed=3")
    assert json.loads((tmp_path / "metrics.json").read_text()) == first
    assert file_sha256(tmp_path / "metric.ckpt") == first["checkpoint_sha256"]
    second = _run(planar3_dataset, tmp_path, "logger=none", "val_fraction=0.25", "overwrite=true")
    assert second["n_val"] == 4 and json.loads((tmp_path / "metrics.json").read_text()) == second
    assert file_sha256(tmp_path / "metric.ckpt") == second["checkpoint_sha256"] != first["checkpoint_sha256"]
    assert sorted(os.listdir(tmp_path)) == ["metric.ckpt", "metrics.json"]  # no lock, no temporary left
    # a running run's folder: refused even with overwrite=true
    with claim(tmp_path / "busy"):
        with pytest.raises(MetricLearnError, match=rf"is in use by a running metriclearn-train \(pid {os.getpid()}, "):
            _run(planar3_dataset, tmp_path / "busy", "overwrite=true")
    assert not (tmp_path / "busy" / LOCK_FILE).exists()


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "metrics.json"
    target.write_text("old")

    def torn(path: Path) -> None:
        path.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(target, torn)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["metrics.json"]
    write_atomic(target, lambda path: path.write_text("new"))
    assert target.read_text() == "new" and os.listdir(tmp_path) == ["metrics.json"]


def test_docs_list_every_metrics_json_key(planar3_dataset, tmp_path):
    record = _run(planar3_dataset, tmp_path, "logger=none")
    table = (REPO / "docs" / "training.md").read_text().split("### metrics.json", 1)[1].split("###", 1)[0]
    documented = {
        key
        for line in table.splitlines()
        if line.startswith("| `")
        for key in re.findall(r"`([a-z_0-9]+)`", line.split(" | ")[0])
    }
    assert documented == set(record)


@pytest.mark.parametrize(
    "command, overrides, message",
    [
        (
            "metriclearn-train",
            ["metric=nosuch"],
            "metric=nosuch: group 'metric' has no choice 'nosuch'; expected one of conditional, diagonal, euclidean, full, mixture",
        ),
        (
            "metriclearn-train",
            ["-m", "criterion=naturalness", "metric=full,cholesky"],
            "metric=cholesky: group 'metric' has no choice 'cholesky'; expected one of conditional, diagonal, euclidean, full, mixture",
        ),
        ("metriclearn-train", ["nosuchkey=1"], "nosuchkey=1: Could not override 'nosuchkey'"),
        (
            "metriclearn-train",
            ["optimizer.lr=0.05"],
            "optimizer.lr=0.05: metriclearn fits with Levenberg-Marquardt now, and the solver damps its own steps: "
            "no learning rate; expected solver.tolerance_grad, solver.tolerance_change, solver.gradient_tolerance, "
            "trainer.max_epochs (conf/config.yaml)",
        ),
        ("metriclearn-train", ["criterion=["], "cannot parse the overrides 'criterion=['"),
        (
            "metriclearn-train",
            ["logger=null"],
            "logger=null: Config group override must be a string or a list. Got NoneType; expected a group's choice "
            "by name, e.g. logger=none",
        ),
        (
            "metriclearn-evaluate",
            ["evaluation=nosuch"],
            "evaluation=nosuch: group 'evaluation' has no choice 'nosuch'; expected one of bootstrap, cv, recovery",
        ),
        ("metriclearn-evaluate", ["hydra/launcher=nosuch"], "group 'hydra/launcher' has no choice 'nosuch'"),
    ],
)
def test_a_wrong_override_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, command, overrides, message):
    """The console script's `main` on the command line, in-process (`checks.hydra_in_process`; the process's own
    exit code and stderr: `test_command_line_errors_are_their_message_alone_on_one_line_with_exit_code_2`)."""
    main = {"metriclearn-train": train_main, "metriclearn-evaluate": evaluate_main}[command]
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        hydra_in_process(main, *overrides)
    stderr = capsys.readouterr().err
    assert exit_info.value.code == 2 and stderr.strip().splitlines() == [stderr.strip()], stderr
    assert message in stderr, stderr
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "multirun").exists()


@pytest.mark.parametrize("key", sorted(RETIRED_KEYS))
@pytest.mark.parametrize("prefix", ["", "+", "~"])
def test_the_optimizer_keys_of_earlier_versions_are_refused_by_name(key, prefix):
    with pytest.raises(
        MetricLearnError, match=rf"^{re.escape(prefix + key)}=1: metriclearn fits with Levenberg-Marquardt now, "
    ):
        check_overrides("config", ["-m", f"{prefix}{key}=1", "criterion=closeness"])
    if key.startswith("optimizer."):
        with pytest.raises(MetricLearnError, match=rf"{re.escape(RETIRED_KEYS[key])}; expected solver\.tolerance_grad"):
            check_overrides("evaluate", [f"{key}=1"])


def test_a_run_directory_that_cannot_be_made_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    """The console script's `main` in-process (the process's own exit code and stderr:
    `test_command_line_errors_are_their_message_alone_on_one_line_with_exit_code_2`)."""
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        hydra_in_process(train_main, "hydra.run.dir=/proc/x", "trainer.enable_progress_bar=false")
    stderr = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(stderr.splitlines()) == 1 and "/proc/x" in stderr, stderr
