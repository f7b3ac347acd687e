# Positive joint costs, no correlations (the paper's 7-DOF model).
family: diagonal
normalization: frobenius  # frobenius (||M||_F = 1, beta = 1: the paper) | free (learned scale: the convex model)
options: {}
