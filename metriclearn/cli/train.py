"""Hydra entry point: ``metriclearn-train`` / ``python -m metriclearn.cli.train`` fits one metric per run.

Each run loads the configured dataset (its robot comes from metadata.yaml), fits a
`MetricLearner` to one (criterion, task) and writes into its Hydra output directory:
``metric.ckpt`` (load with `metriclearn.load_metric`), with the TensorBoard logger
``tensorboard/``, and last ``metrics.json`` (learned and Euclidean KL, M, costs, correlations,
overrides, the checkpoint's SHA-256, the training answers' log-likelihood per answer, ...:
`metriclearn.cli.train_record`). The learner and the data module are built from their config
groups (``model``, ``data``: Hydra's ``instantiate`` of a ``_target_``), the robot's dof, joints
and name added from the dataset; Lightning fits them (`metriclearn.cli.lightning_fit`). The configs (the repository's top-level ``conf/``) and the shipped
datasets (``datasets/``) are installed as the packages ``metriclearn.conf`` and
``metriclearn.datasets`` and found through importlib.resources, so the command works from any
working directory, in an editable install or not.

``metric=mixture`` (conf/metric/mixture.yaml) fits a mixture of metrics by EM instead, with no
Lightning loop (`metriclearn.cli.mixture_run`): ``participants.csv``, TensorBoard's component
tiles and responsibilities, and ``metrics.json``; no checkpoint.

Runs cannot mix (`metriclearn.learning.run_directory`): a run claims its folder before it writes into it
and refuses one that holds a finished, killed or running run unless ``overwrite=true``; for
the command line, `RunDirectoryCallback` (`metriclearn.cli.run_directory_callback`,
conf/config.yaml's ``hydra.callbacks``) claims it before Hydra writes ``.hydra/`` there. The checkpoint and metrics.json are written atomically.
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

from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from metriclearn import robots
from metriclearn.cli.config_overrides import CONFIG_PACKAGE
from metriclearn.cli.hydra_job import hydra_command, run_job
from metriclearn.cli.lightning_fit import fit_with_lightning
from metriclearn.cli.metric_keys import metric_keys
from metriclearn.cli.mixture_run import fit_and_write, print_mixture_summary
from metriclearn.cli.run_config import check_run_config
from metriclearn.cli.run_directory_callback import RunDirectoryCallback
from metriclearn.cli.train_record import print_run_summary, run_record
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError, command_line_errors
from metriclearn.learning.durable_files import write_json
from metriclearn.learning.run_directory import (
    CHECKPOINT_FILE,
    METRICS_FILE,
    claim,
    job_folder_name,
    take_held,
)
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
    with metric_keys():  # the learner builds the metric: a refused option names metric.options.<name>
        learner = _instantiate(
            cfg.model,
            dof=robot.dof,
            continuous=robot.continuous.tolist(),
            joint_names=list(robot.joint_names),
            robot=robot.name,
        )
    trainer = fit_with_lightning(L, cfg, learner, datamodule, output_dir)
    record = run_record(cfg, robot, learner, datamodule, trainer.current_epoch, output_dir, overrides)
    # last: a folder with metrics.json holds a finished run, its checkpoint complete (and checksummed)
    write_json(output_dir / METRICS_FILE, record)
    print_run_summary(record)
    return record


def _fit_and_record_mixture(cfg: DictConfig, output_dir: Path, overrides: Sequence[str]) -> dict[str, Any]:
    """metric=mixture: EM over the cell's participants (`metriclearn.cli.mixture_run`), no Lightning loop."""
    dataset = PreferenceDataset(load_dataset(cfg.dataset.path), cfg.criterion, cfg.task)
    check_dataset_robot(cfg, dataset.robot_name)
    record = fit_and_write(cfg, dataset, output_dir, overrides)
    print_mixture_summary(record)
    return record


def _task(cfg: DictConfig) -> None:
    # here, not in hydra_job: Hydra names the job (and its log, train.log) after this function's module
    run_job(run, cfg)


def main() -> None:
    """Console script ``metriclearn-train``: Hydra's command line over the installed configs (metriclearn.conf)."""
    hydra_command("config", _task)


if __name__ == "__main__":
    main()
