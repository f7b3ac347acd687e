# A mixture of metrics: participants in groups, every answer of one participant from one group
# (metriclearn.learning.mixture, docs/mixture.md). Fitted by EM over the participants of the
# (criterion, task), not by Lightning; each component has its own free scale beta (its decisiveness).
# Every key is checked before the run writes anything; a key not listed here is refused by name.
family: mixture
components: [full, euclidean]   # K components: a list of family names (full | diagonal | euclidean | conditional:
                                # free; conditional: M(q_s) depending on the start, with the options below) or
                                # pinned ones, {family: euclidean, beta: 0.0} (answers at random; beta >= 0) or
                                # {family: full, matrix: [[...], ...]} (a known d x d M); or an int K (K free full)
restarts: 4                     # seeded EM restarts (>= 1); the one with the largest log-likelihood is kept
max_iter: 500                   # EM iterations per restart (>= 1); the run warns when EM stops there unconverged
tolerance: 1.0e-9               # > 0: EM stops once the log-likelihood's relative change is at most this
spread: 1.0                     # >= 0: the restarts' perturbation of the pooled fit's raw parameters (normal sd)
lapse: false                    # true: each component answers (1 - eps_k) sigma(M_k) + eps_k / m, its own lapse eps_k
                                # in [0, 0.5] estimated (docs/mixture.md); false: no lapse (the model's earlier results)
options: {}                     # the conditional components' family options (conf/metric/conditional.yaml's
                                # options: basis, frequencies, joints, hidden, strength (a number), lkj_eta, seed);
                                # {}: the family's defaults; unused without a conditional component
