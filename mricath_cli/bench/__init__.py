"""``make bench``: benchmarks that print medians and ratios against a baseline run in the same process.

Each module ``mricath_cli/bench/<area>.py`` defines ``run(quick: bool) -> list[str]`` returning
report lines. Timings live here, never in tests.
"""

from __future__ import annotations

import statistics
import time
from typing import Callable


def median_time(fn: Callable[[], object], repeat: int = 7, number: int = 1, warmup: int = 1) -> float:
    """Median wall time of ``fn`` in seconds over ``repeat`` runs of ``number`` calls."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        ts.append((time.perf_counter() - t0) / number)
    return statistics.median(ts)


def row(name: str, measured: str, target: str, ratio: str, met: bool | None) -> str:
    """One line of the issue-13 table: ``name | measured | target | ratio | met?``."""
    return f"{name} | {measured} | {target} | {ratio} | {'-' if met is None else 'met' if met else 'NOT met'}"
