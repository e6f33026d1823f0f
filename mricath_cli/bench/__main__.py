"""Run every benchmark module: ``python -m mricath_cli.bench [--quick] [area ...]``."""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    wanted = [a for a in argv if not a.startswith("-")]
    import mricath_cli.bench as pkg

    names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))
    if wanted:
        names = [n for n in names if n in wanted]
    from . import TABLE_HEADER

    print(f"mricath benchmarks ({'quick' if quick else 'full'}); medians of repeated runs; ratios measured in this process")
    rows = []
    for name in names:
        mod = importlib.import_module(f"mricath_cli.bench.{name}")
        t0 = time.perf_counter()
        print(f"\n== {name} ==")
        for line in mod.run(quick):
            print(line, flush=True)
            if line.startswith("| "):
                rows.append(line)
        print(f"({name}: {time.perf_counter() - t0:.1f} s)")
    if rows:
        print("\n== targets ==\n" + TABLE_HEADER)
        print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
