# The fixed Euclidean metric (I / sqrt(d)); with normalization=free only its scale is learned.
family: euclidean
normalization: frobenius  # frobenius (||M||_F = 1, beta = 1: the paper) | free (learned scale: the convex model)
options: {}
