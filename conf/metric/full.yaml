# Joint costs and correlations, M = diag(s) R diag(s) (the paper's 3-DOF model).
family: full
normalization: frobenius  # frobenius (||M||_F = 1, beta = 1: the paper) | free (learned scale: the convex model)
options:
  lkj_eta: null           # LKJ(eta) prior on the correlations as a MAP term; null: none
