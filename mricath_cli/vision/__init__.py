"""Vision layer: catadioptric (single planar mirror) camera rig, synthetic rendering,
rig calibration, centreline extraction and mirror-stereo reconstruction.

Knows nothing of files, YAML or the CLI: images are numpy arrays, rigs are dataclasses.
"""

from .rig import Camera, Mirror, Rig

__all__ = ["Camera", "Mirror", "Rig"]
