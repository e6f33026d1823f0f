"""Where ``make test``'s time goes (issue 23): a pytest plugin that ``make suite-timing`` loads, never ``make test``.

It measures and asserts nothing about the tests; it reports:

- the span from ``pytest_configure`` to the session's start in the controller: on a checkout without a numba cache that is the kernels'
  warm-up (tests/conftest.py), which pytest's own session time leaves out: its wall and its subprocesses' CPU;
- each test's CPU seconds (setup + call + teardown), one JSON line per test in ``MRICATH_SUITE_CPU`` (default
  ``build/suite-cpu.jsonl``, rewritten per run): ``self_s`` (``time.process_time`` of the worker, every thread),
  ``children_s`` (user + sys of the subprocesses it waited for, ``resource.RUSAGE_CHILDREN``), ``worker``, and
  ``end_unix_s``. CPU, not wall: on a shared machine the wall clock measures the neighbours too;
- at the end, the tests' CPU in all and the files that took most of it.
"""

from __future__ import annotations

import json
import os
import resource
import time
from collections import Counter
from pathlib import Path

import pytest

_CONFIGURE: list[tuple[float, float]] = []  # (wall s, subprocesses' CPU s): the controller's configure → session start


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _path() -> Path:
    return Path(os.environ.get("MRICATH_SUITE_CPU", "build/suite-cpu.jsonl"))


_START: list[tuple[float, float]] = []
_CACHED: list[bool] = []  # a numba cache was there at the start: no warm-up ran


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    """The span starts before every other plugin's pytest_configure (conftest's warm-up among them)..."""
    if hasattr(config, "workerinput"):
        return
    _path().parent.mkdir(parents=True, exist_ok=True)
    _path().write_text("")
    _CACHED.append(any(Path(config.rootpath, "mricath_cli").rglob("*.nbi")))  # conftest skips the warm-up then
    _START.append((time.perf_counter(), _children_cpu()))


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """... and ends as the session starts (before xdist starts its workers)."""
    if _START:
        t0, c0 = _START.pop()
        _CONFIGURE.append((time.perf_counter() - t0, _children_cpu() - c0))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    t0, c0 = time.process_time(), _children_cpu()
    try:
        return (yield)
    finally:
        rec = {"nodeid": item.nodeid, "self_s": round(time.process_time() - t0, 3),
               "children_s": round(_children_cpu() - c0, 3),
               "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"), "end_unix_s": round(time.time(), 2)}
        rec["cpu_s"] = round(rec["self_s"] + rec["children_s"], 3)
        with open(_path(), "a", encoding="utf-8") as f:  # one short line per write: the workers' appends stay whole
            f.write(json.dumps(rec) + "\n")


def pytest_terminal_summary(terminalreporter):
    if not _CONFIGURE:  # a worker
        return
    wall, cpu = _CONFIGURE[0]
    w = terminalreporter.write_line
    what = "no numba warm-up (the cache was there)" if _CACHED[0] else "the numba warm-up"
    w(f"before the session (pytest_configure: {what}): {wall:.1f} s wall, {cpu:.1f} s CPU in subprocesses")
    rows = [json.loads(line) for line in _path().read_text().splitlines() if line]
    by_file = Counter()
    for r in rows:
        by_file[r["nodeid"].split("::")[0]] += r["cpu_s"]
    w(f"tests' CPU: {sum(r['cpu_s'] for r in rows):.1f} s over {len(rows)} tests "
      f"({sum(r['children_s'] for r in rows):.1f} s in their subprocesses); per test in {_path()}")
    for f, s in by_file.most_common(8):
        w(f"  {s:6.1f} s  {f}")
