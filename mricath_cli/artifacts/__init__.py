"""The HDF5 schema of every mricath artifact: provenance, atomic writes, checked reads.

Every artifact is an HDF5 file whose root attributes are

=================  ==========================================================
``format``         always ``"mricath"``
``kind``           ``shape_set`` | ``rig`` | ``truth`` | ``params`` | ``reference`` | ``compare`` | ``actuate``
``schema_version`` integer, :data:`SCHEMA_VERSION`; readers refuse other versions
``mricath_version`` package version that wrote it
``stage``          the subcommand that wrote it
``created_utc``    ISO-8601 UTC time
``config_text``    the full text of the config file (after overrides)
``config_path``    path of the config file
``inputs_json``    JSON map {path: sha256} of every input file
=================  ==========================================================

A run with ``--allow-implausible`` adds ``allow_implausible``: a JSON list of the config
values outside their plausible range that it let through (mricath_cli/plausible.py).

Every dataset has a ``unit`` attribute ("" for dimensionless) and a ``description``.
Files are written to a temporary file in the target directory and renamed, so an
interrupted run never leaves a partial artifact. ``docs/artifacts.md`` documents the
layouts; this package owns them.

Every name is importable from ``mricath_cli.artifacts`` as it was before the split (this
``__init__`` re-exports them all, private ones included). The modules, and the only
direction a module may import its siblings (a module imports only those before it):

``provenance`` → ``specs`` → ``writer`` → ``thermal`` → ``reader`` → ``shape_set`` → ``results`` → ``workspace``
→ ``control`` → ``check``.
"""

from .. import (  # noqa: F401
    __version__
)
from ..errors import (  # noqa: F401
    ArtifactError, safe_text
)
from .provenance import (  # noqa: F401
    SCHEMA_VERSION, FORMAT, KINDS, sha256_file, Provenance, _created_utc, _attr, _decode
)
from .specs import (  # noqa: F401
    Spec, _rows, _check_arc, _check_unit, _check_rotation, _check_psd, _CHECKS, _S, _SHAPE_SET, _RIG, _TRUTH,
    _PARAMS, _REFERENCE, _ACTUATE, _COMPARE, _SWEEP, _IDENTIFIED, SCHEMAS, _DIM_ATTRS, _LIST_ATTRS, _ROOT_ATTRS,
    unit_of, spec_for
)
from .writer import (  # noqa: F401
    _umask, _file_mode, _TEMP_SUFFIX_MAX, _name_max, _temp_prefix, _temp_suffix, _temp_beside, _publish, _PENDING,
    output_transaction, _finish, _naming, _discard, check_output_dir, atomic_dir, artifact_kind_at,
    refuse_overwrite, atomic_path, ArtifactWriter
)
from .reader import (  # noqa: F401
    Artifact, _as_array, _dtype_of, _refuse_foreign_storage, _check_root, open_artifact, iter_datasets
)
from .shape_set import (  # noqa: F401
    ShapeSet, write_shape_set, read_shape_set, ReferenceSet, write_reference, reference_checksum, read_reference,
    reusable_reference
)
from .dynamics import (  # noqa: F401
    DynamicSeries, read_dynamics
)
from .results import (  # noqa: F401
    ParamsResult, write_params, _ROOT_KNOWN, read_prb_params, read_params, ActuateSet, write_actuate,
    read_actuate, write_compare, read_compare_summary, read_compare_differences, RigData, _WALL_DESC,
    _rig_datasets, write_rig, _read_rig, read_rig, write_truth, write_sweep, read_sweep, _nan_inf,
    write_identified, read_identified
)
from .thermal import (  # noqa: F401
    write_heating, write_heating_if_any
)
from .workspace import (  # noqa: F401
    write_workspace, read_workspace
)
from .control import (  # noqa: F401
    METRIC_NAMES, write_control, read_control
)
from .check import (  # noqa: F401
    check_artifact
)
