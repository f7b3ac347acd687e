"""`metriclearn-train metric=mixture`: a mixture of metrics fitted by EM to one (criterion, task), and its run folder.

`fit_and_write` fits `metriclearn.learning.mixture.fit_mixture` with conf/metric/mixture.yaml's
keys and the run's ``seed`` to every participant's answers on the cell's questions (no Lightning
loop: EM is not gradient steps), then writes into the claimed run folder ``participants.csv``
(`MixtureFit.write_participants`), with ``logger=tensorboard`` the TensorBoard entries
(`metriclearn.cli.tensorboard_summary.mixture_summary`), and last ``metrics.json``: the keys that
identify a run as a single run writes them (robot, criterion, task, metric, normalization,
dataset, seed, n_questions, ..., overrides), the KL of the Euclidean metric and of the mixture's
predicted answer frequencies (sum_k pi_k sigma_k, the population it predicts) on the pooled
frequencies, `MixtureFit.record()` (per component M, beta, costs, correlations; the weights;
log-likelihood, per answer, BIC, convergence), and, where the dataset records who judged the
cell by the Euclidean metric, ``groups`` (`metriclearn.analysis.group_agreement`).

A mixture run has no ``metric.ckpt``: it has no single metric (``metrics.json``'s ``checkpoint``
is null, and `metriclearn.load_metric` refuses its folder, naming metrics.json's ``components``).
``participants_sha256`` lets a summary tell that participants.csv is this run's and whole.
`print_mixture_summary` prints the run's summary, in the style of a single run's (`matrix_rows`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from metriclearn import robots
from metriclearn.analysis.group_agreement import group_agreement
from metriclearn.cli.metric_keys import metric_key
from metriclearn.data import PreferenceDataset
from metriclearn.data.simulated_groups import GROUPS_KEY, euclidean_minded
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.reference_starts import reference_starts
from metriclearn.learning.durable_files import file_sha256, write_atomic, write_json
from metriclearn.learning.mixture import MixtureFit, fit_mixture, parse_components
from metriclearn.learning.run_directory import METRICS_FILE, PARTICIPANTS_FILE
from metriclearn.model.choice_model import choice_log_probabilities, kl_divergence, lapsed_log_probabilities
from metriclearn.model.metrics import Euclidean, MetricOptionError
from metriclearn.model.objective import per_question_kl

__all__ = ["OPTION_KEYS", "fit_and_write", "matrix_rows", "mixture_kl", "print_mixture_summary"]

#: conf/metric/mixture.yaml's keys that are `fit_mixture`'s options
OPTION_KEYS = ("restarts", "max_iter", "tolerance", "spread", "lapse")


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _components(cfg: DictConfig, dof: int) -> int | list:
    """metric.components as plain values, checked against the robot's dof and metric.options; an error names the
    key (metric.components..., metric.options.<name>)."""
    components, options = _plain(cfg.metric.components), _plain(cfg.metric.options)
    try:
        parse_components(components, dof, options=options)
    except MetricOptionError as exc:
        raise exc.keyed(metric_key(exc.option)) from None
    except MetricLearnError as exc:
        raise MetricLearnError(f"metric.{exc}") from None
    return components


def _recorded(dataset: PreferenceDataset) -> tuple[str, ...] | None:
    """The cell's Euclidean-minded ids, when the dataset records them (simulated data) and the run has one task."""
    truth = dataset.data.metadata.get("ground_truth") or {}
    if dataset.task is None or not isinstance(truth, dict) or GROUPS_KEY not in truth:
        return None
    return euclidean_minded(dataset.data, dataset.criterion, dataset.task)


def mixture_kl(fit: MixtureFit, batch: dict[str, torch.Tensor], continuous: Sequence[bool]) -> torch.Tensor:
    """Per-question KL (n,) of the pooled frequencies from the mixture's predicted ones, sum_k pi_k sigma_k(M_k), each
    sigma_k with its component's lapse (0: none); a conditional component's at each question's start."""
    matrices = fit.matrices if fit.matrices.ndim == 4 else fit.matrices.unsqueeze(-3)
    log_sigma = choice_log_probabilities(matrices, batch["start"], batch["choices"], continuous)
    log_sigma = lapsed_log_probabilities(
        log_sigma, torch.tensor([[c.lapse] for c in fit.components], dtype=torch.float64)
    )
    log_mixed = torch.logsumexp(fit.weights.log()[:, None, None] + log_sigma, dim=0)
    return kl_divergence(batch["probs"], log_mixed)


def _kl_entries(fit: MixtureFit, dataset: PreferenceDataset, robot: robots.Robot) -> dict[str, float]:
    batch = dataset.batch()
    continuous = robot.continuous.tolist()
    learned = mixture_kl(fit, batch, continuous)
    with torch.no_grad():
        euclidean = per_question_kl(Euclidean(robot.dof, continuous), batch)
    return {
        "kl_learned": learned.sum().item(),
        "kl_euclidean": euclidean.sum().item(),
        "kl_learned_mean": learned.mean().item(),
        "kl_euclidean_mean": euclidean.mean().item(),
    }


def _at_starts(record: dict[str, Any], fit: MixtureFit, robot: robots.Robot) -> dict[str, Any]:
    """`record` with each conditional component's ``matrices_at_starts``: its M at the reference starts by label
    (`metriclearn.evaluation.reference_starts`, as cv.json reports a conditional model's)."""
    for entry, component in zip(record["components"], fit.components):
        if component.start_metric is not None:
            starts = reference_starts(robot, component.start_metric.joints)
            with torch.no_grad():
                entry["matrices_at_starts"] = {
                    label: component.start_metric.matrix(start).tolist() for label, start in starts.items()
                }
    return record


