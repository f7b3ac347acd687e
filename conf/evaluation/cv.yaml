# Held-out KL: every question scored by a fit that did not see it, with the paper's Euclidean, a fair
# Euclidean (its scale fitted on the training folds), chance and (simulated data) the truth (the simulation's own
# answer model) and the population metric in the paper's model (population_metric). Writes cv.json.
name: cv
folds: 6                  # folds of questions (an integer in 2..n), or loqo (leave one question out)
