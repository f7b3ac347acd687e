"""The paper's choice model and what it is fitted with: the metric families and the KL objective.

`metriclearn.model.choice_model`: P(choice j | start) = softmax_j(-beta ||q_s - q_j||^2_M), with
continuous joints' differences wrapped; `metriclearn.model.metrics`: the learnable SPD metric
families by name (`METRICS`, `build_metric`); `metriclearn.model.objective`: the KL of the
observed answer frequencies from the model's, summed over questions; `metriclearn.model.likelihood`:
the log-likelihood of answer counts, in total and per answer, for any family and scale.

>>> from metriclearn.model import METRICS
>>> sorted(METRICS)
['conditional', 'diagonal', 'euclidean', 'full']
"""

from metriclearn.model.choice_model import choice_probabilities, squared_distance, wrapped_difference
from metriclearn.model.likelihood import answer_log_likelihood, log_likelihood_per_answer
from metriclearn.model.metrics import (
    METRICS,
    NORMALIZATIONS,
    Conditional,
    Diagonal,
    Euclidean,
    Full,
    Metric,
    build_metric,
)

__all__ = [
    "METRICS",
    "NORMALIZATIONS",
    "Conditional",
    "Diagonal",
    "Euclidean",
    "Full",
    "Metric",
    "answer_log_likelihood",
    "build_metric",
    "choice_probabilities",
    "log_likelihood_per_answer",
    "squared_distance",
    "wrapped_difference",
]
