"""The command line's overrides checked before Hydra runs, so that a wrong one is one line and exit code 2.

Hydra reports a bad override (``metric=nosuch``, ``nosuchkey=1``, ``criterion=[``) over several
lines with exit code 1, after its job machinery has started. `check_overrides` composes the config
with the overrides first, every value of a sweep (``criterion=a,b``) in turn, and turns the first
failure into one `MetricLearnError` naming the override, and for a config group its choices.
A key of an earlier version (`RETIRED_KEYS`: the ``optimizer`` keys of the L-BFGS and Adam fits)
is refused by name with what replaced it, added (``+optimizer.lr=1``) or not. Command lines that
use Hydra's own flags (``--cfg``, ``--help``, ``-cd``, ...) are left to Hydra.

>>> check_overrides("config", ["metric=nosuch"])  # doctest: +ELLIPSIS
Traceback (most recent call last):
  ...
metriclearn.errors.MetricLearnError: metric=nosuch: group 'metric' has no choice 'nosuch'; expected one of conditional, diagonal, euclidean, full, mixture...
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra import compose, initialize_config_module
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException, OverrideParseException
from omegaconf.errors import OmegaConfBaseException

from metriclearn.errors import MetricLearnError

__all__ = ["RETIRED_KEYS", "check_overrides"]

CONFIG_PACKAGE = "metriclearn.conf"
#: Hydra's flags that need no config check (a multirun composes the same config as a run).
MULTIRUN_FLAGS = ("-m", "--multirun")
#: Keys of earlier versions and why each is gone: the fits are Levenberg-Marquardt's, its keys under ``solver``.
RETIRED_KEYS = {
    "optimizer": "the optimizer group is gone",
    "optimizer.name": "there is one solver, no optimiser to choose",
    "optimizer.lr": "the solver damps its own steps: no learning rate",
    "optimizer.history_size": "the solver keeps no L-BFGS memory",
    "optimizer.max_iter": "each training step is one solver iteration: trainer.max_epochs bounds them",
    "optimizer.tolerance_grad": "it is solver.tolerance_grad now",
    "optimizer.tolerance_change": "it is solver.tolerance_change now, relative to max(1, |loss|)",
    "optimizer.gradient_tolerance": "it is solver.gradient_tolerance now",
}
SOLVER_KEYS = ("solver.tolerance_grad", "solver.tolerance_change", "solver.gradient_tolerance", "trainer.max_epochs")


def _first_line(exc: Exception) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[0] if lines else type(exc).__name__


def _variants(overrides: Sequence[str]) -> list[list[str]]:
    """Override lists that together try every value of each sweep once (the other overrides at their first value)."""
    values = []
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        if not override.is_sweep_override():
            values.append([override.input_line])
            continue
        try:
            values.append([f"{override.get_key_element()}={v}" for v in override.sweep_string_iterator()])
        except HydraException:  # a glob() sweep expands against the config repository: Hydra checks it
            pass
    base = [choices[0] for choices in values]
    return [base, *([*base[:k], value, *base[k + 1 :]] for k, choices in enumerate(values) for value in choices[1:])]


def check_overrides(config_name: str, argv: Sequence[str]) -> None:
    """Compose `config_name` with the overrides in `argv` (each sweep value in turn); MetricLearnError for the first
    that Hydra would refuse."""
    if any(a.startswith("-") and a not in MULTIRUN_FLAGS for a in argv):
        return
    overrides = [a for a in argv if a not in MULTIRUN_FLAGS]
    _refuse_retired(overrides)
    try:
        variants = _variants(overrides)
    except OverrideParseException as exc:
        raise MetricLearnError(
            f"cannot parse the overrides {' '.join(overrides)!r}: {_first_line(exc)}; expected "
            "key=value (e.g. metric=diagonal criterion=closeness)"
        ) from None
    with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
        for variant in variants:
            try:
                compose(config_name, overrides=variant, return_hydra_config=True)
            except MissingConfigException as exc:
                group = (exc.missing_cfg_file or "").rpartition("/")[0] or "config"
                choice = (exc.missing_cfg_file or "").rpartition("/")[2]
                options = ", ".join(sorted(exc.options or [])) or "none"
                raise MetricLearnError(
                    f"{_override_of(variant, group) or ' '.join(variant)}: group {group!r} has no choice "
                    f"{choice!r}; expected one of {options}"
                ) from None
            except (HydraException, OmegaConfBaseException) as exc:
                raise MetricLearnError(
                    f"{' '.join(variant)}: {_first_line(exc)} (check the spelling; a new key takes a leading +)"
                ) from None
            except ValueError as exc:  # Hydra's refusal of a group's value that is no name (logger=null)
                raise MetricLearnError(
                    f"{' '.join(variant)}: {_first_line(exc)}; expected a group's choice by name, e.g. logger=none"
                ) from None


def _refuse_retired(overrides: Sequence[str]) -> None:
    """MetricLearnError for the first override of a key in `RETIRED_KEYS` (or under one), however it is prefixed."""
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~")
        retired = next((k for k in (key, key.partition(".")[0]) if k in RETIRED_KEYS), None)
        if retired is not None:
            raise MetricLearnError(
                f"{override}: metriclearn fits with Levenberg-Marquardt now, and {RETIRED_KEYS[retired]}; expected "
                f"{', '.join(SOLVER_KEYS)} (conf/config.yaml)"
            )


def _override_of(variant: Sequence[str], group: str) -> str | None:
    return next((o for o in variant if o.lstrip("+~").split("=", 1)[0] == group), None)
