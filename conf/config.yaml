# metriclearn-train: fit one metric to one (criterion, task) of a preference dataset.
# Sweep the paper's grid with, e.g.
#   metriclearn-train -m metric=diagonal,full criterion=naturalness,similarity,closeness,predictability \
#     task=contraction,expansion [hydra/launcher=joblib]
# hydra/launcher=joblib is the joblib plugin's own config (loky processes, n_jobs=-1: one per core;
# set hydra.launcher.n_jobs=N to change); every job runs with `threads` torch threads and the
# BLAS/OpenMP thread counts below.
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
seed: 0                   # seeds the question split and Lightning
val_fraction: 0.0         # share of questions held out for validation (seeded split); 0: none
folds: null               # k-fold cross-validation instead of val_fraction: folds=k fold=i
fold: null
threads: 1                # torch intra-op threads per run (torch.set_num_threads); the problems are tiny, so
                          # one thread is fastest and parallel sweep jobs never oversubscribe the cores

optimizer:
  name: lbfgs             # lbfgs (full batch, strong-Wolfe line search) | adam
  lr: 1.0
  max_iter: 20            # L-BFGS iterations (Adam steps) per epoch, each logged; see trainer.max_epochs
  tolerance_grad: 1.0e-9
  tolerance_change: 1.0e-10
  history_size: 20         # L-BFGS memory (the problems have 3 to 28 parameters)

hydra:
  job:
    env_set:              # one BLAS/OpenMP thread per job (set while the job runs)
      OMP_NUM_THREADS: "1"
      MKL_NUM_THREADS: "1"
      OPENBLAS_NUM_THREADS: "1"
