"""The KL of Tables I/II as bars: per (criterion, task) cell the Euclidean and learned KL, the paper's beside them.

The input is a long table, one row per bar: robot, criterion, task, bar (its label, e.g.
``Euclidean``, ``full``, ``held-out full``), kl, and lower/upper (a 95% interval, NaN where the
bar has none). One panel per robot; in each cell the bars keep the table's order, then come the
paper's two numbers (`metriclearn.simulation.paper_tables.PAPER_KL`, hatched, no interval: the paper gives
none). Euclidean bars are gray, learned ones orange (diagonal darker), as in the arm drawings; held-out bars are paler.

>>> import pandas as pd
>>> bars = pd.DataFrame({"robot": ["planar3"] * 2, "criterion": ["closeness"] * 2, "task": ["contraction"] * 2,
...                      "bar": ["Euclidean", "full"], "kl": [26.7, 1.26], "lower": [20.0, float("nan")],
...                      "upper": [30.0, float("nan")]})
>>> with_paper_bars(bars)["bar"].tolist()
['Euclidean', 'full', 'paper Euclidean', 'paper full']
>>> len(kl_bars_figure(bars).axes)
1
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from metriclearn.errors import MetricLearnError
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL

__all__ = ["BAR_COLUMNS", "kl_bars_figure", "with_paper_bars"]

BAR_COLUMNS = ("robot", "criterion", "task", "bar", "kl", "lower", "upper")


def with_paper_bars(bars: pd.DataFrame) -> pd.DataFrame:
    """`bars` with the paper's Euclidean and learned KL appended for each of its cells that the paper has."""
    cells = bars[["robot", "criterion", "task"]].drop_duplicates().itertuples(index=False)
    paper = [
        {"robot": r, "criterion": c, "task": t, "bar": label, "kl": value, "lower": np.nan, "upper": np.nan}
        for r, c, t in cells
        if t in PAPER_KL.get(r, {}).get(c, {})
        for label, value in zip(("paper Euclidean", f"paper {PAPER_FAMILY[r]}"), PAPER_KL[r][c][t])
    ]
    return pd.concat([bars, pd.DataFrame(paper, columns=list(BAR_COLUMNS))], ignore_index=True) if paper else bars


def _style(label: str) -> dict:
    """Gray for a Euclidean bar, orange for a learned one (darker for diagonal), paler held out, hatched the paper's."""
    family = label.removeprefix("paper ").removeprefix("held-out ")
    colour = np.asarray(
        to_rgb(
            "#999999" if "euclidean" in family.lower() else "#b35900" if family.startswith("diagonal") else "#ff7f0e"
        )
    )
    if label.startswith("held-out"):
        colour = (colour + 1.0) / 2
    return {
        "color": tuple(colour),
        "hatch": "///" if label.startswith("paper") else None,
        "edgecolor": "black",
        "linewidth": 0.5,
    }


def kl_bars_figure(bars: pd.DataFrame, paper: bool = True, title: str | None = None) -> Figure:
    """One panel per robot: grouped bars per (criterion, task), error bars where lower/upper are given."""
    missing = [c for c in BAR_COLUMNS if c not in bars.columns]
    if missing:
        raise MetricLearnError(f"kl_bars_figure needs the columns {list(BAR_COLUMNS)}; {missing} missing")
    if bars.empty:
        raise MetricLearnError("kl_bars_figure: no bars; expected at least one row")
    table = with_paper_bars(bars) if paper else bars
    robots = list(dict.fromkeys(table["robot"]))
    figure = Figure(figsize=(7.5, 2.9 * len(robots) + 0.4), layout="constrained")
    axes = figure.subplots(len(robots), 1, squeeze=False)[:, 0]
    labels_drawn: dict[str, dict] = {}
    for ax, robot in zip(axes, robots):
        rows = table[table["robot"] == robot]
        cells = list(dict.fromkeys(zip(rows["criterion"], rows["task"])))
        labels = list(dict.fromkeys(rows["bar"]))
        width = 0.8 / len(labels)
        for k, label in enumerate(labels):
            part = rows[rows["bar"] == label].set_index(["criterion", "task"]).reindex(cells)
            x = np.arange(len(cells)) - 0.4 + width * (k + 0.5)
            style = labels_drawn.setdefault(label, _style(label))
            ax.bar(x, part["kl"].to_numpy(float), width, **style)
            interval = part["lower"].notna() & part["upper"].notna()
            if interval.any():
                value = part["kl"].to_numpy(float)[interval]
                spread = np.stack(
                    [value - part["lower"].to_numpy(float)[interval], part["upper"].to_numpy(float)[interval] - value]
                )
                ax.errorbar(
                    x[interval.to_numpy()],
                    value,
                    yerr=np.clip(spread, 0.0, None),
                    fmt="none",
                    ecolor="black",
                    elinewidth=0.9,
                    capsize=2,
                )
        ax.set_xticks(np.arange(len(cells)), [f"{c}\n{t}" for c, t in cells], fontsize=7)
        ax.set_ylabel("summed KL")
        ax.set_title(robot, fontsize=9)
        ax.grid(True, axis="y", linewidth=0.3, alpha=0.5)
    handles = [
        Patch(facecolor=s["color"], hatch=s["hatch"], edgecolor="black", label=label)
        for label, s in labels_drawn.items()
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=min(6, len(handles)), fontsize=7, frameon=False)
    figure.suptitle(
        title if title is not None else "KL divergence, Euclidean vs learned (bars: 95% intervals where known)",
        fontsize=10,
    )
    return figure
