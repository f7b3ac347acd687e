"""Student-t intervals of a mean over independent draws: mean +- t_{(1+c)/2, R-1} * sd / sqrt(R).

The t quantile comes from the exact distribution function of Student's t with an integer number
of degrees of freedom (Abramowitz & Stegun 26.7.3-4), inverted by bisection: no SciPy at run time.

>>> round(t_quantile(0.975, 4), 4)
2.7764
>>> [round(v, 4) for v in mean_interval([1.0, 2.0, 3.0])]
[2.0, -0.4841, 4.4841]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from metriclearn.errors import MetricLearnError

__all__ = ["t_central_probability", "t_quantile", "mean_interval"]


def t_central_probability(t: float, df: int) -> float:
    """P(|T| <= t) for T ~ Student t with `df` (integer >= 1) degrees of freedom, t >= 0."""
    theta = math.atan(t / math.sqrt(df))
    c2 = math.cos(theta) ** 2
    if df % 2 == 1:
        # (2/pi) [theta + sin cos (1 + 2/3 cos^2 + (2*4)/(3*5) cos^4 + ...)], df - 3 powers of cos at most
        term, series = 1.0, 1.0 if df > 1 else 0.0
        for k in range(1, (df - 1) // 2):
            term *= (2 * k) / (2 * k + 1) * c2
            series += term
        return 2 / math.pi * (theta + math.sin(theta) * math.cos(theta) * series)
    # sin [1 + 1/2 cos^2 + (1*3)/(2*4) cos^4 + ...], df - 2 powers of cos at most
    term, series = 1.0, 1.0
    for k in range(1, df // 2):
        term *= (2 * k - 1) / (2 * k) * c2
        series += term
    return math.sin(theta) * series


def t_quantile(p: float, df: int) -> float:
    """The p-quantile (0.5 < p < 1) of Student's t with `df` degrees of freedom, to 1e-12."""
    if not 0.5 < p < 1 or df < 1 or int(df) != df:
        raise MetricLearnError(f"t_quantile(p={p!r}, df={df!r}); expected 0.5 < p < 1 and an integer df >= 1")
    low, high = 0.0, 1.0
    while t_central_probability(high, df) < 2 * p - 1:
        high *= 2
    while high - low > 1e-12 * max(1.0, high):
        middle = (low + high) / 2
        low, high = (middle, high) if t_central_probability(middle, df) < 2 * p - 1 else (low, middle)
    return (low + high) / 2


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): the mean of R >= 2 values and its Student-t interval at `confidence`."""
    values = [float(v) for v in values]
    r = len(values)
    if r < 2:
        raise MetricLearnError(f"an interval needs at least 2 draws, got {r}")
    mean = sum(values) / r
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (r - 1))
    half = t_quantile((1 + confidence) / 2, r - 1) * sd / math.sqrt(r)
    return mean, mean - half, mean + half
