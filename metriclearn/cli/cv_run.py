"""``evaluation=cv``: `run_cv`, the held-out KL of the learned metric and the baselines; writes ``cv.json``.

`cross_validate` on the data as collected, by question folds (``evaluation.folds``: k or
``loqo``); the summary holds each method's summed and mean KL on the training and held-out
questions and the held-out gaps to the (fair) Euclidean metric (`GAPS`) with their paired
standard errors.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from metriclearn.evaluation.heldout import CrossValidation, cross_validate, fold_masks, parse_folds
from metriclearn.evaluation.setup import EvaluationData
from metriclearn.learning.durable_files import write_json
from metriclearn.model.choice_model import choice_probabilities

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

__all__ = ["GAPS", "run_cv"]

GAPS = ("kl_gap_heldout", "kl_gap_heldout_fair")  # the evaluation's own quantities, beside the metric's


def _kl_summary(result: CrossValidation, b: int = 0) -> dict[str, Any]:
    n = int(result.answered[b].sum())
    summary: dict[str, Any] = {}
    for split, table in (("train", result.train), ("heldout", result.heldout)):
        for name, kl in table.items():
            summary[f"kl_{split}_{name}"] = kl[b].sum().item()
            summary[f"kl_{split}_{name}_mean"] = kl[b].sum().item() / n
    for gap, baseline in zip(GAPS, ("euclidean", "fair_euclidean")):
        # paired by question: the standard error of the summed gap from the per-question differences
        difference = result.heldout[baseline][b] - result.heldout["learned"][b]
        summary[gap] = difference.sum().item()
        summary[f"{gap}_se"] = (difference.std() * n**0.5).item() if n > 1 else None
    return summary


def _references(data: EvaluationData) -> dict[str, torch.Tensor]:
    """The fixed models cv scores beside the fits, for simulated data: the truth (the simulation's own answer
    probabilities) and the population metric in the paper's model (beta 1, no lapse, no Euclidean-minded group)."""
    if data.truth is None:
        return {}
    population = choice_probabilities(data.population_metric, data.start, data.choices, data.model.continuous)
    return {"truth": data.truth, "population_metric": population}


def run_cv(
    data: EvaluationData,
    settings: Mapping[str, Any],
    folder: Path,
    seed: int,
    progress: bool,
    writer: SummaryWriter | None,
) -> dict[str, Any]:
    """Held-out KL of the learned metric and the baselines on the data as collected; writes cv.json."""
    n = len(data.question_ids)
    k = parse_folds(settings["folds"], n)
    masks = fold_masks(n, k, seed)
    result = cross_validate(data.model, data.start, data.choices, data.counts[None], masks, _references(data))
    summary = {
        "folds": settings["folds"],
        "n_folds": k,
        **_kl_summary(result),
        "fair_euclidean_scale": result.fair_scale[0].item(),
        "converged": bool(result.converged[0]),
    }
    per_question = {name: kl[0].tolist() for name, kl in result.heldout.items()}
    record = {
        **summary,
        "question_ids": data.question_ids,
        "fold_questions": [[data.question_ids[i] for i in mask.nonzero().flatten().tolist()] for mask in masks],
        "heldout_kl_per_question": per_question,
        "matrix": result.matrices[0].tolist(),
    }
    if data.model.conditional:  # "matrix" is then the mean of M(q_s) over the questions' starts
        record["matrices_at_starts"] = {label: m[0].tolist() for label, m in result.at_starts.items()}
    write_json(folder / "cv.json", record)
    if writer is not None:
        for split in ("train", "heldout"):
            writer.add_scalars(f"cv/kl_{split}", {name: summary[f"kl_{split}_{name}"] for name in result.heldout}, 0)
    return summary
