"""metrics.json of a `metriclearn-train` run (`run_record`) and the summary it prints (`print_run_summary`).

The record holds what was fitted, the learned and Euclidean KL (training and validation
questions), the training answers' log-likelihood, the learned metric (M, costs, correlations,
eigenvalues), the fit's diagnostics, the overrides and the checkpoint's SHA-256 (docs/training.md,
"metrics.json").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig

from metriclearn import robots
from metriclearn.cli.mixture_run import matrix_rows
from metriclearn.learning.durable_files import file_sha256
from metriclearn.learning.run_directory import CHECKPOINT_FILE
from metriclearn.model.likelihood import answer_log_likelihood

if TYPE_CHECKING:
    from metriclearn.learning.lightning.datamodule import PreferenceDataModule

__all__ = ["print_run_summary", "run_record"]


def run_record(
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


def print_run_summary(record: dict[str, Any]) -> None:
    """The run's summary on stdout: the KLs, M (at the first training start for a conditional metric), the costs,
    the correlations and the fit's warnings."""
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
