"""`metric_keys`: a metric's refusal of one of its options, raised again naming the option's Hydra key.

A metric family refuses a bad option with a `metriclearn.model.metrics.MetricOptionError`, which
carries the option's name (``strength must be a finite number >= 0, got -1``). On the command line
that option is ``metric.options.strength`` (`metric_key`), and the normalization
``metric.normalization``. Within ``metric_keys()`` such an error is raised again naming the key,
``metric.options.strength must be a finite number >= 0, got -1``; other errors pass through as
they are.

>>> from metriclearn.model.metrics import build_metric
>>> with metric_keys():
...     build_metric("conditional", 3, strength=-1)
Traceback (most recent call last):
    ...
metriclearn.model.metrics.metric.MetricOptionError: metric.options.strength must be a finite number >= 0, got -1
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from metriclearn.model.metrics import MetricOptionError

__all__ = ["metric_key", "metric_keys"]


def metric_key(option: str) -> str:
    """The Hydra key of a metric's option: ``metric.normalization``, else ``metric.options.<option>``.

    >>> metric_key("joints"), metric_key("normalization")
    ('metric.options.joints', 'metric.normalization')
    """
    return "metric.normalization" if option == "normalization" else f"metric.options.{option}"


@contextlib.contextmanager
def metric_keys() -> Iterator[None]:
    """A MetricOptionError raised inside, raised again naming its option's key (`metric_key`); any other error as
    it is."""
    try:
        yield
    except MetricOptionError as exc:
        raise exc.keyed(metric_key(exc.option)) from None
