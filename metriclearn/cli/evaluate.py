"""Hydra entry point: ``metriclearn-evaluate`` / ``python -m metriclearn.cli.evaluate`` measures a metric model honestly.

Over the same ``conf/`` as `metriclearn-train` (conf/evaluate.yaml adds the ``evaluation``
group): the dataset, metric, criterion and task select what is evaluated, and
``evaluation=cv|bootstrap|recovery`` how (`metriclearn.cli.evaluation_runs.EVALUATIONS`). Each run claims
its run directory as a training run does (`metriclearn.learning.run_directory`; ``resume=true`` goes on
from an interrupted bootstrap's appended replicates), writes its evaluation's files there, and
last ``metrics.json``: what was evaluated, the evaluation's summary (held-out and training KL
per method; intervals and claim probabilities) and the overrides. With the TensorBoard logger
(the default) the summary and figures also go to ``tensorboard/``. A `MetricLearnError` ends the
command with its message on one line, exit code 2.

    metriclearn-evaluate evaluation=cv evaluation.folds=loqo
    metriclearn-evaluate evaluation=bootstrap dataset=jaco7_sim metric=diagonal task=expansion
    metriclearn-evaluate evaluation=recovery evaluation.replicates=50
    metriclearn-evaluate -m evaluation=cv metric=diagonal,full criterion=naturalness,similarity,closeness,predictability \\
        task=contraction,expansion hydra/launcher=joblib

>>> from hydra import compose, initialize_config_module
>>> from metriclearn.cli.config_overrides import CONFIG_PACKAGE
>>> with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
...     cfg = compose("evaluate", overrides=["evaluation=bootstrap"])
>>> cfg.evaluation.name, cfg.evaluation.replicates, cfg.metric.family
('bootstrap', 1000, 'full')
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from metriclearn.cli.evaluation_runs import EVALUATIONS
from metriclearn.cli.hydra_job import hydra_command, run_job
from metriclearn.cli.metric_keys import metric_keys
from metriclearn.cli.mixture_runs import evaluated_family, runner
from metriclearn.cli.run_config import check_run_config
from metriclearn.cli.train import check_dataset_robot
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.durable_files import write_json
from metriclearn.learning.run_directory import METRICS_FILE, claim, take_held
from metriclearn.projection.threads import torch_threads

__all__ = ["main", "run"]


def _settings(cfg: DictConfig) -> dict[str, Any]:
    if "evaluation" not in cfg or not isinstance(cfg.evaluation, DictConfig) or "name" not in cfg.evaluation:
        raise MetricLearnError(
            f"no evaluation chosen; expected evaluation=one of {sorted(EVALUATIONS)} (conf/evaluation/)"
        )
    settings = OmegaConf.to_container(cfg.evaluation, resolve=True)
    if settings["name"] not in EVALUATIONS:
        raise MetricLearnError(f"evaluation.name={settings['name']!r}; expected one of {sorted(EVALUATIONS)}")
    return settings


def run(cfg: DictConfig, output_dir: str | Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Run the configured evaluation, write its files and then metrics.json into output_dir, return the record."""
    check_run_config(cfg)
    settings = _settings(cfg)
    run_claim = take_held(output_dir) or claim(output_dir, overwrite=cfg.overwrite, resume=cfg.resume)
    try:
        with torch_threads(cfg.threads):
            return _evaluate(cfg, settings, run_claim.folder, overrides)
    finally:
        run_claim.release()


def _evaluate(cfg: DictConfig, settings: dict[str, Any], folder: Path, overrides: Sequence[str]) -> dict[str, Any]:
    family, normalization, options = evaluated_family(cfg, settings)
    with metric_keys():  # the model's metric is built with the data: a refused option names its key
        data = EvaluationData.load(cfg.dataset.path, cfg.criterion, cfg.task, family, normalization, options)
    check_dataset_robot(cfg, data.robot.name)
    writer = None
    if cfg.get("logger"):
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(folder / "tensorboard"))
    try:
        summary = runner(settings)(data, settings, folder, cfg.seed, cfg.progress, writer)
    finally:
        if writer is not None:
            writer.close()
    record: dict[str, Any] = {
        "evaluation": settings["name"],
        "robot": data.robot.name,
        "criterion": data.criterion,
        "task": data.task,
        "metric": cfg.metric.family,
        "normalization": data.model.normalization,
        "metric_options": options,
        "dataset": str(cfg.dataset.path),
        "seed": cfg.seed,
        "n_questions": len(data.question_ids),
        "n_participants": len(data.participant_ids),
        "joint_names": data.joint_names,
        "settings": settings,
        **summary,
        "overrides": list(overrides),
    }
    # last: a folder with metrics.json holds a finished evaluation
    write_json(folder / METRICS_FILE, record)
    _report(record)
    return record


