# TensorBoard event files in <run dir>/tensorboard (the run passes save_dir). Lightning's
# TensorBoardLogger, writing each iteration's scalars as one event (metriclearn/learning/lightning/tensorboard_logger.py).
_target_: metriclearn.learning.lightning.TensorBoardLogger
name: tensorboard
version: ""
default_hp_metric: false
max_queue: 1000           # events the writer thread may hold: an epoch's iterations are queued without waiting for it
