# Held-out KL: every question scored by a fit that did not see it, with the paper's Euclidean, a fair
# Euclidean (its scale fitted on the training folds), chance and (simulated data) the ground truth. Writes cv.json.
name: cv
folds: 6                  # folds of questions (an integer in 2..n), or loqo (leave one question out)
