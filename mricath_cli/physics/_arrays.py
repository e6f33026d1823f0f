"""Arrays as the compiled kernels take them: C-contiguous, float64, writable.

numba compiles one specialization per argument type, and a read-only array (a ``np.broadcast_to`` view, a
one-case batch of a broadcast model) is a type of its own: every kernel it reaches would be compiled twice on a
machine's first run (issue 24). Passing every array through :func:`kernel_array` keeps one signature.
"""

from __future__ import annotations

import numpy as np


def kernel_array(a) -> np.ndarray:
    """``a`` itself when it is already a writable C-contiguous float64 array, else a copy that is."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")
