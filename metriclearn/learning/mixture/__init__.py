"""Mixtures of metrics: participants in groups, each group judging by its own metric and decisiveness.

`fit_mixture` (`metriclearn.learning.mixture.mixture_fit`) fits K components by EM over
participants (`metriclearn.learning.mixture.expectation_maximization`), each participant's
answers from one component; `metriclearn.learning.mixture.components` reads and checks the
specification (free families, pinned components); `metriclearn.learning.mixture.mixture_data`
holds each participant's answer counts; the result, `MixtureFit`
(`metriclearn.learning.mixture.mixture_result`), has its metrics.json record and its
participants.csv. docs/mixture.md describes the model.

>>> from metriclearn.learning.mixture import fit_mixture
>>> callable(fit_mixture)
True
"""

from metriclearn.learning.mixture.components import Component, parse_components
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.learning.mixture.mixture_fit import MixtureOptions, fit_mixture
from metriclearn.learning.mixture.mixture_result import MixtureComponent, MixtureFit, MixtureState

__all__ = [
    "Component",
    "MixtureComponent",
    "MixtureData",
    "MixtureFit",
    "MixtureOptions",
    "MixtureState",
    "fit_mixture",
    "parse_components",
]
