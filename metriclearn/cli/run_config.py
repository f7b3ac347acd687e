"""`check_run_config`: the numeric and flag keys of a `metriclearn-train` / `metriclearn-evaluate` config, each against its valid range, and its dataset folder.

Hydra passes a command line's values through as typed (``seed=abc`` is text, ``seed=1.5`` a
float, ``solver.tolerance_grad=nan`` a NaN), so a run checks them all before it writes or fits anything,
and a bad one is one `MetricLearnError` naming the key, the value and the range. With
``metric=mixture`` the metric's own keys (`MIXTURE_KEYS`, conf/metric/mixture.yaml) are checked too:
an unknown or missing one by name, each option's range, the form of ``metric.components`` (its
entries, which need the robot's dof, when the run has loaded the dataset), and no held-out questions.

>>> check_run_config({"seed": -1})
Traceback (most recent call last):
    ...
metriclearn.errors.MetricLearnError: seed=-1; expected an integer in 0..4294967295 (the seeds Lightning's seed_everything accepts)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from metriclearn.errors import MetricLearnError

__all__ = ["MAX_SEED", "MIXTURE_KEYS", "RUN_CONFIG_RANGES", "check_run_config"]

# Lightning's seed_everything takes numpy's uint32 seeds (lightning.fabric.utilities.seed.max_seed_value)
MAX_SEED = int(np.iinfo(np.uint32).max)


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# key (dotted) -> (valid(value), the expected form); keys missing from the config are not checked
RUN_CONFIG_RANGES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "seed": (
        lambda v: _integer(v) and 0 <= v <= MAX_SEED,
        f"an integer in 0..{MAX_SEED} (the seeds Lightning's seed_everything accepts)",
    ),
    "threads": (
        lambda v: v is None or (_integer(v) and v >= 1),
        "an integer >= 1 (torch threads), or null for torch's default",
    ),
    "overwrite": (lambda v: isinstance(v, bool), "true or false"),
    "dataset.path": (
        lambda v: isinstance(v, (str, Path)) and Path(v).is_dir(),
        "an existing dataset folder (questions.csv, responses.csv, metadata.yaml), e.g. dataset=planar3_sim",
    ),
    "val_fraction": (lambda v: _number(v) and 0 <= v < 1, "a number in [0, 1)"),
    "folds": (lambda v: v is None or (_integer(v) and v >= 2), "an integer >= 2, or null for no cross-validation"),
    "fold": (lambda v: v is None or (_integer(v) and v >= 0), "an integer in 0..folds-1, or null"),
    "solver.tolerance_grad": (lambda v: _number(v) and v >= 0, "a finite number >= 0"),
    "solver.tolerance_change": (lambda v: _number(v) and v >= 0, "a finite number >= 0"),
    "solver.gradient_tolerance": (lambda v: _number(v) and v > 0, "a finite number > 0"),
    "trainer.max_epochs": (lambda v: _integer(v) and (v >= 1 or v == -1), "an integer >= 1, or -1 for no limit"),
    # metriclearn-evaluate (conf/evaluate.yaml, conf/evaluation/); evaluation.folds is checked against the questions
    "resume": (lambda v: isinstance(v, bool), "true or false"),
    "progress": (lambda v: isinstance(v, bool), "true or false"),
    "evaluation.replicates": (lambda v: _integer(v) and v >= 1, "an integer >= 1"),
    "evaluation.chunk": (lambda v: _integer(v) and v >= 1, "an integer >= 1 (replicates fitted as one batch)"),
    "evaluation.confidence": (lambda v: _number(v) and 0 < v < 1, "a number in (0, 1)"),
    "evaluation.paper_claims": (lambda v: isinstance(v, bool), "true or false"),
}


#: conf/metric/mixture.yaml's keys (``metric=mixture``), each checked when the metric's family is ``mixture``
MIXTURE_KEYS = ("family", "components", "restarts", "max_iter", "tolerance", "spread", "lapse", "options")
_MIXTURE_RANGES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "restarts": (lambda v: _integer(v) and v >= 1, "an integer >= 1 (seeded EM restarts)"),
    "max_iter": (lambda v: _integer(v) and v >= 1, "an integer >= 1 (EM iterations per restart)"),
    "tolerance": (lambda v: _number(v) and v > 0, "a finite number > 0 (on the log-likelihood's relative change)"),
    "spread": (lambda v: _number(v) and v >= 0, "a finite number >= 0 (the restarts' perturbation)"),
    "lapse": (lambda v: isinstance(v, bool), "true or false (whether each component's lapse is estimated)"),
    "options": (lambda v: isinstance(v, Mapping), "a mapping (the conditional components' family options)"),
}


def _components_form(value: Any) -> bool:
    """An int K >= 1, or a non-empty list of family names and mappings (each entry's content is parse_components')."""
    if _integer(value):
        return value >= 1
    return (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) > 0
        and all(isinstance(entry, (str, Mapping)) for entry in value)
    )


def _check_mixture(cfg: Mapping[str, Any]) -> None:
    """The keys of ``metric=mixture``: none unknown, each option in range, and the run's keys it cannot use."""
    metric = cfg["metric"]
    unknown = [key for key in metric if key not in MIXTURE_KEYS]
    if unknown:
        raise MetricLearnError(
            f"metric.{unknown[0]}={metric[unknown[0]]!r}: metric=mixture has no key {unknown[0]!r}; expected only "
            f"{', '.join(f'metric.{k}' for k in MIXTURE_KEYS)} (conf/metric/mixture.yaml)"
        )
    missing = [key for key in MIXTURE_KEYS if key not in metric]
    if missing:
        raise MetricLearnError(
            f"metric=mixture lacks metric.{missing[0]}; expected every key of conf/metric/mixture.yaml"
        )
    for key, (valid, expected) in _MIXTURE_RANGES.items():
        if not valid(metric[key]):
            raise MetricLearnError(f"metric.{key}={metric[key]!r}; expected {expected}")
    if not _components_form(metric["components"]):
        raise MetricLearnError(
            f"metric.components={_plain(metric['components'])!r}; expected an int K >= 1 or a non-empty list of "
            "family names (full, diagonal, euclidean, conditional) and pinned components such as {family: euclidean, beta: 0.0}"
        )
    held_out = [key for key in ("val_fraction", "folds") if cfg.get(key)]  # val_fraction > 0 or folds=k
    if held_out:
        raise MetricLearnError(
            f"{held_out[0]}={cfg[held_out[0]]!r} with metric=mixture; a mixture is fitted to every question of the "
            "cell (its held-out likelihood: metriclearn-evaluate evaluation=cv); expected val_fraction=0, folds=null"
        )


def _plain(value: Any) -> Any:
    """A config node as plain lists and dicts (for quoting), anything else as itself."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, Sequence) and not isinstance(value, str):
        return [_plain(v) for v in value]
    return value


def _lookup(cfg: Mapping[str, Any], key: str) -> tuple[bool, Any]:
    node: Any = cfg
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def check_run_config(cfg: Mapping[str, Any]) -> None:
    """MetricLearnError for the first key of `RUN_CONFIG_RANGES` whose value in `cfg` (a DictConfig or dict) is out of range."""
    for key, (valid, expected) in RUN_CONFIG_RANGES.items():
        present, value = _lookup(cfg, key)
        if present and not valid(value):
            raise MetricLearnError(f"{key}={value!r}; expected {expected}")
    present, family = _lookup(cfg, "metric.family")
    if present and family == "mixture":
        _check_mixture(cfg)
