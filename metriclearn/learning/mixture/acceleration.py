"""SQUAREM: an extrapolated EM step, taken only where it raises the likelihood, so that EM's trace never falls.

EM converges linearly: near its fixed point each iteration shrinks the distance by a nearly fixed
factor, slowly where the missing information is large (a lapse per component: every answer may
have come from the lapse). From three consecutive EM states theta_0, theta_1 = F(theta_0), theta_2 =
F(theta_1), Varadhan and Roland's SQUAREM (scheme S3; Scand. J. Statist. 35, 2008) extrapolates

    theta' = theta_0 - 2 alpha r + alpha^2 v,      r = theta_1 - theta_0,  v = theta_2 - 2 theta_1 + theta_0,
    alpha = -||r|| / ||v||  (at most -1),

which removes the slowest direction of a linear iteration; alpha = -1 gives theta_2 back. EM then
goes on from theta' (an EM step from it stabilises the next cycle's start). `trial_lengths` are the
step lengths to try, each halved towards -1 ((alpha - 1) / 2, the authors' backtracking), the caller
keeping the first whose likelihood is at least theta_2's and falling back to theta_2 otherwise: the
likelihood never falls and the fixed points are EM's own.

Coordinates that are not finite in any of the three states (a component whose log weight reached
-inf) keep theta_2's value.

>>> import torch
>>> states = [torch.tensor([8.0]), torch.tensor([4.0]), torch.tensor([2.0])]  # x -> x / 2, fixed point 0
>>> lengths = trial_lengths(*states)
>>> lengths[0], extrapolate(*states, lengths[0])
(-2.0, tensor([0.]))
"""

from __future__ import annotations

import torch

__all__ = ["extrapolate", "trial_lengths"]

_HALVINGS = 4  # backtracking steps towards alpha = -1 before falling back to theta_2


def _finite(theta_0: torch.Tensor, theta_1: torch.Tensor, theta_2: torch.Tensor) -> torch.Tensor:
    return theta_0.isfinite() & theta_1.isfinite() & theta_2.isfinite()


def trial_lengths(theta_0: torch.Tensor, theta_1: torch.Tensor, theta_2: torch.Tensor) -> list[float]:
    """The step lengths alpha < -1 to try, longest first (none where the states do not move or move in a line
    of constant steps: nothing to extrapolate)."""
    finite = _finite(theta_0, theta_1, theta_2)
    r = (theta_1 - theta_0)[finite]
    v = (theta_2 - 2 * theta_1 + theta_0)[finite]
    r_norm, v_norm = float(r.norm()), float(v.norm())
    if v_norm == 0.0 or r_norm <= v_norm:
        return []
    lengths = [-r_norm / v_norm]
    for _ in range(_HALVINGS):
        lengths.append((lengths[-1] - 1) / 2)
    return lengths


def extrapolate(theta_0: torch.Tensor, theta_1: torch.Tensor, theta_2: torch.Tensor, alpha: float) -> torch.Tensor:
    """theta_0 - 2 alpha r + alpha^2 v (module doc); theta_2's value where a state is not finite."""
    finite = _finite(theta_0, theta_1, theta_2)
    r, v = theta_1 - theta_0, theta_2 - 2 * theta_1 + theta_0
    return torch.where(finite, theta_0 - 2 * alpha * r + alpha**2 * v, theta_2)
