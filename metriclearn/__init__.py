"""metriclearn: learn robot configuration-space metrics from human preferences.

The package follows the study, each part importing only the ones before it:
`geometry` (scenes, capsule distances), `robots` (the planar 3-DOF arm and the Jaco2 7-DOF),
`model` (the choice model and the metric families), `constraints` (task constraints and the
collision rule), `projection` (`project`: a robot's goal, the M-nearest configuration that meets
a constraint), `data` (preference datasets), `questions` (the paper's question generator),
`learning` (the fit, checkpoints; its Lightning edge in `learning.lightning`), `simulation`
(simulated participants), `evaluation` (held-out KL, bootstrap, power), `analysis` (the paper's
Section III effects), `plots`, `reports`, `survey` (the browser study) and `cli` (the Hydra
entry points). `MetricLearnError` is the one exception type; `fit_mixture` fits a mixture of
metrics to a dataset's participants (`metriclearn.learning.mixture`).

`import metriclearn` loads neither Lightning, Hydra nor matplotlib; `MetricLearner` and `plots`
are imported on first use.

>>> import metriclearn
>>> robot = metriclearn.robots.load("planar3")
>>> robot.dof
3
"""

from importlib import import_module

from metriclearn import constraints, data, geometry, model, questions, robots
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import load_metric
from metriclearn.learning.mixture import fit_mixture
from metriclearn.projection import Projection, project

__all__ = [
    "MetricLearnError",
    "MetricLearner",
    "PreferenceDataset",
    "Projection",
    "constraints",
    "data",
    "fit_mixture",
    "geometry",
    "load_dataset",
    "load_metric",
    "model",
    "plots",
    "project",
    "questions",
    "robots",
]

# Lightning and matplotlib stay out of `import metriclearn` (PEP 562): these load when first looked up.
_ON_FIRST_USE = {
    "MetricLearner": ("metriclearn.learning.lightning", "MetricLearner"),
    "plots": ("metriclearn.plots", None),
}


def __getattr__(name: str):
    if name not in _ON_FIRST_USE:
        raise AttributeError(f"module 'metriclearn' has no attribute {name!r}")
    module_name, attribute = _ON_FIRST_USE[name]
    value = import_module(module_name)
    return getattr(value, attribute) if attribute else value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
