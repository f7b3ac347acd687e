"""The scalars a `MetricLearner` fit logs for each solver iterate.

An iterate is the point a fit has reached after some iterations: its loss, its per-question KL
(n,), its M (d, d) (or one per question's start, (n, d, d), for a conditional metric) and the
largest |gradient| of the loss in the parameters. `iterate_scalars` turns it into the logged dict:
train KL summed and mean, the Euclidean baseline's on the same questions, the loss, the largest
|gradient|, M's eigenvalues and condition number (per-start matrices: each eigenvalue's mean over
the starts and the largest condition number). `CALLBACK_SCALARS` names the few of them a fit also
puts in ``trainer.callback_metrics`` at each step.

>>> import torch
>>> values = iterate_scalars(torch.tensor(3.0), torch.tensor([1.0, 2.0]), torch.eye(2), 0.5,
...                          euclidean_kl=torch.tensor([2.0, 4.0]))
>>> values["train/kl"], values["train/kl_euclidean_mean"], values["metric/condition_number"]
(3.0, 3.0, 1.0)
"""

from __future__ import annotations

import torch

__all__ = ["CALLBACK_SCALARS", "iterate_scalars"]

#: The iterate's scalars a fit also logs to ``trainer.callback_metrics`` at each step, for the progress bar and
#: callbacks (``TensorBoardSummary``'s hparams, a ``ModelCheckpoint`` monitor): the logger gets every scalar. Few on
#: purpose: each ``LightningModule.log`` call walks every value logged so far, so its cost grows with their square.
CALLBACK_SCALARS = ("train/kl", "train/kl_mean", "train/kl_euclidean", "train/loss", "metric/condition_number")


def iterate_scalars(
    loss: torch.Tensor, kl: torch.Tensor, matrix: torch.Tensor, max_abs_grad: float, euclidean_kl: torch.Tensor
) -> dict[str, float]:
    """The logged scalars of one iterate: loss (), KL (n,), M (d, d) or (n, d, d); `euclidean_kl` (n,) is the
    baseline's KL."""
    spectra = torch.linalg.eigvalsh(matrix).reshape(-1, matrix.shape[-1])  # (starts, d), ascending
    eigenvalues = spectra.mean(0)
    return {
        "train/kl": kl.sum().item(),
        "train/kl_mean": kl.mean().item(),
        "train/kl_euclidean": euclidean_kl.sum().item(),
        "train/kl_euclidean_mean": euclidean_kl.mean().item(),
        "train/loss": loss.item(),
        "train/max_abs_grad": max_abs_grad,
        **{f"metric/eigenvalue_{j}": value for j, value in enumerate(eigenvalues.tolist())},
        "metric/condition_number": (spectra[:, -1] / spectra[:, 0]).max().item(),
    }
