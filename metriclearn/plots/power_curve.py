"""The power curve: alignment of the recovered metric against the number of participants.

One line per (family, questions) of a `metriclearn.evaluation.recovery.recovery_table`: the
mean alignment over the replicates, with its 95% percentile band, against the participants on
a log axis; dotted lines at the thresholds (0.95 and 0.99) a study designer asks about. Colour
is the number of questions, the line style the family (`metriclearn.plots.save_png` writes it
with bytes that depend only on the table and the renderer).

>>> import pandas as pd
>>> table = pd.DataFrame({"family": ["full"] * 2, "questions": [36] * 2, "participants": [10, 100],
...                       "alignment_mean": [0.9, 0.99], "alignment_low": [0.8, 0.98], "alignment_high": [0.95, 0.995]})
>>> len(recovery_figure(table).axes[0].get_lines())    # one curve and the two thresholds
3
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd
from matplotlib import colormaps
from matplotlib.figure import Figure

from metriclearn.errors import MetricLearnError

__all__ = ["recovery_figure"]

_STYLES = ("-", "--", ":", "-.")
_COLUMNS = ("family", "questions", "participants", "alignment_mean", "alignment_low", "alignment_high")


def recovery_figure(
    table: pd.DataFrame, thresholds: Sequence[float] = (0.95, 0.99), title: str | None = None
) -> Figure:
    """Alignment (mean and 2.5-97.5% band) against participants (log x), a line per (family, questions)."""
    missing = [c for c in _COLUMNS if c not in table.columns]
    if missing:
        raise MetricLearnError(
            f"recovery_figure needs a recovery table with columns {list(_COLUMNS)}; missing {missing}"
        )
    figure = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = figure.add_subplot()
    families = list(dict.fromkeys(table["family"]))
    counts = sorted(set(table["questions"]))
    palette = colormaps["viridis"].resampled(max(2, len(counts)))
    for f, family in enumerate(families):
        for k, q in enumerate(counts):
            rows = table[(table["family"] == family) & (table["questions"] == q)].sort_values("participants")
            if rows.empty:
                continue
            colour = palette(k / max(1, len(counts) - 1) * 0.8)  # stop short of viridis' pale yellow end
            x = rows["participants"].to_numpy()
            ax.fill_between(x, rows["alignment_low"], rows["alignment_high"], color=colour, alpha=0.15, linewidth=0)
            ax.plot(
                x,
                rows["alignment_mean"],
                _STYLES[f % len(_STYLES)],
                color=colour,
                marker="o",
                markersize=3,
                label=f"{family}, {q} questions",
            )
    for threshold in thresholds:
        ax.axhline(threshold, color="0.4", linestyle=":", linewidth=0.8)
        ax.annotate(
            f"{threshold:g}",
            (1.0, threshold),
            xycoords=("axes fraction", "data"),
            fontsize=7,
            color="0.3",
            ha="right",
            va="bottom",
        )
    ax.set_xscale("log")
    ax.set_xlabel("participants")
    ax.set_ylabel("alignment tr(M M̂) / (‖M‖ ‖M̂‖)")
    ax.set_title(title if title is not None else "recovery of the planted metric (mean, 95% band)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, which="both", linewidth=0.3, alpha=0.5)
    return figure
