# metriclearn-train: fit one metric to one (criterion, task) of a preference dataset.
# Sweep the paper's grid with, e.g.
#   metriclearn-train -m metric=diagonal,full criterion=naturalness,similarity,closeness,predictability \
#     task=contraction,expansion [hydra/launcher=joblib]
# hydra/launcher=joblib is the joblib plugin's own config (loky processes, n_jobs=-1: one per core;
# set hydra.launcher.n_jobs=N to change); every job runs with `threads` torch threads and the
# BLAS/OpenMP thread counts below.
# hydra/launcher=submitit_local: each job a submitit process here; hydra/launcher=cluster: a SLURM task (hydra/launcher/cluster.yaml)
# Every numeric key is checked against its range before the run writes anything (metriclearn/cli/run_config.py);
# a bad value, like any metriclearn error, ends the command with one line on stderr and exit code 2.
defaults:
  - dataset: planar3_sim
  - metric: full
  - model: default        # the MetricLearner, from the keys below and the metric group
  - data: default         # the PreferenceDataModule, from the dataset group and the keys below
  - trainer: default
  - logger: tensorboard
  - paths: default
  - _self_

criterion: naturalness    # one of the dataset's criteria (metadata.yaml)
task: contraction         # contraction | expansion | null (both)
seed: 0                   # seeds the question split and Lightning: an integer in 0..4294967295
val_fraction: 0.0         # share of questions held out for validation (seeded split), in [0, 1); 0: none
folds: null               # k-fold cross-validation instead of val_fraction: folds=k (>= 2) fold=i (0..k-1)
fold: null
threads: 1                # torch intra-op threads per run (torch.set_num_threads), >= 1 or null; the problems are
                          # tiny, so one thread is fastest and parallel sweep jobs never oversubscribe the cores
overwrite: false          # a run folder that already holds a run (metrics.json, metric.ckpt, tensorboard/ or the
                          # stale lock of a killed run) is refused; true replaces that run. A running one is always refused.

# The fit: Levenberg-Marquardt with its convergence rule, the solver of every fit (metriclearn-evaluate's fit_batched
# takes the same iterations; metriclearn/learning/levenberg_marquardt.py): one iteration per training step (epoch),
# each logged; trainer.max_epochs bounds them. (The optimizer.* keys of earlier versions are refused by name.)
solver:
  tolerance_grad: 1.0e-9      # >= 0: the fit stops once max |gradient| in the parameters is at most this,
  tolerance_change: 1.0e-14   # >= 0: or once a step changes the loss by at most this x max(1, |loss|), or none lowers it
  gradient_tolerance: 1.0e-2  # > 0: a fit that stops further from stationary (gradient norm, projected gradient in M) is not converged

hydra:
  sweep:                  # a sweep's job folders (and TensorBoard's runs) named by what they override:
    subdir: ${metriclearn_job_folder:${hydra.job.num},${hydra.job.override_dirname}}   # 3-criterion=closeness,metric=full
  job:
    config:
      override_dirname:   # keys that change how a job shows or runs, not what it computes, stay out of its name
        exclude_keys: [logger, trainer.enable_progress_bar, progress, overwrite, resume, threads]
    env_set:              # one BLAS/OpenMP thread per job (set while the job runs)
      OMP_NUM_THREADS: "1"
      MKL_NUM_THREADS: "1"
      OPENBLAS_NUM_THREADS: "1"
  callbacks:
    run_directory:        # claims the run folder before Hydra writes .hydra/ into it (metriclearn/learning/run_directory.py)
      _target_: metriclearn.cli.run_directory_callback.RunDirectoryCallback
