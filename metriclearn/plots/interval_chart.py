"""Bootstrap intervals as a figure: one row per quantity, the estimate as a dot, its 95% interval as a bar.

Panels group the quantities of `intervals.csv` by kind (M's off-diagonal entries, the joint costs,
which are its diagonal, the correlations, the held-out KL gaps), each with a zero line, so "which entries are surely not
zero" reads at a glance. A mixture's quantities (``c<k>.<quantity>``,
`metriclearn.evaluation.mixture_bootstrap.mixture_quantities`) get a panel of every component's
weight, one of the free components' betas, then each component's panels of its kinds, titled by the
component's family where `families` names them ("component 1 (full): correlations").

>>> import pandas as pd
>>> table = pd.DataFrame({"quantity": ["cost[a]", "cost[b]", "corr[a,b]"], "estimate": [0.6, 0.8, 0.3],
...                       "lower": [0.5, 0.7, -0.1], "upper": [0.7, 0.9, 0.6]})
>>> [axes.get_title() for axes in interval_figure(table).axes]
["joint costs (M's diagonal)", 'correlations']
>>> mixture = pd.DataFrame({"quantity": ["c1.weight", "c2.weight", "c1.beta", "c2.beta", "c1.corr[a,b]"],
...                         "estimate": [0.4, 0.6, 2.0, 1.0, 0.9], "lower": [0.3, 0.5, 1.5, 0.8, 0.8],
...                         "upper": [0.5, 0.7, 2.5, 1.2, 0.95]})
>>> [axes.get_title() for axes in interval_figure(mixture).axes]
['mixing weights', 'decisiveness beta (||M_k||_F)', 'component 1: correlations']
>>> interval_figure(mixture, families=["full", "euclidean"]).axes[-1].get_title()
'component 1 (full): correlations'
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import pandas as pd
from matplotlib.figure import Figure

from metriclearn.errors import MetricLearnError

__all__ = ["interval_figure"]

_PANELS = (
    ("M[", "entries of M off the diagonal (||M||_F = 1)"),
    ("cost[", "joint costs (M's diagonal)"),
    ("corr[", "correlations"),
    ("kl_", "held-out KL gaps (baseline - learned)"),
)


def _diagonal_entry(name: str) -> bool:
    """M[a,a]: the same number as cost[a], which has its own panel."""
    if not name.startswith("M["):
        return False
    first, second = name[2:-1].split(",")
    return first == second


_COMPONENT = re.compile(r"c(\d+)\.(.+)")
_MIXTURE_PANELS = (("weight", "mixing weights"), ("beta", "decisiveness beta (||M_k||_F)"))


def _panel(name: str, families: Sequence[str] = ()) -> tuple[int, int, str] | None:
    """Where a quantity goes: (group, kind, the panel's title), sorted in the figure's order, or None (no known
    kind). Group 0: a mixture's weights and betas; 1: a single model's kinds; 1 + k: component k's kinds, titled
    with its family `families[k - 1]` where given."""
    component = _COMPONENT.fullmatch(name)
    if component is not None:
        k, rest = int(component.group(1)), component.group(2)
        for kind, (key, label) in enumerate(_MIXTURE_PANELS):
            if rest == key:
                return (0, kind, label)
        inner = _panel(rest)
        named = f"component {k} ({families[k - 1]})" if k <= len(families) else f"component {k}"
        return None if inner is None or inner[0] != 1 else (1 + k, inner[1], f"{named}: {inner[2]}")
    for kind, (prefix, label) in enumerate(_PANELS):
        if name.startswith(prefix):
            return (1, kind, label)
    return None


def _panels(table: pd.DataFrame, families: Sequence[str]) -> list[tuple[str, pd.DataFrame]]:
    """The panels (title, rows) of an intervals table in order; M[a,a] (the same number as cost[a]) left out."""
    shown = table[~table["quantity"].map(lambda name: _diagonal_entry(_COMPONENT.sub(r"\2", name)))]
    where = shown["quantity"].map(lambda name: _panel(name, families))
    return [(key[2], shown[where.map(key.__eq__)]) for key in sorted(set(where.dropna()))]


def interval_figure(table: pd.DataFrame, title: str | None = None, families: Sequence[str] = ()) -> Figure:
    """The figure of an intervals table (columns quantity, estimate, lower, upper), one panel per kind present;
    `families`: a mixture's component families in order (c1, c2, ...), named in its components' panel titles."""
    missing = [c for c in ("quantity", "estimate", "lower", "upper") if c not in table.columns]
    if missing:
        raise MetricLearnError(
            f"an intervals table needs the columns quantity, estimate, lower, upper; {missing} missing"
        )
    panels = _panels(table, families)
    if not panels:
        raise MetricLearnError(
            f"no quantity of a known kind in {table['quantity'].tolist()}; expected M[..], cost[..], corr[..], kl_.."
        )
    heights = [max(1.2, 0.32 * len(rows) + 0.6) for _, rows in panels]
    figure = Figure(figsize=(6.4, sum(heights) + 0.6), layout="constrained")
    axes_list = figure.subplots(len(panels), 1, gridspec_kw={"height_ratios": heights}, squeeze=False)[:, 0]
    for axes, (label, rows) in zip(axes_list, panels):
        y = list(range(len(rows)))[::-1]
        # a percentile interval need not contain the estimate (few replicates, skewed quantities): drawn apart
        axes.hlines(y, rows["lower"], rows["upper"], color="0.3", linewidth=2)
        axes.plot(rows["estimate"], y, "o", color="tab:orange")
        axes.axvline(0.0, color="0.6", linewidth=0.8, linestyle="--")
        axes.set_yticks(y, rows["quantity"].tolist())
        axes.set_title(label, fontsize=10)
    if title:
        figure.suptitle(title, fontsize=11)
    return figure
