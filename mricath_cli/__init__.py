"""mricath: models, calibration and validation of MRI-actuated robotic catheters.

Importing mricath leaves the environment alone; the solvers limit BLAS threads for their
own duration (``physics/_threads.py``), whatever was imported first.
"""

__version__ = "0.1.0"
