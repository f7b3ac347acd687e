# A full metric whose costs and correlations change with the start, M(q_s) (docs/training.md, "A conditional metric").
# Its raw costs and partial correlations are theta_0 + W phi(q_s); W is pulled towards 0 (a constant metric).
family: conditional
normalization: frobenius  # frobenius (||M(q_s)||_F = 1 at every start) | free (one learned scale)
options:
  basis: fourier          # fourier (sin/cos of k q_j) | mlp (tanh layer on those features) | none (constant)
  frequencies: 1          # k = 1..frequencies; 0: no basis, the constant full metric
  joints: null            # the start's joints the basis reads (a list of indices); null: all
  hidden: 8               # the MLP's hidden units (basis=mlp)
  strength: 1.0           # precision of the Gaussian prior on W (>= 0); larger: closer to a constant metric
  lkj_eta: null           # LKJ(eta) prior on theta_0's correlations; null: none
  seed: 0                 # seeds the MLP's first layer (basis=mlp)
