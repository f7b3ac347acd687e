"""Paired intervals and the verdict of the start-dependence comparison over study sizes.

`paired_gains` gives, per (factor, model) and quantity, a model's gain over the constant metric
on the same draw and split, with its mean and 95% Student-t interval over the draws
(`t_intervals.mean_interval`): for ``kl`` the constant's held-out KL minus the model's, for
``loglik_per_answer`` the model's held-out log-likelihood per answer minus the constant's, so a
positive gain is better than constant for both. `smallest_gain` is the smallest study size
whose gain interval lies above 0 (None: none), `no_worse` whether the interval reaches 0 or
above at a size (the model's KL minus the constant's includes 0 or lies below it).
`correlation_intervals` gives the fitted corr[joint_2, joint_4] per (factor, model, where) over
the draws, and `within_bands` whether the conditional's curve at each band's centre lies within
that band's per-band interval.

>>> scores = pd.DataFrame({"factor": [1] * 4 + [3] * 4, "draw": [0, 0, 1, 1] * 2, "model": ["constant", "conditional"] * 4,
...                        "kl": [5.0, 5.5, 6.0, 5.9, 5.0, 4.0, 6.0, 4.9], "loglik_per_answer": [0.0] * 8})
>>> gains = paired_gains(scores)
>>> gains[gains.quantity == "kl"][["factor", "mean"]].values.round(2).tolist()
[[1.0, -0.2], [3.0, 1.05]]
>>> smallest_gain(gains, "conditional", "kl"), no_worse(gains, "conditional", "kl", 1)
(3, True)
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from metriclearn.analysis.t_intervals import mean_interval
from metriclearn.errors import MetricLearnError

__all__ = ["QUANTITIES", "correlation_intervals", "no_worse", "paired_gains", "smallest_gain", "within_bands"]

#: quantity -> its sign in a gain over the constant metric (lower KL, higher log-likelihood is better).
QUANTITIES = {"kl": -1.0, "loglik_per_answer": 1.0}
BASELINE = "constant"


def _interval(values: np.ndarray) -> dict[str, float]:
    mean, low, high = mean_interval(values)
    return {"mean": mean, "lower": low, "upper": high, "draws": len(values)}


def paired_gains(scores: pd.DataFrame) -> pd.DataFrame:
    """Per (factor, model other than constant, quantity): the gain over the constant metric paired by draw, with its
    mean, lower, upper (95%) and draws. scores: factor, draw, model and the `QUANTITIES` columns."""
    rows = []
    for factor, cell in scores.groupby("factor"):
        table = cell.pivot(index="draw", columns="model")
        for model in [m for m in cell["model"].unique() if m != BASELINE]:
            for quantity, sign in QUANTITIES.items():
                gain = sign * (table[quantity][model] - table[quantity][BASELINE]).to_numpy(dtype=np.float64)
                rows.append({"factor": factor, "model": model, "quantity": quantity} | _interval(gain))
    return pd.DataFrame(rows)


def _rows(gains: pd.DataFrame, model: str, quantity: str) -> pd.DataFrame:
    rows = gains[(gains["model"] == model) & (gains["quantity"] == quantity)].sort_values("factor")
    if rows.empty:
        raise MetricLearnError(f"no paired gain of model {model!r} in {quantity!r}; have {sorted(set(gains['model']))}")
    return rows


def smallest_gain(gains: pd.DataFrame, model: str, quantity: str) -> int | None:
    """The smallest factor at which `model`'s gain in `quantity` has its interval above 0; None if at none."""
    rows = _rows(gains, model, quantity)
    above = rows[rows["lower"] > 0]
    return None if above.empty else int(above["factor"].iloc[0])


def no_worse(gains: pd.DataFrame, model: str, quantity: str, factor: int) -> bool:
    """Whether `model`'s gain interval at `factor` reaches 0 or lies above it (it is not shown worse)."""
    rows = _rows(gains, model, quantity)
    row = rows[rows["factor"] == factor]
    if row.empty:
        raise MetricLearnError(f"factor {factor} not compared; have factors {rows['factor'].tolist()}")
    return bool(row["upper"].iloc[0] >= 0)


def correlation_intervals(correlations: pd.DataFrame) -> pd.DataFrame:
    """Per (factor, model, where, yaw): corr[joint_2, joint_4]'s mean, lower, upper over the draws. correlations:
    factor, draw, model, where, yaw, corr."""
    rows = []
    keys = ["factor", "model", "where", "yaw"]
    for key, cell in correlations.fillna({"yaw": math.inf}).groupby(keys, sort=False):
        rows.append(dict(zip(keys, key)) | _interval(cell["corr"].to_numpy(dtype=np.float64)))
    return pd.DataFrame(rows).replace({"yaw": {math.inf: math.nan}})


def within_bands(intervals: pd.DataFrame) -> pd.DataFrame:
    """Per (factor, band): the conditional curve's mean corr at the band's centre (the nearest grid yaw), the band's
    per-band interval and whether it lies within. intervals: `correlation_intervals`' table."""
    rows = []
    for factor, cell in intervals.groupby("factor"):
        curve = cell[cell["model"] == "conditional"]
        for _, band in cell[cell["model"] == "per-band"].iterrows():
            nearest = curve.iloc[int(np.argmin(np.abs(curve["yaw"].to_numpy() - band["yaw"])))]
            inside = band["lower"] <= nearest["mean"] <= band["upper"]
            rows.append(
                {"factor": factor, "band": band["where"], "conditional": nearest["mean"]}
                | {
                    "band_mean": band["mean"],
                    "band_lower": band["lower"],
                    "band_upper": band["upper"],
                    "within": inside,
                }
            )
    return pd.DataFrame(rows)
