"""Timing shared by the benchmarks: the best of several wall-clock runs (the least
disturbed by the other work of a shared machine)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best(f: Callable[[], object], runs: int = 3) -> float:
    """Fewest seconds ``f()`` took over ``runs`` calls."""
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)
