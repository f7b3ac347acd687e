"""The torch thread count for the duration of a call: `project`'s `threads` option and `metriclearn-train`'s `threads`.

The solver's work is many small batched operations (rows of 3 to 10 doubles), each a few
microseconds. With more intra-op threads than idle cores, OpenMP's workers wait for each other
at every operation: on a shared machine (another process busy on one of the cores) a solve with
torch's default of one thread per core slows down, one with a single thread does not
(`scripts/bench_projection.py --load` measures both; the rates are in docs/benchmarks.md).
One thread is therefore `project`'s default; `threads=None` leaves torch's setting alone.

>>> before = torch.get_num_threads()
>>> with torch_threads(1):
...     torch.get_num_threads()
1
>>> torch.get_num_threads() == before
True
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

__all__ = ["torch_threads"]


@contextmanager
def torch_threads(count: int | None) -> Iterator[None]:
    """Run the body with `count` torch intra-op threads (None: unchanged), restoring the previous
    count afterwards, also when the body raises."""
    if count is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
