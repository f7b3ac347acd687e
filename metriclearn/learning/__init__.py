"""Fitting a metric to answers, and what a fit leaves behind: checks, checkpoints, run folders.

`fit_batched` (`metriclearn.learning.batched_fit`) fits B independent problems at once to the
stationarity tolerance with the solver of every fit (`metriclearn.learning.levenberg_marquardt`,
on `metriclearn.learning.batched_objective`); `fit_conditional` (`metriclearn.learning.conditional_fit`)
fits a start-dependent metric M(q_s) with it; `metriclearn.learning.fit_checks` judges a fit
(stationarity, identifiability, conditioning); `load_metric` (`metriclearn.learning.checkpoint`) reads a trained
metric back from a checksummed checkpoint; `metriclearn.learning.run_directory` claims, locks and
writes a run's folder; `fit_mixture` (`metriclearn.learning.mixture`) fits a mixture of metrics
by EM over participants. The Lightning edge (`MetricLearner`, `PreferenceDataModule`, the
TensorBoard logger) is `metriclearn.learning.lightning`: nothing here imports Lightning.

>>> from metriclearn.learning import fit_batched, load_metric
>>> callable(fit_batched) and callable(load_metric)
True
"""

from metriclearn.learning.batched_fit import BatchedFit, fit_batched
from metriclearn.learning.checkpoint import load_metric
from metriclearn.learning.conditional_fit import ConditionalFit, fit_conditional
from metriclearn.learning.mixture import MixtureData, MixtureFit, fit_mixture

__all__ = [
    "BatchedFit",
    "ConditionalFit",
    "MixtureData",
    "MixtureFit",
    "fit_batched",
    "fit_conditional",
    "fit_mixture",
    "load_metric",
]
