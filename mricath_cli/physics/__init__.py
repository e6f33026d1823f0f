"""Physics layer: PRB model, magnetics, loads, equilibrium, rod model.

Knows nothing of files or the CLI. Public names are re-exported here.
"""

from .catheter import Catheter, Coil, CoilSet, Tube
from .loads import LoadSet, PointWrench
from .prb import PRBModel

__all__ = ["Catheter", "Coil", "CoilSet", "Tube", "LoadSet", "PointWrench", "PRBModel"]
