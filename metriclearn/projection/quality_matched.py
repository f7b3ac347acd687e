"""The quality-matched comparison of a global solver with a local one restarted until it is as good.

A local solver (SLSQP from one start) reaches the best known optimum of a problem with rate p;
the global solver with rate r. `starts_to_match` is the number k of independent local starts
that reach it with rate r, and `quality_matched_ratio` how many times faster the global solver
is than k local starts: k times the local solver's time per start over the global solver's time
per problem (the benchmarks of `scripts/bench_projection.py`).

>>> k = starts_to_match(0.5, 0.99, 1000)
>>> k, quality_matched_ratio(k, seconds_per_problem=0.01, seconds_per_start=0.002)
(7, 1.4)
"""

from __future__ import annotations

import math

__all__ = ["quality_matched_ratio", "starts_to_match"]


def starts_to_match(p: float, r: float, n: int) -> float:
    """k = ceil(ln(1 - r) / ln(1 - p)): how many independent starts of a method that reaches the best known optimum
    with rate p it takes to reach it with rate r.

    A measured r = 1 on n problems counts as 1 - 1/(2n) (the rate is only known to that); p = 0 never matches (inf);
    p >= r takes one start.

    >>> starts_to_match(0.5, 0.99, 1000), starts_to_match(0.5, 1.0, 1000), starts_to_match(0.0, 0.9, 10)
    (7, 11, inf)
    """
    r = min(r, 1 - 1 / (2 * n))
    if p >= r:
        return 1
    if p <= 0:
        return math.inf
    return math.ceil(math.log(1 - r) / math.log(1 - p))


def quality_matched_ratio(k: float, seconds_per_problem: float, seconds_per_start: float) -> float:
    """k local starts' time over the global solver's: k * seconds_per_start / seconds_per_problem (inf for k = inf)."""
    return k * seconds_per_start / seconds_per_problem
