"""Timing for benchmarks: the median of several runs (this machine is shared and noisy).

Examples
--------
>>> seconds, result = median_seconds(lambda k: sum(range(1000)), repeats=3)
>>> seconds > 0, result
(True, 499500)
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable


def median_seconds(fn: Callable[[int], Any], repeats: int,
                   excluded: Callable[[Any], float] = lambda result: 0.0) -> tuple[float, Any]:
    """Runs ``fn(k)`` for k = 0 .. repeats-1; returns the median wall time and the last result.

    ``excluded(result)`` is time inside a run that is not to be counted (a render's load and build).

    Examples
    --------
    >>> seconds, _ = median_seconds(lambda k: time.sleep(0.01), repeats=3, excluded=lambda r: 0.005)
    >>> 0.004 < seconds < 0.5
    True
    """
    times, result = [], None
    for k in range(repeats):
        start = time.perf_counter()
        result = fn(k)
        times.append(time.perf_counter() - start - excluded(result))
    return statistics.median(times), result
