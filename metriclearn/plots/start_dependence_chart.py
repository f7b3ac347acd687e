"""The start-dependence experiment's bars: the held-out KL of each fit (a band's metric or the pooled one) per band.

One group of bars per held-out band (`metriclearn.analysis.start_dependence`), one bar per fit,
each the mean over the draws of the summed held-out KL: a band's own metric scores lowest on its
own questions where one constant metric does not suit every start.

>>> import pandas as pd
>>> heldout = pd.DataFrame({"draw": [0, 0, 0, 0], "fit": ["a", "a", "pooled", "pooled"],
...                         "eval_region": ["a", "b", "a", "b"], "kl": [1.0, 3.0, 2.0, 2.0]})
>>> len(heldout_bars_figure(heldout).axes[0].patches)    # 2 fits x 2 held-out bands
4
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["heldout_bars_figure"]


def heldout_bars_figure(heldout: pd.DataFrame) -> Figure:
    """Bars of the mean summed held-out KL: heldout has the columns fit, eval_region, kl (a row per draw, fit, band)."""
    table = heldout.pivot_table(index="eval_region", columns="fit", values="kl", aggfunc="mean")
    figure = Figure(figsize=(7, 3.5), layout="constrained")
    ax = figure.add_subplot()
    width = 0.8 / len(table.columns)
    for k, fit in enumerate(table.columns):
        ax.bar(np.arange(len(table)) + k * width, table[fit], width, label=f"fitted on {fit}")
    ax.set_xticks(np.arange(len(table)) + 0.4 - width / 2, [f"held out: {r}" for r in table.index])
    ax.set_ylabel("summed held-out KL")
    ax.legend(fontsize=8)
    return figure