def _report(record: dict[str, Any]) -> None:
    """The evaluation's summary on stdout (`_REPORTS` by evaluation), then a warning when a fit did not converge."""
    head = f"{record['robot']} {record['criterion']} {record['task']} {record['metric']} {record['evaluation']}"
    if record["evaluation"] == "cv" and record["folds"] == "participants":
        _report_participant_cv(head, record)
    elif record["evaluation"] == "bootstrap" and "components" in record:
        _report_mixture_bootstrap(head, record)
    else:
        _REPORTS[record["evaluation"]](head, record)
    if record.get("converged") is False or record.get("converged_share", 1.0) < 1.0:
        print("WARNING: not every fit converged (metrics.json: converged / converged_share)")


def _report_cv(head: str, record: dict[str, Any]) -> None:
    methods = [
        m
        for m in ("learned", "fair_euclidean", "euclidean", "chance", "truth", "population_metric")
        if f"kl_heldout_{m}" in record
    ]
    print(f"{head} ({record['n_folds']} folds, {record['n_questions']} questions): summed KL train / held-out")
    for m in methods:
        print(f"  {m:>17}  {record[f'kl_train_{m}']:9.4f} / {record[f'kl_heldout_{m}']:9.4f}")
    print(
        f"  held-out gap Euclidean - learned {record['kl_gap_heldout']:.4f} (se {record['kl_gap_heldout_se']:.4f}), "
        f"fair Euclidean - learned {record['kl_gap_heldout_fair']:.4f} (se {record['kl_gap_heldout_fair_se']:.4f})"
    )


def _report_recovery(head: str, record: dict[str, Any]) -> None:
    print(f"{head}: recovery of the planted metric, {record['cells']} cells (recovery.csv, recovery.png)")
    if record.get("components") is not None:
        print(f"  mixture {record['components']}: its free metric scored, beside {record['families'][1:]}")
    for row in record["participants_needed"] or []:
        reached = (
            f"{row['participants']} participants"
            if row["participants"] is not None
            else f"not reached with up to {row['largest_in_grid']} participants"
        )
        print(
            f"  {row['family']:>8}: alignment {row['threshold']:g} at {record['at_questions']} questions "
            f"in 97.5% of studies: {reached}"
        )
    for row in record.get("reached") or []:
        print(
            f"  {row['family']:>8}, {row['participants']:>5} participants: share of studies at alignment >= 0.95 "
            f"{row['reached_0.95']:.2f}, >= 0.99 {row['reached_0.99']:.2f}"
        )


def _report_intervals(record: dict[str, Any]) -> None:
    for row in record["intervals"]:
        print(f"  {row['quantity']:>28}  {row['estimate']:9.4f}  [{row['lower']:9.4f}, {row['upper']:9.4f}]")


def _report_mixture_bootstrap(head: str, record: dict[str, Any]) -> None:
    components = ", ".join(record["components"])
    print(f"{head} mixture [{components}]: {record['replicates']} participant bootstrap replicates, labels matched")
    _report_intervals(record)


def _report_bootstrap(head: str, record: dict[str, Any]) -> None:
    print(f"{head}: {record['replicates']} participant bootstrap replicates, {record['confidence']:.0%} intervals")
    _report_intervals(record)
    for row in record["claims"]:
        print(f"  P({row['claim']}) = {row['probability']:.3f}")


#: the printed summary of each single-model evaluation (a mixture's and the participant cv's: `_report`)
_REPORTS = {"cv": _report_cv, "recovery": _report_recovery, "bootstrap": _report_bootstrap}


def _report_participant_cv(head: str, record: dict[str, Any]) -> None:
    print(
        f"{head} ({record['n_folds']} folds of {record['n_participants']} participants): held-out log-likelihood "
        "per answer (nats), BIC of the fit on every participant"
    )
    for name in record["models"]:
        mark = "  <- chosen" if name == record["chosen_model"] else ""
        print(
            f"  {name:>17}  {record[f'll_heldout_per_answer_{name}']:9.4f}  BIC {record[f'bic_{name}']:10.2f}  "
            f"({record[f'parameters_{name}']} parameters){mark}"
        )
    if "ll_heldout_per_answer_truth" in record:
        print(f"  {'truth':>17}  {record['ll_heldout_per_answer_truth']:9.4f}  (the simulation's own answer model)")
    print(
        f"  chosen by held-out likelihood (the simplest within one standard error of the best, "
        f"{record['best_heldout_model']}): {record['chosen_model']}; by BIC: {record['chosen_by_bic']}"
    )


def _task(cfg: DictConfig) -> None:
    # here, not in hydra_job: Hydra names the job (and its log, evaluate.log) after this function's module
    run_job(run, cfg)


def main() -> None:
    """Console script ``metriclearn-evaluate``: Hydra's command line over the installed configs (metriclearn.conf)."""
    hydra_command("evaluate", _task)


if __name__ == "__main__":
    main()
