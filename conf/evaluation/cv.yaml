# Held-out KL: every question scored by a fit that did not see it, with the paper's Euclidean, a fair
# Euclidean (its scale fitted on the training folds), chance and (simulated data) the truth (the simulation's own
# answer model) and the population metric in the paper's model (population_metric). Writes cv.json.
# folds=participants instead holds out participants: every model below is fitted on the other folds'
# participants and scored by the held-out participants' log-likelihood per answer (docs/evaluation.md).
name: cv
folds: 6                  # folds of questions (an integer in 2..n), loqo (leave one question out), or participants
participant_folds: 5      # with folds=participants: folds of participants (an integer in 2..P), cut from one permutation seeded by seed
models: null              # with folds=participants: the models compared, null for all of
                          # [paper, free, mixture_2, mixture_3, mixture_4, <metric family>+euclidean]
restarts: 4               # with folds=participants: seeded EM restarts of every mixture fit
lapse: null               # with folds=participants: true: every mixture (and free, a mixture of one) with a lapse per component;
                          # null: metric.lapse with metric=mixture, else false
