"""How a fitted mixture's classes agree with the groups a simulated dataset records (``ground_truth.euclidean_minded``).

A participant is classed Euclidean-minded when the posterior probability of the mixture's
Euclidean-minded components (family ``euclidean`` with beta > 0, free or pinned; a pinned
beta = 0 component answers at random and is not one of them) is above 0.5. The agreement is
the share of the fitted participants whose class is the group the dataset records; the
estimated Euclidean share is those components' total weight, the recorded share the recorded
group's share of the fitted participants.

>>> import torch
>>> from metriclearn.learning.mixture import fit_mixture, MixtureData
>>> from metriclearn.data import PreferenceDataset, load_dataset
>>> from metriclearn.data.simulated_groups import euclidean_minded
>>> data = load_dataset("datasets/planar3_sim")
>>> fit = fit_mixture(PreferenceDataset(data, "naturalness", "contraction"), ["full", "euclidean"], restarts=1)
>>> agreement = group_agreement(fit, euclidean_minded(data, "naturalness", "contraction"))
>>> sorted(agreement), agreement["participants"]
(['agreement', 'euclidean_share_estimated', 'euclidean_share_recorded', 'misclassified', 'participants'], 23)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from metriclearn.learning.mixture import MixtureFit

__all__ = ["group_agreement"]


def group_agreement(fit: MixtureFit, recorded: Sequence[str]) -> dict[str, Any] | None:
    """The fit's classes against the recorded Euclidean-minded ids (module doc), JSON-ready; None when the fit has no
    Euclidean-minded component (nothing to class by).

    Keys: ``participants`` (fitted), ``agreement`` (share classed as recorded), ``misclassified`` (their ids),
    ``euclidean_share_estimated`` and ``euclidean_share_recorded``.
    """
    positions = fit.euclidean_positions
    if not positions:
        return None
    classed = fit.euclidean_classes().tolist()
    minded = set(recorded)
    truth = [who in minded for who in fit.participant_ids]
    wrong = [who for who, c, t in zip(fit.participant_ids, classed, truth) if c != t]
    count = len(fit.participant_ids)
    return {
        "participants": count,
        "agreement": 1.0 - len(wrong) / count,
        "misclassified": wrong,
        "euclidean_share_estimated": float(torch.as_tensor(fit.weights)[positions].sum()),
        "euclidean_share_recorded": sum(truth) / count,
    }