def _warnings(cfg: DictConfig, fit: MixtureFit) -> list[str]:
    if fit.converged:
        return []
    return [
        f"EM stopped after metric.max_iter={cfg.metric.max_iter} iterations with the log-likelihood's relative change "
        f"above metric.tolerance={cfg.metric.tolerance}: not converged; raise metric.max_iter"
    ]


def _record(
    cfg: DictConfig,
    robot: robots.Robot,
    dataset: PreferenceDataset,
    fit: MixtureFit,
    components: int | list,
    overrides: Sequence[str],
    output_dir: Path,
) -> dict[str, Any]:
    """metrics.json's record of a mixture run, participants.csv already written (module doc)."""
    recorded = _recorded(dataset)
    return {
        "robot": robot.name,
        "criterion": cfg.criterion,
        "task": cfg.task,
        "metric": "mixture",
        "normalization": "free",  # every component's scale, its beta, is fitted
        "components_spec": components,
        "mixture_options": {key: cfg.metric[key] for key in OPTION_KEYS},
        "options": _plain(cfg.metric.options),
        "dataset": str(cfg.dataset.path),
        "seed": cfg.seed,
        "n_questions": len(dataset),
        "n_train": len(dataset),
        "n_val": 0,
        **_kl_entries(fit, dataset, robot),
        "joint_names": list(robot.joint_names),
        **_at_starts(fit.record(), fit, robot),
        "groups": None if recorded is None else group_agreement(fit, recorded),
        "warnings": _warnings(cfg, fit),
        "overrides": list(overrides),
        "checkpoint": None,
        "participants_file": PARTICIPANTS_FILE,
        "participants_sha256": file_sha256(output_dir / PARTICIPANTS_FILE),
    }


def fit_and_write(
    cfg: DictConfig, dataset: PreferenceDataset, output_dir: Path, overrides: Sequence[str]
) -> dict[str, Any]:
    """Fit the configured mixture to `dataset` and write the run folder `output_dir` (module doc); the record."""
    robot = robots.load(dataset.robot_name)
    components = _components(cfg, robot.dof)
    options = {key: cfg.metric[key] for key in OPTION_KEYS}
    try:
        fit = fit_mixture(dataset, components, seed=cfg.seed, options=_plain(cfg.metric.options), **options)
    except MetricLearnError as exc:  # too many components for the cell's participants
        raise MetricLearnError(f"metric.{exc}" if str(exc).startswith("components") else str(exc)) from None
    write_atomic(output_dir / PARTICIPANTS_FILE, fit.write_participants)
    record = _record(cfg, robot, dataset, fit, components, overrides, output_dir)
    if cfg.get("logger"):
        from metriclearn.cli.tensorboard_summary import mixture_summary  # Lightning's logger: only when asked for

        mixture_summary(instantiate(cfg.logger, save_dir=str(output_dir)), fit, record, _recorded(dataset))
    write_json(output_dir / METRICS_FILE, record)
    return record


def matrix_rows(names: Sequence[str], matrix: list[list[float]]) -> str:
    """A d x d matrix printed one joint per row, each row named."""
    width = max(len(n) for n in names)
    return "\n".join(f"  {name:>{width}}  " + " ".join(f"{x:8.4f}" for x in row) for name, row in zip(names, matrix))


def print_mixture_summary(record: dict[str, Any]) -> None:
    """A mixture run's summary: the single model's first line, the likelihood, each component's weight and beta,
    the free components' M / beta and correlations, the agreement with the recorded groups."""
    names, labels = record["joint_names"], [c["label"] for c in record["components"]]
    print(
        f"{record['robot']} {record['criterion']} {record['task']} mixture ({', '.join(labels)}): "
        f"KL Euclidean {record['kl_euclidean']:.4f} -> learned {record['kl_learned']:.4f} "
        f"({record['n_train']} questions, {record['participants']:g} participants"
        f"{'' if record['converged'] else ', NOT converged'})"
    )
    print(
        f"log-likelihood per answer {record['log_likelihood_per_answer']:.4f} ({record['answers']:g} answers), "
        f"BIC {record['bic']:.2f}, {record['iterations']} EM iterations"
    )
    for k, component in enumerate(record["components"], start=1):
        lapse = f", lapse {component['lapse']:.4f}" if record["lapse"] else ""
        print(
            f"component {k} {component['label']}: weight {component['weight']:.4f}, beta {component['beta']:.4f}{lapse}"
        )
    for k, component in enumerate(record["components"], start=1):
        if not component["pinned"] and component["family"] != "euclidean":
            mean = " (M the mean of M(q_s) over the questions' starts)" if "question_matrices" in component else ""
            unit = "M / ||M||_F" if mean else "M / beta"
            print(f"component {k} {unit}{mean} =\n{matrix_rows(names, component['unit_matrix'])}")
            correlations = matrix_rows(names, component["correlations"])
            print(f"component {k} correlations{mean and ' (of that mean)'} =\n{correlations}")
            for label, matrix in component.get("matrices_at_starts", {}).items():
                print(f"component {k} M at {label} =\n{matrix_rows(names, matrix)}")
    groups = record["groups"]
    if groups is not None:
        print(
            f"recorded groups: {groups['agreement']:.3f} of {groups['participants']} participants classed as recorded; "
            f"Euclidean share {groups['euclidean_share_estimated']:.3f} estimated, "
            f"{groups['euclidean_share_recorded']:.3f} recorded"
        )
    for message in record["warnings"]:
        print(f"WARNING: {message}")
