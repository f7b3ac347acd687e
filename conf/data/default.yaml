# The PreferenceDataModule (seeded question splits, full-batch loaders), built by metriclearn-train
# with hydra.utils.instantiate. Change the choices through their own keys: dataset=..., dataset.path=...,
# criterion=..., task=..., val_fraction=..., folds=... fold=..., seed=...
_target_: metriclearn.learning.lightning.PreferenceDataModule
path: ${dataset.path}
criterion: ${criterion}
task: ${task}
val_fraction: ${val_fraction}
folds: ${folds}
fold: ${fold}
seed: ${seed}
