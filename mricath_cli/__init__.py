"""mricath: models, calibration and validation of MRI-actuated robotic catheters."""

__version__ = "0.1.0"
