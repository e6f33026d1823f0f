"""Test helper: run a deterministic library function once per distinct input within a block of tests.

For tests that call the same expensive, pure step on the same data many times (the board detection and the rig
calibration of one synthetic experiment, in every reconstruct test of a module): the first call with given
arguments runs the real function; a later call with the same arguments, pickled byte for byte, gets a deep copy
of that result. Equal pickles mean equal values, so a hit returns exactly what the function would return; a miss
(any difference in any argument) runs the function. Exceptions are not cached (the call runs again)."""

from __future__ import annotations

import contextlib
import copy
import hashlib
import pickle
from typing import Iterator


def _memo(fn, cache: dict, counts: dict):
    def wrapper(*args, **kwargs):
        key = hashlib.sha256(pickle.dumps((args, sorted(kwargs.items())), protocol=5)).digest()
        if key not in cache:
            counts["run"] += 1
            cache[key] = copy.deepcopy(fn(*args, **kwargs))
        else:
            counts["hit"] += 1
        return copy.deepcopy(cache[key])  # the caller may change what it gets (the stages do)

    wrapper.__wrapped__ = fn
    return wrapper


@contextlib.contextmanager
def memoized(*targets) -> Iterator[dict]:
    """Within the block, each ``(module, name)`` function of ``targets`` is memoized (module doc); yields
    ``{name: {"run": n, "hit": m}}``. The module attributes are restored on exit."""
    import pytest

    mp = pytest.MonkeyPatch()
    stats = {}
    try:
        for module, name in targets:
            stats[name] = {"run": 0, "hit": 0}
            mp.setattr(module, name, _memo(getattr(module, name), {}, stats[name]))
        yield stats
    finally:
        mp.undo()
