"""mricath: models, calibration and validation of MRI-actuated robotic catheters."""

import os as _os

__version__ = "0.1.0"

# mricath's linear algebra is on many small (≤ 100×100) matrices, where multithreaded BLAS
# only adds contention (measured: up to 10× slower rod solves on a loaded 2-core machine).
# Users can still override these before running mricath.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_v, "1")
