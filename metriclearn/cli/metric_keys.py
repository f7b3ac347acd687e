"""`metric_keys`: a metric family's refusal of the configured metric, raised again naming its Hydra key.

A family refuses a bad option with a message that starts with the option's name
(`metriclearn.model.metrics`: ``strength must be a finite number >= 0, got -1``, ``joints=[9];
expected ...``); on the command line that option is ``metric.options.strength``, and the
normalization ``metric.normalization``. Within ``metric_keys(cfg.metric)`` such an error is raised
again with the key in the name's place, ``metric.options.strength must be a finite number >= 0, got
-1``; other errors pass through as they are. A mixture's report of its conditional components'
options (``options: strength must be ...``, `metriclearn.learning.mixture.parse_components`) reads
the same way.

>>> from metriclearn.model.metrics import build_metric
>>> with metric_keys({"family": "conditional", "normalization": "frobenius", "options": {"strength": -1}}):
...     build_metric("conditional", 3, strength=-1)
Traceback (most recent call last):
    ...
metriclearn.errors.MetricLearnError: metric.options.strength must be a finite number >= 0, got -1
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Collection, Iterator, Mapping
from typing import Any

from metriclearn.errors import MetricLearnError

__all__ = ["keyed_message", "metric_keys"]

# a family's refusal: the option's name, then "=value; expected ..." or " must be ..."; a mixture's prefixes "options: "
_REFUSAL = re.compile(r"(?:options: )?(?P<name>\w+)(?P<rest>(?:=| must ).*)", re.DOTALL)


def keyed_message(message: str, options: Collection[str]) -> str | None:
    """`message` with its leading option name (one of `options`, or ``normalization``) as the Hydra key; None when
    it starts with neither.

    >>> keyed_message("joints=[9]; expected distinct joint indices in [0, 2]", ["joints", "strength"])
    'metric.options.joints=[9]; expected distinct joint indices in [0, 2]'
    >>> keyed_message("normalization='unit'; expected one of ['frobenius', 'free']", [])
    "metric.normalization='unit'; expected one of ['frobenius', 'free']"
    >>> keyed_message("seed=-1; expected an integer", ["strength"]) is None
    True
    """
    match = _REFUSAL.fullmatch(message)
    if match is None:
        return None
    name = match["name"]
    if name == "normalization":
        return f"metric.normalization{match['rest']}"
    if name in options:
        return f"metric.options.{name}{match['rest']}"
    return None


@contextlib.contextmanager
def metric_keys(metric: Mapping[str, Any]) -> Iterator[None]:
    """A MetricLearnError raised inside about one of `metric`'s (the config's ``metric`` node) options or its
    normalization, raised again naming its key (`keyed_message`); any other error as it is."""
    try:
        yield
    except MetricLearnError as exc:
        keyed = keyed_message(str(exc), metric.get("options") or {})
        if keyed is None:
            raise
        raise MetricLearnError(keyed) from None
