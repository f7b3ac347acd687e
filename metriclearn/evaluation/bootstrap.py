"""Participant bootstrap: how certain each entry of M, each cost and correlation, and each claim is.

A replicate draws as many participants as the dataset has, with replacement (the unit that
answered independently is the participant, not the answer row: one person's answers to the
questions are correlated), adds up their own answer counts (`PreferenceDataset.participant_counts`)
and refits: on every question (M and its quantities) and per fold (`cross_validate`: the
held-out KL gap between the paper's Euclidean and the learned metric, ``kl_gap_heldout``,
and against the fair Euclidean, ``kl_gap_heldout_fair``). Replicate r draws from its own
generator, seeded by (seed, r), so a replicate's result does not depend on how many ran
before it or in which chunk: an interrupted bootstrap resumes where it stopped.

`percentile_intervals` gives the 95% percentile intervals of `intervals.csv`; `claim_probabilities`
the share of replicates in which each claim holds (`claims.csv`).

>>> import torch
>>> weights = resample_participants(23, [0, 1], seed=0)
>>> weights.shape, weights.sum(-1).tolist()
(torch.Size([2, 23]), [23.0, 23.0])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import torch

from metriclearn.evaluation.fit_claims import Claim
from metriclearn.evaluation.heldout import CrossValidation, Model, cross_validate
from metriclearn.evaluation.quantities import matrix_quantities

__all__ = [
    "CONFIDENCE",
    "bootstrap_rows",
    "claim_probabilities",
    "percentile_intervals",
    "quantity_rows",
    "replicate_generator",
    "resample_participants",
    "start_quantities",
]

CONFIDENCE = 0.95


def replicate_generator(seed: int, replicate: int) -> torch.Generator:
    """The generator of replicate `replicate`: seeded from (seed, replicate) by numpy's SeedSequence, so the
    replicates' streams are independent and each one's draws are the same however the run is chunked."""
    state = np.random.SeedSequence([seed, replicate]).generate_state(2, dtype=np.uint32)
    return torch.Generator().manual_seed(int(state[0]) << 32 | int(state[1]))


def resample_participants(n_participants: int, replicates: Sequence[int], seed: int) -> torch.Tensor:
    """How many times each participant is drawn in each replicate: (len(replicates), n_participants), rows summing
    to n_participants."""
    weights = torch.zeros(len(replicates), n_participants, dtype=torch.float64)
    for row, r in enumerate(replicates):
        drawn = torch.randint(n_participants, (n_participants,), generator=replicate_generator(seed, r))
        weights[row].index_add_(0, drawn, torch.ones(n_participants, dtype=torch.float64))
    return weights


def quantity_rows(result: CrossValidation, joint_names: Sequence[str], diagonal: bool = False) -> pd.DataFrame:
    """One row per replicate of a `cross_validate` result: the quantities of its M (`matrix_quantities`; a
    conditional fit's mean M over the questions' starts, then its costs and correlations at each reference start,
    `start_quantities`), its summed KLs, the gaps."""
    quantities = matrix_quantities(result.matrices, joint_names, diagonal) | start_quantities(
        result.at_starts, joint_names
    )
    rows = pd.DataFrame({name: values.numpy() for name, values in quantities.items()})
    for name in result.train:
        rows[f"kl_train_{name}"] = result.train[name].sum(-1).numpy()
        rows[f"kl_heldout_{name}"] = result.heldout[name].sum(-1).numpy()
    rows["kl_gap_heldout"] = rows["kl_heldout_euclidean"] - rows["kl_heldout_learned"]
    rows["kl_gap_heldout_fair"] = rows["kl_heldout_fair_euclidean"] - rows["kl_heldout_learned"]
    rows["questions_answered"] = result.answered.sum(-1).numpy()
    rows["converged"] = result.converged.numpy()
    return rows


def start_quantities(at_starts: Mapping[str, torch.Tensor], joint_names: Sequence[str]) -> dict[str, torch.Tensor]:
    """The costs and correlations of conditional fits' M at reference starts (`CrossValidation.at_starts`: label ->
    (B, d, d)), named ``corr[a,b]@<label>`` (label: ``joint_3=0``): name -> (B,); empty for a constant family."""
    values = {}
    for label, matrices in at_starts.items():
        for name, value in matrix_quantities(matrices, joint_names).items():
            if not name.startswith("M["):
                values[f"{name}@{label}"] = value
    return values


def bootstrap_rows(
    model: Model,
    start: torch.Tensor,
    choices: torch.Tensor,
    participant_counts: torch.Tensor,
    participant_ids: Sequence[str],
    joint_names: Sequence[str],
    replicates: Sequence[int],
    seed: int,
    masks: torch.Tensor,
) -> pd.DataFrame:
    """One row per replicate in `replicates`: its number, its participants (``p07*2``: drawn twice), `quantity_rows`.

    participant_counts (P, n, m) are every participant's own answer counts; masks (k, n) the folds.
    """
    weights = resample_participants(len(participant_ids), replicates, seed)
    counts = torch.einsum("bp,pnm->bnm", weights, participant_counts)
    drawn = [
        ";".join(f"{p}*{int(w)}" if w > 1 else p for p, w in zip(participant_ids, row.tolist()) if w > 0)
        for row in weights
    ]
    rows = quantity_rows(cross_validate(model, start, choices, counts, masks), joint_names, model.diagonal)
    rows.insert(0, "participants", drawn)
    rows.insert(0, "replicate", list(replicates))
    return rows


def percentile_intervals(
    estimates: dict[str, float], replicates: pd.DataFrame, confidence: float = CONFIDENCE
) -> pd.DataFrame:
    """`intervals.csv`: quantity, estimate (on the data as collected), lower, upper (the replicates' percentiles)."""
    tail = (1 - confidence) / 2 * 100
    rows = []
    for name, estimate in estimates.items():
        values = replicates[name].to_numpy(dtype=np.float64)
        lower, upper = np.percentile(values, [tail, 100 - tail])
        rows.append({"quantity": name, "estimate": estimate, "lower": lower, "upper": upper})
    return pd.DataFrame(rows, columns=["quantity", "estimate", "lower", "upper"])


def claim_probabilities(claims: Sequence[Claim], replicates: pd.DataFrame) -> pd.DataFrame:
    """`claims.csv`: claim, probability (the share of replicates in which it holds)."""
    values = {
        name: torch.tensor(replicates[name].to_numpy(dtype=np.float64))
        for name in replicates.columns
        if pd.api.types.is_numeric_dtype(replicates[name])
    }
    return pd.DataFrame(
        [{"claim": c.text, "probability": c.holds(values).double().mean().item()} for c in claims],
        columns=["claim", "probability"],
    )
