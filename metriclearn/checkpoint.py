"""Loading a trained metric back from a `metriclearn-train` checkpoint.

>>> metric = load_metric("outputs/2024-01-01/12-00-00/metric.ckpt")   # doctest: +SKIP
>>> metric.matrix()                                                   # doctest: +SKIP
tensor([[...]], dtype=torch.float64)
"""

from __future__ import annotations

import pickle
from pathlib import Path

from metriclearn.errors import MetricLearnError
from metriclearn.learner import MetricLearner
from metriclearn.metrics import Metric

__all__ = ["load_learner", "load_metric"]


def load_learner(path: str | Path) -> MetricLearner:
    """The `MetricLearner` saved at `path` (a .ckpt), on the CPU, loaded with weights_only=True."""
    file = Path(path)
    if not file.is_file():
        raise MetricLearnError(f"checkpoint {str(file)!r} does not exist; expected a metric.ckpt written by metriclearn-train")
    try:
        return MetricLearner.load_from_checkpoint(file, map_location="cpu", weights_only=True)
    except (KeyError, EOFError, RuntimeError, pickle.UnpicklingError) as exc:
        raise MetricLearnError(f"checkpoint {str(file)!r} is not a MetricLearner checkpoint ({type(exc).__name__}: {exc})") from None


def load_metric(path: str | Path) -> Metric:
    """The trained metric module saved at `path`, frozen (requires_grad False) so `matrix()` is a plain tensor.

    Call `.requires_grad_(True)` on it to fine-tune.
    """
    return load_learner(path).metric.requires_grad_(False).eval()
