"""Loading a trained metric back from a `metriclearn-train` checkpoint, without Lightning.

A checkpoint (``metric.ckpt``, written by Lightning with ``weights_only=True``) holds plain
types only: the learner's hyper-parameters (``metric``, ``dof``, ``continuous``,
``normalization``, ``metric_options``, ...) and its state dict, whose ``metric.*`` entries are
the metric module's. `load_metric` rebuilds the metric from the first and loads the second.
`MetricLearner.load_from_checkpoint(path, weights_only=True)` gives back the whole learner.

>>> import tempfile, torch
>>> from metriclearn.metrics import Diagonal
>>> trained = Diagonal(3, continuous=[True, False, False])
>>> checkpoint = {"hyper_parameters": {"metric": "diagonal", "dof": 3, "continuous": [True, False, False],
...                                    "normalization": "frobenius", "metric_options": {}},
...               "state_dict": {f"metric.{k}": v for k, v in trained.state_dict().items()}}
>>> with tempfile.TemporaryDirectory() as folder:
...     torch.save(checkpoint, f"{folder}/metric.ckpt")
...     metric = load_metric(f"{folder}/metric.ckpt")
>>> torch.equal(metric.matrix(), trained.matrix().detach())
True
"""

from __future__ import annotations

import pickle
from pathlib import Path

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.metrics import Metric, build_metric

__all__ = ["load_metric"]

# Lightning's keys (LightningModule.CHECKPOINT_HYPER_PARAMS_KEY and the module's state dict), and
# the learner's attribute that holds the metric.
_HYPER_PARAMETERS, _STATE_DICT, _PREFIX = "hyper_parameters", "state_dict", "metric."
_EXPECTED = (f"a metric.ckpt written by metriclearn-train: a torch file with '{_HYPER_PARAMETERS}' "
             f"(metric, dof, continuous, normalization, metric_options) and '{_STATE_DICT}' ('{_PREFIX}*' entries)")


def load_metric(path: str | Path) -> Metric:
    """The trained metric module saved at `path`, on the CPU, frozen (requires_grad False) so `matrix()` is a plain tensor.

    Call `.requires_grad_(True)` on it to fine-tune.
    """
    file = Path(path)
    if not file.is_file():
        raise MetricLearnError(f"checkpoint {str(file)!r} does not exist; expected {_EXPECTED}")
    try:
        checkpoint = torch.load(file, map_location="cpu", weights_only=True)
        hp, state = checkpoint[_HYPER_PARAMETERS], checkpoint[_STATE_DICT]
        metric = build_metric(hp["metric"], hp["dof"], hp["continuous"], hp["normalization"], **hp["metric_options"])
        metric.load_state_dict({key.removeprefix(_PREFIX): value for key, value in state.items() if key.startswith(_PREFIX)})
    # ValueError includes MetricLearnError (an unknown family, bad options): reported with the file
    except (KeyError, TypeError, ValueError, EOFError, RuntimeError, pickle.UnpicklingError) as exc:
        # torch's refusal text for an unpickling failure is long and suggests weights_only=False; say what it means
        reason = "not a torch file of plain types" if isinstance(exc, pickle.UnpicklingError) else f"{type(exc).__name__}: {exc}"
        raise MetricLearnError(f"checkpoint {str(file)!r} is not {_EXPECTED} ({reason})") from None
    return metric.requires_grad_(False).eval()
