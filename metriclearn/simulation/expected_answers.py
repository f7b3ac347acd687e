"""The simulation's own answer model of a cell: the answer probabilities of its participants, averaged.

In one (criterion, task) a share of the simulated participants judge by the Euclidean metric
I/sqrt(d) and the rest by their own metric around the population metric, every one with the
cell's beta and lapse (`metriclearn.simulation.simulate`). `expected_answer_probabilities` is what
a participant of that cell answers on average: the two groups mixed in the recorded share, the
own-metric group's probabilities averaged over `DRAWS` participants drawn with the recorded
variation (one fixed seed, so the same inputs give the same numbers). This is the "truth" of the
dataset README's KL table and of `metriclearn-evaluate evaluation=cv`; the population metric scored
in the paper's model (beta 1, no lapse, no Euclidean-minded group) is another quantity.

>>> import torch
>>> start, choices = torch.zeros(1, 2, dtype=torch.float64), torch.tensor([[[1.0, 0.0], [0.0, 2.0]]], dtype=torch.float64)
>>> expected_answer_probabilities(torch.ones(2), torch.eye(2), start, choices, None, 1.0, 0.0, ParticipantVariation())
tensor([[0.8930, 0.1070]], dtype=torch.float64)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch

from metriclearn.model.choice_model import choice_probabilities
from metriclearn.simulation.simulate import ParticipantVariation, participant_metrics

__all__ = ["DRAWS", "expected_answer_probabilities"]

#: Participants drawn to average the own-metric group's answer probabilities over their variation.
DRAWS = 4096


def expected_answer_probabilities(
    costs: torch.Tensor,
    correlations: torch.Tensor,
    start: torch.Tensor,
    choices: torch.Tensor,
    continuous: Sequence[bool] | torch.Tensor | None,
    beta: float,
    lapse: float,
    variation: ParticipantVariation,
    draws: int = DRAWS,
    seed: int = 0,
) -> torch.Tensor:
    """The cell's answer probabilities (n, m) on questions start (n, d), choices (n, m, d).

    (1 - share) * mean over `draws` own metrics (around costs (d,), correlations (d, d)) of the choice probabilities,
    plus share * those of I/sqrt(d); every participant with `beta` and `lapse`; share is the variation's
    euclidean_share.
    """
    own = participant_metrics(
        costs,
        correlations,
        dataclasses.replace(variation, euclidean_share=0.0),
        draws,
        torch.Generator().manual_seed(seed),
    )
    own_minded = choice_probabilities(own[:, None], start, choices, continuous, beta, lapse).mean(0)
    d = own.shape[-1]
    euclidean = torch.eye(d, dtype=torch.float64) / d**0.5
    euclidean_minded = choice_probabilities(euclidean, start, choices, continuous, beta, lapse)
    share = variation.euclidean_share
    return (1 - share) * own_minded + share * euclidean_minded
