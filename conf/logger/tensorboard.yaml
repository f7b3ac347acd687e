# TensorBoard event files in <run dir>/tensorboard (the run passes save_dir).
_target_: lightning.pytorch.loggers.TensorBoardLogger
name: tensorboard
version: ""
default_hp_metric: false
