"""``make bench``: benchmarks that print medians and ratios against a baseline run in the same process.

Each module ``mricath_cli/bench/<area>.py`` defines ``run(quick: bool) -> list[str]`` returning
report lines. Lines made by :func:`row` are also gathered into the closing table (issue 13's
targets: case, measured, target, ratio to the comparator run in the same process, met or not).
Timings live here, never in tests.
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


TABLE_HEADER = "| case | measured | target | comparator (same run) | met |\n|---|---|---|---|---|"


def row(case: str, measured: str, target: str, comparator: str, met: bool | None) -> str:
    """One row of the closing target table (a Markdown table line)."""
    verdict = "—" if met is None else ("met" if met else "**NOT met**")
    return f"| {case} | {measured} | {target} | {comparator} | {verdict} |"
