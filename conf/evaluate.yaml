# metriclearn-evaluate: how good and how certain a learned metric is, on the same dataset, metric,
# criterion and task keys as metriclearn-train (config.yaml), with evaluation=cv|bootstrap|recovery:
#   metriclearn-evaluate evaluation=cv evaluation.folds=loqo
#   metriclearn-evaluate evaluation=bootstrap evaluation.replicates=1000 'evaluation.claims=["cost[wrist] < 0.5"]'
#   metriclearn-evaluate evaluation=recovery dataset=jaco7_sim metric=diagonal task=expansion
#   metriclearn-evaluate -m evaluation=cv criterion=naturalness,similarity,closeness,predictability task=contraction,expansion
# Each run writes its files (cv.json; bootstrap.json, replicates.csv, intervals.csv, claims.csv, intervals.png;
# recovery.csv, recovery.png) and last metrics.json into its run directory (metriclearn/cli/evaluate.py); the fits
# are batched (metriclearn/learning/batched_fit.py), not Lightning runs, with the solver's default tolerances;
# the solver and trainer keys are not read.
defaults:
  - config
  - evaluation: cv
  - _self_

resume: false             # true: go on from an interrupted bootstrap's replicates.csv in the same run directory
                          # (the same dataset, model and evaluation keys); a finished run is still refused
progress: true            # a progress bar over the bootstrap's replicates and the recovery grid
