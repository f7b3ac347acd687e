# The MetricLearner (a LightningModule), built by metriclearn-train with hydra.utils.instantiate;
# the run adds the robot's dof, continuous joints, joint names and name from the dataset.
# Change the choices through their own keys: metric=..., metric.normalization=..., metric.options.*,
# solver.*, criterion=..., task=...
_target_: metriclearn.learning.lightning.MetricLearner
metric: ${metric.family}
normalization: ${metric.normalization}
metric_options: ${metric.options}
tolerance_grad: ${solver.tolerance_grad}
tolerance_change: ${solver.tolerance_change}
gradient_tolerance: ${solver.gradient_tolerance}
criterion: ${criterion}
task: ${task}
