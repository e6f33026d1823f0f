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

_controller = None


def _get_controller():
    """A cached ``ThreadpoolController`` (inspecting the loaded libraries costs ~1 ms; a limit ~10 µs)."""
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


def single_threaded(fn):
    """Run ``fn`` with BLAS limited to one thread (nested calls keep the limit), then restore it."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _get_controller().limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
