"""Timing shared by the benchmark scripts: medians of repeats (shared, noisy machines)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def timed(fn: Callable[[], T], repeats: int) -> tuple[float, T]:
    """Median wall time (s) of `repeats` calls of `fn`, and the last call's result."""
    times = []
    out = fn()  # the result is also what a caller checks; the warm-up call is not timed
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
