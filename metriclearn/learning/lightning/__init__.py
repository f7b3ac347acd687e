"""The Lightning edge of learning: the LightningModule that fits a metric, its DataModule and logger.

`MetricLearner` (`metriclearn.learning.lightning.learner`), `PreferenceDataModule`
(full-batch loaders over a dataset's questions) and `TensorBoardLogger` (the logger that keeps
the run's hyper-parameters and figures). `metriclearn-train` (`metriclearn.cli.train`) wires them.

>>> from metriclearn.learning.lightning import MetricLearner
>>> MetricLearner(metric="diagonal", dof=3).metric.matrix().shape
torch.Size([3, 3])
"""

from metriclearn.learning.lightning.datamodule import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner
from metriclearn.learning.lightning.tensorboard_logger import TensorBoardLogger

__all__ = ["MetricLearner", "PreferenceDataModule", "TensorBoardLogger"]
