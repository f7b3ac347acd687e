"""A component's lapse: its share of random answers, the lapse's conditional maximum, the answers left to its metric.

With a lapse eps a component answers question i by sigma_eps = (1 - eps) sigma_i(M) + eps / m
(`metriclearn.model.choice_model.lapsed_log_probabilities`). Given its responsibility-weighted pooled
counts C (n, m), its part of EM's M-step objective is

    F(M, eps) = sum_ij C_ij log((1 - eps) sigma_ij(M) + eps / m).

- `maximize_lapse`: F is concave in eps, F'(eps) = sum_ij C_ij (1/m - sigma_ij) / sigma_eps,ij
  decreasing; the maximum over [0, LAPSE_MAX] is 0 where F'(0) <= 0, LAPSE_MAX where
  F'(LAPSE_MAX) >= 0, else F'’s root, found by bisection.
- `metric_counts`: C_ij t_ij, t_ij = (1 - eps) sigma_ij / sigma_eps,ij the posterior that an
  answer came from the metric rather than the lapse. By Jensen's inequality,
  F(M', eps) - F(M, eps) >= sum_ij C_ij t_ij (log sigma_ij(M') - log sigma_ij(M)), so a fit of the
  metric to these counts that does not lower its own objective does not lower F.

The bound LAPSE_MAX = 0.5 keeps a component's metric the source of most of its answers; a group that
answers at random is a pinned beta = 0 component (`metriclearn.learning.mixture.components`).

>>> import torch
>>> log_sigma = torch.tensor([[[0.9, 0.1]]], dtype=torch.float64).log()
>>> counts = torch.tensor([[[8.0, 2.0]]], dtype=torch.float64)    # the model's 0.9 against 0.8 observed
>>> maximize_lapse(counts, log_sigma)                             # 0.9 (1 - eps) + eps / 2 = 0.8
tensor([0.2500], dtype=torch.float64)
>>> metric_counts(counts, log_sigma, torch.tensor([0.25], dtype=torch.float64))    # 8 * 0.675 / 0.8, 2 * 0.075 / 0.2
tensor([[[6.7500, 0.7500]]], dtype=torch.float64)
"""

from __future__ import annotations

import torch

from metriclearn.model.choice_model import lapsed_log_probabilities

__all__ = ["LAPSE_MAX", "maximize_lapse", "metric_counts"]

#: the largest lapse a component may have
LAPSE_MAX = 0.5
_BISECTIONS = 64  # halvings of [0, LAPSE_MAX]: below float64's resolution of the root


def _slope(counts: torch.Tensor, sigma: torch.Tensor, lapse: torch.Tensor) -> torch.Tensor:
    """F'(lapse): counts, sigma (B, n, m), lapse (B,) -> (B,); an unchosen answer contributes nothing."""
    m = sigma.shape[-1]
    lapsed = (1 - lapse[:, None, None]) * sigma + lapse[:, None, None] / m
    return torch.where(counts > 0, counts * (1 / m - sigma) / lapsed, 0.0).sum((-2, -1))


def maximize_lapse(counts: torch.Tensor, log_sigma: torch.Tensor, upper: float = LAPSE_MAX) -> torch.Tensor:
    """The lapse in [0, upper] that maximises F (module doc) of each component: counts, log_sigma (B, n, m) -> (B,).

    Exactly 0 where F does not rise from 0 (e.g. every sigma already 1/m), exactly `upper` where it
    still rises there."""
    sigma = log_sigma.exp()
    low = torch.zeros(counts.shape[0], dtype=torch.float64)
    high = torch.full_like(low, upper)
    for _ in range(_BISECTIONS):
        middle = (low + high) / 2
        rising = _slope(counts, sigma, middle) > 0
        low, high = torch.where(rising, middle, low), torch.where(rising, high, middle)
    lapse = (low + high) / 2
    lapse = torch.where(_slope(counts, sigma, torch.zeros_like(low)) <= 0, 0.0, lapse)
    return torch.where(_slope(counts, sigma, torch.full_like(low, upper)) >= 0, upper, lapse)


def metric_counts(counts: torch.Tensor, log_sigma: torch.Tensor, lapse: torch.Tensor) -> torch.Tensor:
    """C t: the counts (B, n, m) weighted by each answer's posterior of coming from the metric, log_sigma (B, n, m)
    and lapse (B,) the component's; a lapse of 0 gives the counts back."""
    kept = torch.log1p(-lapse)[:, None, None] + log_sigma
    lapsed = lapsed_log_probabilities(log_sigma, lapse[:, None])
    share = torch.where(lapsed > -torch.inf, torch.exp(kept - lapsed), 1.0)  # sigma = 0 without a lapse: all metric
    return counts * share
