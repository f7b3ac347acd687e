"""Hydra entry point: ``metriclearn-train`` / ``python -m metriclearn.cli.train`` fits one metric per run.

Each run loads the configured dataset (its robot comes from metadata.yaml), fits a
`MetricLearner` to one (criterion, task) and writes into its Hydra output directory:
``metric.ckpt`` (load with `metriclearn.load_metric`), with the TensorBoard logger
``tensorboard/``, and last ``metrics.json`` (learned and Euclidean KL, M, costs, correlations,
overrides, the checkpoint's SHA-256, the training answers' log-likelihood per answer, ...). The learner and the data module are built from their config groups
(``model``, ``data``: Hydra's ``instantiate`` of a ``_target_``), the robot's dof, joints and
name added from the dataset. The configs (the repository's top-level ``conf/``) and the shipped
datasets (``datasets/``) are installed as the packages ``metriclearn.conf`` and
``metriclearn.datasets`` and found through importlib.resources, so the command works from any
working directory, in an editable install or not.

``metric=mixture`` (conf/metric/mixture.yaml) fits a mixture of metrics by EM instead, with no
Lightning loop (`metriclearn.cli.mixture_run`): ``participants.csv``, TensorBoard's component
tiles and responsibilities, and ``metrics.json``; no checkpoint.

Runs cannot mix (`metriclearn.learning.run_directory`): a run claims its folder before it writes into it
and refuses one that holds a finished, killed or running run unless ``overwrite=true``; for
the command line, `RunDirectoryCallback` (conf/config.yaml's ``hydra.callbacks``) claims it
before Hydra writes ``.hydra/`` there. The checkpoint and metrics.json are written atomically.
On the command line a `MetricLearnError` (a bad config value, dataset or folder, a ``trainer``
value Lightning refuses) ends the command with its message alone, one line on stderr, and exit
code 2 (``HYDRA_FULL_ERROR=1``: the traceback instead).

    metriclearn-train                                    # planar3, naturalness, contraction, full
    metriclearn-train -m metric=diagonal,full criterion=naturalness,similarity,closeness,predictability \\
        task=contraction,expansion hydra/launcher=joblib

>>> from hydra import compose, initialize_config_module
>>> with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
...     cfg = compose("config", overrides=["metric=diagonal"])
>>> cfg.model._target_, cfg.model.metric, cfg.data.path.endswith("planar3_sim")
('metriclearn.learning.lightning.MetricLearner', 'diagonal', True)
"""

from __future__ import annotations

import contextlib
import json
import logging
import warnings
from collections.abc import Iterator, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from hydra.errors import InstantiationException
from hydra.experimental.callback import Callback
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from metriclearn import robots
from metriclearn.cli.config_overrides import CONFIG_PACKAGE
from metriclearn.cli.hydra_job import hydra_command, run_job
from metriclearn.cli.metric_keys import metric_keys
from metriclearn.cli.mixture_run import fit_and_write, matrix_rows, print_mixture_summary
from metriclearn.cli.run_config import check_run_config
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.learning.run_directory import (
    CHECKPOINT_FILE,
    METRICS_FILE,
    claim,
    file_sha256,
    hold,
    job_folder_name,
    runs_under,
    take_held,
    write_atomic,
)
from metriclearn.model.likelihood import answer_log_likelihood
from metriclearn.projection.threads import torch_threads

if TYPE_CHECKING:
    from metriclearn.learning.lightning.datamodule import PreferenceDataModule

__all__ = [
    "CHECKPOINT_FILE",
    "CONFIG_PACKAGE",
    "DATASETS_PACKAGE",
    "METRICS_FILE",
    "RunDirectoryCallback",
    "check_dataset_robot",
    "command_line_errors",
    "main",
    "run",
]

DATASETS_PACKAGE = "metriclearn.datasets"
# paths/default.yaml: ${metriclearn_datasets:} is the folder of the shipped datasets
OmegaConf.register_new_resolver("metriclearn_datasets", lambda: str(resources.files(DATASETS_PACKAGE)), replace=True)
# config.yaml's hydra.sweep.subdir: ${metriclearn_job_folder:${hydra.job.num},${hydra.job.override_dirname}}
OmegaConf.register_new_resolver("metriclearn_job_folder", job_folder_name, replace=True)


