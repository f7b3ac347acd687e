# lightning.Trainer arguments: CPU, deterministic, full batch; one checkpoint saved by the run at the end.
accelerator: cpu
devices: 1
deterministic: true
max_epochs: 250           # each epoch runs what one L-BFGS step of optimizer.max_iter iterations runs; stops when converged
num_sanity_val_steps: 0
enable_checkpointing: false
enable_model_summary: false
enable_progress_bar: true
log_every_n_steps: 1
