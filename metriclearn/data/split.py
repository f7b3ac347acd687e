"""`split_questions`: seeded train/validation splits of question ids (a held-out share or k folds).

>>> split_questions(range(10), val_fraction=0.2, seed=0)
([0, 2, 3, 5, 6, 7, 8, 9], [1, 4])
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["split_questions"]


def split_questions(
    question_ids: Sequence[int],
    val_fraction: float = 0.0,
    folds: int | None = None,
    fold: int | None = None,
    seed: int = 0,
) -> tuple[list[int], list[int]]:
    """Split question ids into (train, val), each sorted, from a seeded permutation.

    With `folds`, the permutation is cut into `folds` near-equal parts and part `fold` is the
    validation set (k-fold; folds = n gives leave-one-question-out). Otherwise the first
    round(val_fraction * n) of the permutation are the validation set (none for 0).

    >>> split_questions(range(10), folds=5, fold=0, seed=0)[1]
    [1, 4]
    """
    ids = [int(q) for q in question_ids]
    n = len(ids)
    if not 0.0 <= val_fraction < 1.0 or not math.isfinite(val_fraction):
        raise MetricLearnError(f"val_fraction={val_fraction!r}; expected a number in [0, 1)")
    if folds is None:
        if fold is not None:
            raise MetricLearnError(f"fold={fold!r} given without folds; set folds=k as well")
        n_val = round(val_fraction * n)
        if val_fraction > 0 and not 1 <= n_val <= n - 1:
            raise MetricLearnError(
                f"val_fraction={val_fraction!r} of {n} questions gives {n_val} validation questions; "
                "expected at least 1 and fewer than all"
            )
    else:
        if val_fraction != 0.0:
            raise MetricLearnError(f"folds={folds!r} and val_fraction={val_fraction!r} both given; use one of them")
        if not isinstance(folds, int) or not 2 <= folds <= n:
            raise MetricLearnError(f"folds={folds!r}; expected an integer in 2..{n} (the number of questions)")
        if not isinstance(fold, int) or not 0 <= fold < folds:
            raise MetricLearnError(f"fold={fold!r}; expected an integer in 0..{folds - 1} with folds={folds}")
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed)).tolist()
    if folds is None:
        val_positions = order[:n_val]
    else:
        val_positions = torch.tensor_split(torch.tensor(order), folds)[fold].tolist()
    val = {ids[p] for p in val_positions}
    return sorted(q for q in ids if q not in val), sorted(val)