def _instantiate(node: DictConfig, **arguments: Any) -> Any:
    """Hydra's instantiate with plain containers (primitives in hyper-parameters); the target's own
    MetricLearnError comes through as itself, not wrapped in Hydra's InstantiationException."""
    try:
        return instantiate(node, **arguments, _convert_="all")
    except InstantiationException as exc:
        if isinstance(exc.__cause__, MetricLearnError):
            raise exc.__cause__ from None
        raise


def check_dataset_robot(cfg: DictConfig, robot_name: str) -> None:
    """MetricLearnError when the dataset config's ``robot`` is not the robot its metadata.yaml names."""
    expected = cfg.dataset.get("robot")
    if expected is not None and expected != robot_name:
        raise MetricLearnError(
            f"dataset.robot={expected!r}, but {cfg.dataset.path}/metadata.yaml says robot {robot_name!r}; "
            "fix the dataset config or choose the matching dataset"
        )


@contextlib.contextmanager
def _quiet_lightning() -> Iterator[None]:
    """Hide Lightning's per-run banner (accelerator lines, tips) and a deprecation raised inside Lightning
    itself (torch 2.13's pytree LeafSpec), so a 48-run sweep prints results, not boilerplate."""
    banner = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    level = banner.level
    banner.setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
            yield
    finally:
        banner.setLevel(level)


