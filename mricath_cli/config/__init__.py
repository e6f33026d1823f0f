"""Every YAML config of mricath, as pydantic models (this package owns them all).

Loading goes through :func:`load_config`, which turns every problem — a missing file,
a YAML syntax error, an unknown key, a wrong type, an out-of-range or NaN value — into
one :class:`~mricath_cli.errors.InputError` naming the file and the field.

Precedence: the config file, then ``MRICATH_SET`` in the environment
(``"a.b=1;c=x"``), then ``--set a.b=1`` flags.
Relative paths inside a config are resolved against the config file's directory.

Every name is importable from ``mricath_cli.config`` as it was before the split (this
``__init__`` re-exports them all, private ones included). The modules, and the only
direction a module may import its siblings (a module imports only those before it):

``base`` → ``catheter`` → ``model`` → ``dynamics`` → ``thermal`` → ``simulate`` → {``compare``, ``loader``, ``calibrate``,
``actuate``, ``workspace``, ``vision``, ``sweep``, ``identify``, ``control``} → ``reference`` (the generated reference; it
imports this package, which does not import it).
"""

from ..errors import (  # noqa: F401
    InputError
)
from ..plausible import (  # noqa: F401
    check_plausible
)
from .base import (  # noqa: F401
    T, PositiveFloat, NonNegFloat, Vec3, _nonzero_vec, NonZeroVec3, Strict
)
from .catheter import (  # noqa: F401
    POISSON_TOL, _check_section, _shear_modulus, _G_DESC, _NU_DESC, PoissonRatio, TubeConfig, SegmentConfig,
    CoilConfig, CoilSetConfig, FieldConfig, GravityConfig, CatheterConfig
)
from .model import (  # noqa: F401
    PRBParamsFile, RodOptions, ModelConfig
)
from .dynamics import (  # noqa: F401
    FluidConfig, CurrentsStepConfig, CurrentsSineConfig, DynamicsCurrentsConfig, BaseSineConfig, BaseMotionConfig,
    DynamicsContactConfig, DynamicsConfig
)
from .thermal import (  # noqa: F401
    ThermalCoilSetConfig, ThermalConfig
)
from .simulate import (  # noqa: F401
    WrenchConfig, LoadGroupConfig, LoadSetConfig, ScaledLoadSetConfig, LimitsConfig, SolverConfig,
    ActuationConfig, OutputConfig, SurfaceConfig, ContactConfig, SimulateConfig
)
from .compare import (  # noqa: F401
    CompareModelConfig, CompareFiguresConfig, CompareUncertaintyConfig, CompareConfig, ReportConfig
)
from .loader import (  # noqa: F401
    Yaml12Loader, _CORE_TAGS, _YAML12, _construct_int12, _construct_float12, yaml_load,
    _parse_value, _field_models, Override, apply_override, read_yaml, _clean_loc, _fmt_loc, _wrong_member,
    validation_error, _accepts, _scalar_kind, _KIND_TEXT, refuse_loose_scalars, _blame, parse_config,
    _override_sources, load_config, override_header, _sha256, _walk, _set_cli_path, resolve_paths, load_catheter,
    load_params_yaml, load_load_set
)
from .calibrate import (  # noqa: F401
    CalibratePointConfig, CalibrateParamsConfig, EarlyStopConfig, PolishConfig, OptimizerConfig,
    CalibrateSolverConfig, ReferenceConfig, ComparisonModelConfig, ComparisonConfig, CalibrateConfig
)
from .actuate import (  # noqa: F401
    CirclePathConfig, ActuatePathConfig, ActuateSolverConfig, ActuateOutputConfig, ContactForceTargetConfig,
    ActuateConfig
)
from .workspace import (  # noqa: F401
    WorkspaceSamplingConfig, WorkspaceConfig
)
from .control import (  # noqa: F401
    SineConfig, PlantErrorsConfig, TipForceConfig, PlantConfig, ShapeViewConfig, ShapeMeasurementConfig,
    MeasurementConfig, ControllerConfig,
    ControlCircleConfig, ControlPointConfig, ControlTargetConfig, ControlTimingConfig, ControlMetricsConfig,
    ControlOutputConfig, ControlContactTargetConfig, ControlContactConfig, ControlConfig
)
from .vision import (  # noqa: F401
    BoardConfig, BoardFrameConfig, SynthCameraConfig, SynthMirrorConfig, SceneConfig, SynthBoardPoseConfig,
    SynthDisturbedBoardConfig, SynthCalibrationConfig, SynthOutputConfig, TankWallConfig, SynthConfig,
    ReconCameraConfig, IntrinsicsConfig, ReconCalibrationConfig, RegistrationConfig, ReconFramesConfig,
    SegmentationConfig, FitConfig, ReconChecksConfig, ReconstructConfig
)
from .sweep import (  # noqa: F401
    SWEEP_STAGES, SweepParameterConfig, SweepDesignConfig, SweepOutputConfig, SweepConfig
)
from .identify import (  # noqa: F401
    IdentifyParameterConfig, IdentifyFitConfig, IdentifiabilityConfig, IdentifyProfileConfig, IdentifyConfig
)
