"""The Newton step of the projection's SQP: the KKT system of the equality-QP on the active face.

With the iterate on c = 0 and the entries held on bounds removed, the step dz and the
multipliers lam solve

    [H  A^T] [dz ]   [-g]      H = 2M + sum_k lambda_k d2c_k/dq2,  g = 2M z,
    [A  -dI] [lam] = [ 0],

where the tiny d regularises a rank-deficient A (a straight arm) and one step of iterative
refinement removes its bias. Where the Newton model does not curve upwards along dz, H's
eigenvalues are made positive (`newton_step`); with H = 2M the step is the M-weighted
minimum-norm step dz = -z + M^-1 A^T (A M^-1 A^T)^-1 A z, always a descent direction. Once a
face is solved, the bound whose multiplier has the wrong sign the most is released
(`release_bound`).

>>> import torch
>>> M2, z = 2 * torch.eye(2, dtype=torch.float64), torch.tensor([[1.0, 1.0]], dtype=torch.float64)
>>> A = torch.tensor([[[1.0, -1.0]]], dtype=torch.float64)     # the tangent of c is (1, 1)
>>> dz, lam = newton_step(M2, M2, matvec(M2, z), A, torch.ones(1, 2, dtype=torch.bool))
>>> dz                                                         # to the minimum of z^T z on z0 = z1
tensor([[-1., -1.]], dtype=torch.float64)
"""

from __future__ import annotations

import torch

from metriclearn.projection.box import Box

__all__ = ["FACE_TOL", "KKT_REGULARISATION", "kkt_step", "newton_step", "matvec", "on_free", "release_bound"]

#: Relative regularisation of the KKT matrix's constraint block.
KKT_REGULARISATION = 1e-13
#: A bound is released once the step on the current face is this short.
FACE_TOL = 1e-6


def kkt_step(
    hessian: torch.Tensor, gradient: torch.Tensor, jacobian: torch.Tensor, free: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Solve the tangential equality-QP (c = 0 already) with the non-free joints held: (dq (N, d), lam (N, r), ok (N,))."""
    n, d = gradient.shape
    r = jacobian.shape[-2]
    h = on_free(hessian, free)
    a = jacobian * free.unsqueeze(-2)
    scale_h = h.diagonal(dim1=-2, dim2=-1).mean(-1)
    scale_a = (a * a).sum((-1, -2)) / r
    delta = KKT_REGULARISATION * scale_a / scale_h.abs().clamp_min(1e-300)
    lower = torch.cat([a, -delta[:, None, None] * torch.eye(r, dtype=a.dtype, device=a.device)], dim=-1)
    system = torch.cat([torch.cat([h, a.transpose(-1, -2)], dim=-1), lower], dim=-2)
    rhs = torch.cat([-gradient * free, gradient.new_zeros(n, r)], dim=-1).unsqueeze(-1)
    factors, pivots, info = torch.linalg.lu_factor_ex(system)
    solution = torch.linalg.lu_solve(factors, pivots, rhs)
    # One step of iterative refinement against the unregularised system removes the O(d) bias.
    correction = torch.cat([torch.zeros_like(gradient), -delta[:, None] * solution[:, d:, 0]], dim=-1).unsqueeze(-1)
    solution = (solution + torch.linalg.lu_solve(factors, pivots, correction)).squeeze(-1)
    ok = (info == 0) & torch.isfinite(solution).all(-1)
    solution = torch.where(ok.unsqueeze(-1), solution, 0.0)
    return solution[:, :d], solution[:, d:], ok


def newton_step(
    hessian: torch.Tensor, metric2: torch.Tensor, gradient: torch.Tensor, jacobian: torch.Tensor, free: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The Newton step where its model curves upwards along it, else a step of a positive model.

    Where the Newton model is not convex along its step (a saddle of the Lagrangian, typically
    near a singular arm where the constraint curvature dominates), its Hessian's eigenvalues
    are replaced by their absolute values (floored at 1e-3 of the metric's scale): a descent
    direction that keeps the curvature's scale, which plain H = 2M would lose.
    """
    dz, lam, ok = kkt_step(hessian, gradient, jacobian, free)
    curvature = (dz * matvec(hessian, dz)).sum(-1)
    gauss_scale = (dz * matvec(metric2, dz)).sum(-1)
    modify = ~ok | ((curvature <= 1e-3 * gauss_scale) & (gauss_scale > 0))
    if modify.any():
        rows = modify.nonzero().squeeze(-1)
        values, vectors = torch.linalg.eigh(hessian[rows])
        floor = 1e-3 * metric2[rows].diagonal(dim1=-2, dim2=-1).mean(-1, keepdim=True)
        positive = vectors @ torch.diag_embed(torch.maximum(values.abs(), floor)) @ vectors.transpose(-1, -2)
        dz[rows], lam[rows], ok_mod = kkt_step(positive, gradient[rows], jacobian[rows], free[rows])
        bad = rows[~ok_mod]
        if len(bad):
            dz[bad], lam[bad], _ = kkt_step(metric2[bad], gradient[bad], jacobian[bad], free[bad])
    return dz, lam


def on_free(hessian: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """H (N, d, d) on the free entries (bool (N, d)), the identity on the held ones: their step is zero."""
    pair = free.unsqueeze(-1) & free.unsqueeze(-2)
    return torch.where(pair, hessian, 0.0) + torch.diag_embed((~free).to(hessian.dtype))


def matvec(matrix: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """matrix @ vector for batches: (..., a, b), (..., b) -> (..., a)."""
    return (matrix @ vector.unsqueeze(-1)).squeeze(-1)


def release_bound(
    box: Box,
    x: torch.Tensor,
    act: torch.Tensor,
    dz: torch.Tensor,
    lam: torch.Tensor,
    hessian: torch.Tensor,
    metric2: torch.Tensor,
    gradient: torch.Tensor,
    jacobian: torch.Tensor,
) -> None:
    """Once the current face is nearly solved, release the bound whose multiplier has the wrong sign
    the most, unless the new step would push that entry straight back out; act, dz and lam in place."""
    face_solved = dz.abs().amax(-1) <= FACE_TOL
    stationarity = gradient + matvec(jacobian.transpose(-1, -2), lam)
    wrong = torch.where(box.at_upper(x), stationarity, -stationarity).clamp_min(0.0) * act
    release = face_solved & (wrong.amax(-1) > 1e-10 * gradient.abs().amax(-1).clamp_min(1e-300))
    if not release.any():
        return
    rows = release.nonzero().squeeze(-1)
    joint = wrong[rows].argmax(-1)
    freed = act[rows].clone()
    freed[torch.arange(len(rows)), joint] = False
    dz_r, lam_r = newton_step(hessian[rows], metric2[rows], gradient[rows], jacobian[rows], ~freed)
    upper = box.at_upper(x)[rows].gather(-1, joint[:, None]).squeeze(-1)
    move = dz_r.gather(-1, joint[:, None]).squeeze(-1)
    inward = torch.where(upper, move < 0, move > 0)
    keep = rows[inward]
    act[keep], dz[keep], lam[keep] = freed[inward], dz_r[inward], lam_r[inward]
