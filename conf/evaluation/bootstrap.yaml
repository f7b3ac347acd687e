# Participant bootstrap: resample participants with replacement, refit every replicate (on every question
# and per fold), and write 95% percentile intervals of M's entries, costs, correlations and the held-out
# KL gap (intervals.csv, intervals.png), and the share of replicates in which each claim holds (claims.csv).
name: bootstrap
replicates: 1000          # >= 1; replicate r is seeded by (seed, r)
folds: 6                  # folds of each replicate's held-out KL: an integer in 2..n, or loqo
chunk: 50                 # replicates fitted as one batch; each chunk's rows are appended to replicates.csv as it ends
confidence: 0.95          # of the percentile intervals, in (0, 1)
paper_claims: true        # check the paper's claims of this robot, task and criterion (metriclearn/evaluation/fit_claims.py)
claims: []                # more claims, e.g. ["cost[elbow] is largest", "corr[shoulder,wrist] > 0.5", "kl_gap_heldout > 0"]
components: null          # null: the metric group's single model; a mixture, as fit_mixture's components (an int K of the
                          # metric family, or a list such as [full, euclidean]): its components' entries, betas and weights
restarts: 4               # with components: seeded EM restarts of the fit to the data as collected (replicates start from it)
lapse: null               # with components: true: a lapse per component (c<k>.lapse intervals); null: metric.lapse with metric=mixture, else false
