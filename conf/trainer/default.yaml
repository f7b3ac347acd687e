# lightning.Trainer arguments: CPU, deterministic, full batch; one checkpoint saved by the run at the end.
# accelerator, devices and strategy go to the Trainer as written; a value Lightning refuses on this machine ends
# the run with one error naming the key (metriclearn/cli/lightning_fit.py). The fits are tested on the CPU only.
# A sweep runs in parallel through its launcher's jobs (hydra/launcher=...), one device each.
accelerator: cpu          # Lightning's accelerator: cpu | gpu | cuda | mps | auto
devices: 1                # devices one run uses; one is enough: a fit is one full batch of a few dozen questions
strategy: auto            # Lightning's strategy: auto (one device as here, DDP for devices > 1) | ddp | ...
deterministic: true
max_epochs: 1000          # one solver iteration per epoch (the full batch), fit_batched's max_iter; the fit ends when the solver stops
num_sanity_val_steps: 0
enable_checkpointing: false
enable_model_summary: false
enable_progress_bar: true
log_every_n_steps: 1
