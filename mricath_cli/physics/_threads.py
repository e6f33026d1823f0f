"""BLAS thread limits scoped around the solvers, whatever the import order (threadpoolctl).

mricath's linear algebra is on many small matrices (≤ 200×200), where a multithreaded
BLAS only adds contention: on a loaded 2-core machine rod solves ran 10–30× slower with
OpenBLAS's default threads. Environment variables only work if set before numpy is
imported, which a user's script rarely does, and they leak into the user's environment
and child processes. Instead every public solver runs inside a single-thread BLAS limit
(:func:`single_threaded`), restored on return; the ``mricath`` command also sets the
variables for its own process before numpy loads (``main.py``).
"""

from __future__ import annotations

import functools
import threading

_libs = None
_inside = threading.local()


def _blas_libs():
    """The BLAS library controllers of threadpoolctl, found once (inspecting the loaded libraries costs ~1 ms)."""
    global _libs
    if _libs is None:
        from threadpoolctl import ThreadpoolController

        _libs = ThreadpoolController().select(user_api="blas").lib_controllers
    return _libs


def single_threaded(fn):
    """Run ``fn`` with BLAS limited to one thread (nested calls keep the limit), then restore it.

    Only libraries not already at one thread are touched, through threadpoolctl's cached
    library controllers (a few µs per call, against ~15 µs for ``ThreadpoolController.limit``,
    which matters for the 3R single solve of ~35 µs). Nested calls in the same thread skip
    the check.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if getattr(_inside, "depth", 0):
            return fn(*args, **kwargs)
        changed = []
        for lib in _blas_libs():
            n = lib.get_num_threads()
            if n != 1:
                lib.set_num_threads(1)
                changed.append((lib, n))
        _inside.depth = 1
        try:
            return fn(*args, **kwargs)
        finally:
            _inside.depth = 0
            for lib, n in changed:
                lib.set_num_threads(n)

    return wrapper


_POOL: list = [None, 0, 0]  # executor, workers, process id


def _thread_pool(threads: int):
    """A pool of ``threads`` workers, kept between calls (rebuilt when the count changes, and in a forked child)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    if _POOL[0] is None or _POOL[1] != threads or _POOL[2] != os.getpid():
        if _POOL[0] is not None and _POOL[2] == os.getpid():
            _POOL[0].shutdown(wait=True)
        _POOL[:] = [ThreadPoolExecutor(threads, thread_name_prefix="mricath"), threads, os.getpid()]
    return _POOL[0]


def run_ranges(kernel, B: int, args, *, serial_max: int, min_size: int, tasks_per_thread: int) -> None:
    """``kernel(lo, hi, *args)`` over the cases 0..B−1: on the calling thread up to ``serial_max`` cases (or with one
    numba thread), else in ranges of at least ``min_size`` cases, about ``tasks_per_thread`` per thread, handed to a
    pool of numba's thread count (``numba.get_num_threads``, so ``numba.set_num_threads`` rules it) as threads come
    free. ``kernel`` must release the GIL (``nogil=True``) and solve each case independently of the others by the
    same operations: then the results do not depend on the thread count or on the split."""
    if B <= serial_max:  # before asking numba for its thread count (a few µs: the 3R single solve is ~35 µs)
        kernel(0, B, *args)
        return
    import numba

    threads = numba.get_num_threads()
    if threads <= 1:
        kernel(0, B, *args)
        return
    size = max(min_size, -(-B // (tasks_per_thread * threads)))
    pool = _thread_pool(threads)
    for f in [pool.submit(kernel, lo, min(B, lo + size), *args) for lo in range(0, B, size)]:
        f.result()