def run(cfg: DictConfig, output_dir: str | Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Fit the configured metric, write the checkpoint and then metrics.json into output_dir, return the record.

    The config's keys are checked first (`metriclearn.cli.run_config`), then output_dir is claimed
    (`metriclearn.learning.run_directory.claim`, or the claim the command line took for it): a folder
    that holds a finished, killed or running run is a MetricLearnError naming it, unless
    ``cfg.overwrite`` (a running one always). `cfg.threads` applies for the duration of the
    call (torch's thread count is restored after).
    """
    check_run_config(cfg)
    run_claim = take_held(output_dir) or claim(output_dir, overwrite=cfg.overwrite)
    try:
        with torch_threads(cfg.threads):
            return _fit_and_record(cfg, run_claim.folder, overrides)
    finally:
        run_claim.release()


def _fit_and_record(cfg: DictConfig, output_dir: Path, overrides: Sequence[str]) -> dict[str, Any]:
    if cfg.metric.family == "mixture":
        return _fit_and_record_mixture(cfg, output_dir, overrides)
    # Lightning (slow to import) only once a run starts: a bad config key or folder is reported without it
    import lightning as L

    L.seed_everything(cfg.seed, workers=True, verbose=False)
    # The data module validates criterion and task against the dataset before any work.
    datamodule: PreferenceDataModule = _instantiate(cfg.data)
    check_dataset_robot(cfg, datamodule.robot_name)
    robot = robots.load(datamodule.robot_name)
    with metric_keys(cfg.metric):  # the learner builds the metric: a refused option names metric.options.<name>
        learner = _instantiate(
            cfg.model,
            dof=robot.dof,
            continuous=robot.continuous.tolist(),
            joint_names=list(robot.joint_names),
            robot=robot.name,
        )
    trainer = _fit(L, cfg, learner, datamodule, output_dir)
    record = _record(cfg, robot, learner, datamodule, trainer.current_epoch, output_dir, overrides)
    # last: a folder with metrics.json holds a finished run, its checkpoint complete (and checksummed)
    write_atomic(output_dir / METRICS_FILE, lambda path: path.write_text(json.dumps(record, indent=2) + "\n"))
    _report(record)
    return record


def _fit_and_record_mixture(cfg: DictConfig, output_dir: Path, overrides: Sequence[str]) -> dict[str, Any]:
    """metric=mixture: EM over the cell's participants (`metriclearn.cli.mixture_run`), no Lightning loop."""
    dataset = PreferenceDataset(load_dataset(cfg.dataset.path), cfg.criterion, cfg.task)
    check_dataset_robot(cfg, dataset.robot_name)
    record = fit_and_write(cfg, dataset, output_dir, overrides)
    print_mixture_summary(record)
    return record


def _fit(L: Any, cfg: DictConfig, learner: Any, datamodule: PreferenceDataModule, output_dir: Path) -> Any:
    """The Lightning fit of `learner` to the data, with the configured logger and trainer; writes the checkpoint
    (atomically) and returns the trainer."""
    from metriclearn.cli.tensorboard_summary import TensorBoardSummary

    logger = instantiate(cfg.logger, save_dir=str(output_dir)) if cfg.get("logger") else False
    trainer_args = OmegaConf.to_container(cfg.trainer, resolve=True)
    if datamodule.val_dataset is None:
        trainer_args.setdefault("limit_val_batches", 0)  # no validation questions: skip the (empty) loop
    with _quiet_lightning():
        trainer = _trainer(
            L, trainer_args, logger=logger, callbacks=[TensorBoardSummary()], default_root_dir=str(output_dir)
        )
        trainer.fit(learner, datamodule=datamodule)
        write_atomic(output_dir / CHECKPOINT_FILE, lambda path: trainer.save_checkpoint(path, weights_only=True))
    return trainer


def _record(
    cfg: DictConfig,
    robot: robots.Robot,
    learner: Any,
    datamodule: PreferenceDataModule,
    epochs: int,
    output_dir: Path,
    overrides: Sequence[str],
) -> dict[str, Any]:
    """metrics.json's record of a fitted run: what was fitted, the KLs, the learned metric, the fit's diagnostics,
    the overrides and the checkpoint's SHA-256."""
    train = learner.evaluate(datamodule.train_dataset.batch())
    val = learner.evaluate(datamodule.val_dataset.batch()) if datamodule.val_dataset is not None else None
    with torch.no_grad():
        return {
            "robot": robot.name,
            "criterion": cfg.criterion,
            "task": cfg.task,
            "metric": cfg.metric.family,
            "normalization": cfg.metric.normalization,
            "metric_options": learner.hparams.metric_options,
            "dataset": str(cfg.dataset.path),
            "seed": cfg.seed,
            "n_questions": len(datamodule.train_questions) + len(datamodule.val_questions),
            "n_train": len(datamodule.train_questions),
            "n_val": len(datamodule.val_questions),
            **_kl_entries(train, val),
            **_likelihood_entries(learner.metric, datamodule),
            "joint_names": list(robot.joint_names),
            **_metric_entries(learner.metric, datamodule.train_dataset.batch()["start"]),
            "converged": learner.converged,
            "gradient_norm": learner.gradient_norm,
            "stationarity_residual": learner.stationarity_residual,
            "iterations": learner.iterations,
            "epochs": epochs,
            "hessian_condition_number": learner.hessian_condition_number,
            "warnings": list(learner.fit_warnings),
            "overrides": list(overrides),
            "checkpoint": CHECKPOINT_FILE,
            "checkpoint_sha256": file_sha256(output_dir / CHECKPOINT_FILE),
        }


def _kl_entries(train: dict[str, float], val: dict[str, float] | None) -> dict[str, float | None]:
    """The summed and mean KL of the learned and the Euclidean metric on the training questions, then on the
    validation questions (None without them)."""
    return {
        "kl_learned": train["kl"],
        "kl_euclidean": train["kl_euclidean"],
        "kl_learned_mean": train["kl_mean"],
        "kl_euclidean_mean": train["kl_euclidean_mean"],
        "val_kl_learned": val and val["kl"],
        "val_kl_euclidean": val and val["kl_euclidean"],
        "val_kl_learned_mean": val and val["kl_mean"],
        "val_kl_euclidean_mean": val and val["kl_euclidean_mean"],
    }


def _likelihood_entries(metric: Any, datamodule: PreferenceDataModule) -> dict[str, float | None]:
    """The log-likelihood of the training answers under the fitted metric with its own scale (`matrix()`: beta = 1
    with the paper's normalization, the fitted beta with ``free``), in all and in nats per answer, the number of
    answers, and the per-answer log-likelihood of the held-out answers (None without them)."""
    continuous = metric.continuous

    def score(dataset: Any) -> tuple[float, float, float]:
        batch = dataset.batch()
        if metric.conditional:  # one M per question: each question's answers as a batch of one question
            counts, start, choices = batch["counts"][:, None], batch["start"][:, None], batch["choices"][:, None]
            total = answer_log_likelihood(counts, metric.matrix(batch["start"]), start, choices, continuous).sum()
        else:
            total = answer_log_likelihood(
                batch["counts"], metric.matrix(), batch["start"], batch["choices"], continuous
            )
        answers = float(batch["counts"].sum())
        return total.item(), total.item() / answers, answers

    total, per_answer, answers = score(datamodule.train_dataset)
    val = datamodule.val_dataset
    return {
        "log_likelihood": total,
        "log_likelihood_per_answer": per_answer,
        "answers": answers,
        "val_log_likelihood_per_answer": score(val)[1] if val is not None else None,
    }


def _metric_entries(metric: Any, starts: torch.Tensor) -> dict[str, Any]:
    """The learned metric's M (d, d), costs, correlations, eigenvalues (ascending) and condition number; for a
    conditional metric (one M per start) those at the first training start, `starts` (n, d)[0], recorded as
    ``matrix_start``."""
    start = starts[0] if metric.conditional else None
    matrix = metric.matrix(start)
    eigenvalues = torch.linalg.eigvalsh(matrix)
    return {
        "matrix": matrix.tolist(),
        "costs": metric.costs(start).tolist(),
        "correlations": metric.correlations(start).tolist(),
        "eigenvalues": eigenvalues.tolist(),
        "condition_number": (eigenvalues[-1] / eigenvalues[0]).item(),
        **({"matrix_start": start.tolist()} if metric.conditional else {}),
    }


# the trainer keys that choose the hardware: named when Lightning's refusal names no key
_HARDWARE_KEYS = ("accelerator", "devices", "strategy")


def _trainer(L: Any, trainer_args: dict[str, Any], **fixed: Any) -> Any:
    """``L.Trainer(**trainer_args, **fixed)``; a ``trainer`` value that Lightning refuses is a MetricLearnError.

    The Trainer checks its arguments when it is built: an unknown accelerator or strategy, an
    accelerator or devices this machine lacks, a strategy's missing package. Its message says
    what it accepts; the error names the ``trainer`` keys it mentions (the hardware keys when it
    names none), e.g. ``trainer.accelerator='nonsense'; expected values lightning.Trainer accepts
    on this machine (You selected an invalid accelerator name: ...)``.
    """
    from lightning.fabric.utilities.exceptions import MisconfigurationException

    try:
        return L.Trainer(**trainer_args, **fixed)
    except MetricLearnError:
        raise
    except (ValueError, TypeError, ImportError, MisconfigurationException) as exc:
        reason = " ".join(str(exc).split())
        named = [key for key in trainer_args if key in reason.lower()] or [
            key for key in _HARDWARE_KEYS if key in trainer_args
        ]
        values = ", ".join(f"trainer.{key}={trainer_args[key]!r}" for key in named)
        raise MetricLearnError(
            f"{values}; expected values lightning.Trainer accepts on this machine ({reason})"
        ) from exc


def _report(record: dict[str, Any]) -> None:
    names = record["joint_names"]
    print(
        f"{record['robot']} {record['criterion']} {record['task']} {record['metric']}: "
        f"KL Euclidean {record['kl_euclidean']:.4f} -> learned {record['kl_learned']:.4f} "
        f"({record['n_train']} questions{'' if record['converged'] else ', NOT converged'})"
    )
    at = " at the first training start" if "matrix_start" in record else ""
    print(f"M{at} =\n{matrix_rows(names, record['matrix'])}")
    print("costs = " + " ".join(f"{n}={c:.4f}" for n, c in zip(names, record["costs"])))
    print(f"correlations =\n{matrix_rows(names, record['correlations'])}")
    for message in record["warnings"]:
        print(f"WARNING: {message}")


class RunDirectoryCallback(Callback):
    """Hydra callback (conf/config.yaml ``hydra.callbacks``): what must happen before Hydra writes into a run folder.

    A single run's config is checked and its folder claimed before Hydra writes ``.hydra/`` and
    its log there, so a refused run changes nothing in a folder that holds another; `run` takes
    the claim over. A sweep (``-m``) into a folder that already holds runs is refused before its
    first job, unless ``overwrite=true``; each job still claims its own folder.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        with command_line_errors():
            check_run_config(config)
            hold(
                claim(
                    str(OmegaConf.select(config, "hydra.run.dir")),
                    overwrite=config.overwrite,
                    resume=bool(config.get("resume", False)),
                )
            )

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        left = take_held(str(OmegaConf.select(config, "hydra.run.dir")))  # the job never ran to take it
        if left is not None:
            left.release()

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        with command_line_errors():
            sweep = Path(str(OmegaConf.select(config, "hydra.sweep.dir")))
            held = runs_under(sweep)
            if held and not config.overwrite:
                raise MetricLearnError(
                    f"sweep directory {str(sweep)!r} already holds {len(held)} run(s) (e.g. {str(held[0])!r}); "
                    "pass overwrite=true to replace them, or choose another hydra.sweep.dir"
                )


def _task(cfg: DictConfig) -> None:
    # here, not in hydra_job: Hydra names the job (and its log, train.log) after this function's module
    run_job(run, cfg)


def main() -> None:
    """Console script ``metriclearn-train``: Hydra's command line over the installed configs (metriclearn.conf)."""
    hydra_command("config", _task)


if __name__ == "__main__":
    main()
