"""How much work the paper's figures do: problems to pick from, starts per solution curve, bootstrap replicates.

`FigureSettings()` is what ``scripts/paper_figures.py`` uses; `FAST` is the same figures from
fewer problems, starts and replicates (the tests' setting, ``--fast``): the same drawings with
less behind their choice of example and their intervals.

>>> FAST.replicates < FigureSettings().replicates
True
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["FAST", "FigureSettings"]


@dataclass(frozen=True)
class FigureSettings:
    """problems: seeded problems per task a shown example is picked from; curve_starts: starts projected onto each
    solution curve; shelf_candidates: seeded bookshelf starts; replicates: participant resamples of Tables I/II's
    intervals; seed: of every draw."""

    problems: int = 60
    curve_starts: int = 24
    shelf_candidates: int = 32
    replicates: int = 200
    seed: int = 0

    def generator(self, offset: int = 0) -> torch.Generator:
        """A generator seeded with seed + offset (each figure its own offset, so figures do not share draws)."""
        return torch.Generator().manual_seed(self.seed + offset)


FAST = FigureSettings(problems=4, curve_starts=4, shelf_candidates=1, replicates=2)
