# The MetricLearner (a LightningModule), built by metriclearn-train with hydra.utils.instantiate;
# the run adds the robot's dof, continuous joints, joint names and name from the dataset.
# Change the choices through their own keys: metric=..., metric.normalization=..., metric.options.*,
# optimizer.*, criterion=..., task=...
_target_: metriclearn.learning.lightning.MetricLearner
metric: ${metric.family}
normalization: ${metric.normalization}
metric_options: ${metric.options}
optimizer: ${optimizer.name}
lr: ${optimizer.lr}
max_iter: ${optimizer.max_iter}
tolerance_grad: ${optimizer.tolerance_grad}
tolerance_change: ${optimizer.tolerance_change}
history_size: ${optimizer.history_size}
gradient_tolerance: ${optimizer.gradient_tolerance}
criterion: ${criterion}
task: ${task}
