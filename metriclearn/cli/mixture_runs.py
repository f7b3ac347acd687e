"""The evaluations of `metriclearn-evaluate` that model participants in groups, and which runner a config picks.

- ``evaluation=cv evaluation.folds=participants`` (`run_participant_cv`): leave-participants-out
  folds, every candidate model (`metriclearn.evaluation.participant_cv.candidates`, or
  ``evaluation.models``) scored by the held-out participants' log-likelihood per answer; the
  chosen model, BIC beside it; writes ``cv.json``.
- ``evaluation=bootstrap evaluation.components=[...]`` (`run_mixture_bootstrap`): the participant
  bootstrap of a mixture (`metriclearn.evaluation.mixture_bootstrap`); writes ``bootstrap.json``,
  ``replicates.csv`` (appended, resumable as the single model's), ``intervals.csv``, ``intervals.png``
  (each component's weight, beta, entries, costs and correlations with their intervals).

`runner(settings)` is the runner of a config: these, or `EVALUATIONS[settings["name"]]`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig, OmegaConf

from metriclearn.cli.bootstrap_replicates import append_replicates
from metriclearn.cli.bootstrap_run import check_participants, write_interval_figure
from metriclearn.cli.evaluation_runs import EVALUATIONS
from metriclearn.cli.recovery_run import mixture_lapse
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.bootstrap import percentile_intervals
from metriclearn.evaluation.heldout import is_conditional
from metriclearn.evaluation.mixture_bootstrap import MixtureBootstrap
from metriclearn.evaluation.mixture_recovery import MIXTURE
from metriclearn.evaluation.model_fits import AUTO
from metriclearn.evaluation.participant_cv import ParticipantCrossValidation, candidates, participant_cross_validate
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.durable_files import write_atomic, write_json
from metriclearn.learning.mixture import MixtureData, fit_mixture, parse_components

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

__all__ = ["evaluated_family", "mixture_data", "run_mixture_bootstrap", "run_participant_cv", "runner"]


def mixture_data(data: EvaluationData) -> MixtureData:
    """The participants of `data` with answers on its questions, each once."""
    keep = (data.participant_counts.sum((1, 2)) > 0).nonzero().flatten().tolist()
    return MixtureData(
        data.start,
        data.choices,
        data.participant_counts[keep],
        torch.ones(len(keep), dtype=torch.float64),
        tuple(data.participant_ids[p] for p in keep),
        tuple(bool(c) for c in data.model.continuous),
    )


def _restarts(settings: Mapping[str, Any]) -> int:
    restarts = settings.get("restarts", 4)
    if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 1:
        raise MetricLearnError(f"evaluation.restarts={restarts!r}; expected an integer >= 1 (EM restarts per fit)")
    return restarts


def _chosen_models(data: EvaluationData, settings: Mapping[str, Any]) -> list:
    """`evaluation.models` (none given: every candidate; a conditional family with ``strength=auto``, whose strength
    no mixture component can choose, the single models, and a mixture named is refused before any fit)."""
    offered = {c.name: c for c in candidates(data.model.family)}
    auto = data.model.conditional and data.model.options.get("strength") == AUTO
    names = settings.get("models") or [c.name for c in offered.values() if not (auto and c.components is not None)]
    if not isinstance(names, (list, tuple)) or any(name not in offered for name in names):
        raise MetricLearnError(f"evaluation.models={names!r}; expected a list of some of {list(offered)}")
    lapse = mixture_lapse(settings)  # the free single model with a lapse is a mixture of one
    mixtures = [n for n in names if offered[n].components is not None or (lapse and offered[n].normalization == "free")]
    if auto and mixtures:
        raise MetricLearnError(
            f"evaluation.models={list(names)!r} (evaluation.lapse={lapse}) with "
            f"metric.options.strength=auto: the mixtures {mixtures} need a numeric strength (a mixture component "
            "cannot choose its own); give metric.options.strength a number, or evaluation.models=[paper, free] "
            "without evaluation.lapse"
        )
    return [offered[name] for name in dict.fromkeys(names)]


def run_participant_cv(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """Leave-participants-out held-out log-likelihood per answer of every model; writes cv.json."""
    models = _chosen_models(data, settings)
    participants = mixture_data(data)
    lapse = mixture_lapse(settings)
    result = participant_cross_validate(
        participants,
        models,
        data.model.family,
        settings.get("participant_folds", 5),
        seed,
        _restarts(settings),
        lapse,
        data.model.options,
    )
    names = [c.name for c in models]
    summary = _participant_cv_summary(result, names, lapse, participants, data.truth)
    record = {
        **summary,
        "participant_ids": list(participants.participant_ids),
        "fold_participants": [
            [participants.participant_ids[p] for p in (result.fold == k).nonzero().flatten().tolist()]
            for k in range(summary["n_folds"])
        ],
        "heldout_ll_per_participant": {name: result.heldout[name].tolist() for name in names},
        "fits_on_all": {
            name: {"weights": fit.log_weights.exp().tolist(), "matrices": fit.matrices.tolist()}
            for name, fit in result.full.items()
        },
    }
    write_json(folder / "cv.json", record)
    if writer is not None:
        writer.add_scalars(
            "cv/ll_heldout_per_answer", {name: summary[f"ll_heldout_per_answer_{name}"] for name in names}, 0
        )
    return summary


def _participant_cv_summary(
    result: ParticipantCrossValidation,
    names: list[str],
    lapse: bool,
    participants: MixtureData,
    truth: torch.Tensor | None,
) -> dict[str, Any]:
    """metrics.json's summary of a participant cv: per model its held-out log-likelihood per answer (and standard
    error), BIC and parameter count; the simulation's own answer model's (`truth` (n, m), simulated data only); the
    choices."""
    summary: dict[str, Any] = {
        "folds": "participants",
        "n_folds": int(result.fold.max()) + 1,
        "models": names,
        "lapse": lapse,
    }
    summary |= {f"ll_heldout_per_answer_{name}": result.per_answer(name) for name in names}
    if truth is not None:  # the simulation's own answer model, nothing fitted: a reference, not a candidate
        summary["ll_heldout_per_answer_truth"] = float(
            (participants.counts.sum(0) * truth.log()).sum() / result.answers.sum()
        )
    summary |= {f"ll_heldout_se_{name}": result.standard_error(name) for name in names}
    summary |= {f"bic_{name}": result.bic(name) for name in names}
    summary |= {f"parameters_{name}": result.full[name].parameters for name in names}
    return summary | {
        "chosen_model": result.chosen,
        "best_heldout_model": result.best,
        "chosen_by_bic": result.chosen_by_bic,
        "converged": all(result.converged.values()),
    }


def _components(settings: Mapping[str, Any]) -> list | int:
    components = settings["components"]
    if settings.get("claims"):
        raise MetricLearnError(
            f"evaluation.claims={settings['claims']!r} with evaluation.components={components!r}: claims are checked "
            "for a single model only; drop the claims or the components"
        )
    return components


def run_mixture_bootstrap(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """The participant bootstrap of the mixture `evaluation.components`; writes bootstrap.json, replicates.csv
    (appended as chunks end), intervals.csv, intervals.png."""
    components = _components(settings)
    check_participants(data)
    participants = mixture_data(data)
    family, options = data.model.family, dict(data.model.options) if data.model.conditional else None
    specs = parse_components(components, data.robot.dof, family, options)
    restarts, lapse = _restarts(settings), mixture_lapse(settings)
    fit = fit_mixture(participants, components, family, seed=seed, restarts=restarts, lapse=lapse, options=options)
    bootstrap = MixtureBootstrap(participants, specs, fit, data.joint_names)
    identity = {
        "dataset": str(data.path),
        "dataset_sha256": data.dataset_sha256,
        "criterion": data.criterion,
        "task": data.task,
        "metric": data.model.family,
        "components": [c.label for c in specs],
        "restarts": restarts,
        "lapse": lapse,
        "seed": seed,
    }
    total = settings["replicates"]
    replicates = append_replicates(
        folder / "replicates.csv",
        identity,
        total,
        settings["chunk"],
        progress,
        partial(bootstrap.rows, seed=seed),
    )
    intervals = percentile_intervals(bootstrap.estimates(), replicates, settings["confidence"])
    write_atomic(folder / "intervals.csv", lambda p: intervals.to_csv(p, index=False))
    title = (
        f"{data.robot.name} {data.criterion} {data.task or 'both tasks'} mixture [{', '.join(c.label for c in specs)}]\n"
        f"{total} participant bootstrap replicates, labels matched"
    )
    write_interval_figure(folder, intervals, title, writer, [c.family for c in specs])
    return {
        "replicates": total,
        "components": [c.label for c in specs],
        "lapse": lapse,
        "confidence": settings["confidence"],
        "mixture": fit.record(),
        "converged_share": float(replicates["converged"].mean()),
        "intervals": intervals.to_dict(orient="records"),
        "claims": [],
    }


def evaluated_family(cfg: DictConfig, settings: dict[str, Any]) -> tuple[str, str, dict[str, Any]]:
    """The run's single-model family, normalization and options; with ``metric=mixture``, the evaluation of its
    components (which `settings` then names, for the bootstrap) and its free family, in the paper's normalization.

    ``metric=mixture`` evaluates by participants: ``evaluation=cv`` needs ``evaluation.folds=participants`` and
    ``evaluation=bootstrap`` resamples the mixture (``metric.components``, ``metric.restarts``, unless the
    evaluation names its own ``components``); ``evaluation=recovery`` fits every simulated study by the
    mixture (``metric.components`` unless ``evaluation.components`` names others; the evaluation's
    ``restarts``), first among the evaluation's families, whose single models are shown beside it
    (none given: the mixture's free family). In each, ``evaluation.lapse: null`` takes ``metric.lapse``. With a
    conditional component the free family is ``conditional`` with ``metric.options`` (its mixtures' conditional
    components take them too); a recovery, which plants a constant metric, refuses it.
    """
    metric = cfg.metric
    if metric.family != "mixture":
        return metric.family, metric.normalization, OmegaConf.to_container(metric.options, resolve=True) or {}
    name = settings["name"]
    if name == "cv" and settings.get("folds") != "participants":
        raise MetricLearnError(
            f"metric=mixture with evaluation=cv evaluation.folds={settings.get('folds')!r}: a mixture is scored on "
            "held-out participants; expected evaluation.folds=participants"
        )
    if settings.get("lapse") is None:
        settings["lapse"] = metric.get("lapse", False)
    node = metric.components
    components = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
    if name == "bootstrap" and settings.get("components") is None:
        settings["components"], settings["restarts"] = components, metric.restarts
    free = [c for c in (components if isinstance(components, list) else ["full"]) if isinstance(c, str)]
    family = next((c for c in free if c != "euclidean"), "full")
    if is_conditional(family):
        if name == "recovery":
            raise MetricLearnError(
                f"metric=mixture with metric.components={components!r} and evaluation=recovery: a recovery plants one "
                "constant metric and fits constant families; evaluate a conditional component by evaluation=cv "
                "evaluation.folds=participants or evaluation=bootstrap"
            )
        return family, "frobenius", OmegaConf.to_container(metric.options, resolve=True) or {}
    if name == "recovery":
        if settings.get("components") is None:
            settings["components"] = components
        singles = [f for f in settings.get("families") or [family] if f != MIXTURE]
        settings["families"] = [MIXTURE, *singles]
    return family, "frobenius", {}


def runner(settings: Mapping[str, Any]) -> Callable[..., dict[str, Any]]:
    """The runner of an evaluation config: the participant folds' and the mixture bootstrap's, or `EVALUATIONS`'."""
    if settings["name"] == "cv" and settings.get("folds") == "participants":
        return run_participant_cv
    if settings["name"] == "bootstrap" and settings.get("components") is not None:
        return run_mixture_bootstrap
    return EVALUATIONS[settings["name"]]
