"""The split of config.py and artifacts.py into packages (issue 23) kept every old name importable.

The lists are the top-level definitions of the old modules ``mricath_cli/config.py``,
``mricath_cli/artifacts.py`` and ``mricath_cli/config_reference.py`` (extracted with ``ast`` from
the commit before the split), private ones included: callers import some of those too.
"""

import ast
import importlib
from pathlib import Path

import pytest

OLD_CONFIG = [
    'T', 'PositiveFloat', 'NonNegFloat', 'Vec3', '_nonzero_vec', 'NonZeroVec3', 'Strict', 'POISSON_TOL',
    '_check_section', '_shear_modulus', '_G_DESC', '_NU_DESC', 'PoissonRatio', 'TubeConfig', 'SegmentConfig',
    'CoilConfig', 'CoilSetConfig', 'FieldConfig', 'GravityConfig', 'CatheterConfig', 'PRBParamsFile',
    'RodOptions', 'ModelConfig', 'WrenchConfig', 'LoadGroupConfig', 'LoadSetConfig', 'ScaledLoadSetConfig',
    'LimitsConfig', 'SolverConfig', 'ActuationConfig', 'OutputConfig', 'SurfaceConfig', 'ContactConfig',
    'SimulateConfig', 'CompareModelConfig', 'CompareFiguresConfig', 'CompareUncertaintyConfig', 'CompareConfig',
    'ReportConfig', 'Yaml12Loader', '_CORE_TAGS', '_YAML12', '_construct_int12', '_construct_float12',
    'yaml_load', '_parse_value', '_field_models', 'Override', 'apply_override', 'read_yaml', '_clean_loc',
    '_fmt_loc', '_wrong_member', 'validation_error', '_accepts', '_scalar_kind', '_KIND_TEXT',
    'refuse_loose_scalars', '_blame', 'parse_config', '_override_sources', 'load_config', 'override_header',
    '_sha256', '_walk', '_set_cli_path', 'resolve_paths', 'load_catheter', 'load_params_yaml', 'load_load_set',
    'CalibratePointConfig', 'CalibrateParamsConfig', 'EarlyStopConfig', 'PolishConfig', 'OptimizerConfig',
    'CalibrateSolverConfig', 'ReferenceConfig', 'ComparisonModelConfig', 'ComparisonConfig', 'CalibrateConfig',
    'CirclePathConfig', 'ActuatePathConfig', 'ActuateSolverConfig', 'ActuateOutputConfig',
    'ContactForceTargetConfig', 'ActuateConfig', 'BoardConfig', 'BoardFrameConfig', 'SynthCameraConfig',
    'SynthMirrorConfig', 'SceneConfig', 'SynthBoardPoseConfig', 'SynthDisturbedBoardConfig',
    'SynthCalibrationConfig', 'SynthOutputConfig', 'TankWallConfig', 'SynthConfig', 'ReconCameraConfig',
    'IntrinsicsConfig', 'ReconCalibrationConfig', 'RegistrationConfig', 'ReconFramesConfig',
    'SegmentationConfig', 'FitConfig', 'ReconChecksConfig', 'ReconstructConfig', 'SWEEP_STAGES',
    'SweepParameterConfig', 'SweepDesignConfig', 'SweepOutputConfig', 'SweepConfig', 'IdentifyParameterConfig',
    'IdentifyFitConfig', 'IdentifiabilityConfig', 'IdentifyProfileConfig', 'IdentifyConfig'
]

OLD_ARTIFACTS = [
    'SCHEMA_VERSION', 'FORMAT', 'KINDS', 'sha256_file', 'Provenance', '_umask', '_file_mode',
    '_TEMP_SUFFIX_MAX', '_name_max', '_temp_prefix', '_temp_suffix', '_temp_beside', '_publish', '_PENDING',
    'output_transaction', '_finish', '_naming', '_discard', 'check_output_dir', 'atomic_dir',
    'artifact_kind_at', 'refuse_overwrite', 'atomic_path', 'ArtifactWriter', '_created_utc', '_attr', 'Spec',
    '_rows', '_check_arc', '_check_unit', '_check_rotation', '_check_psd', '_CHECKS', '_S', '_SHAPE_SET',
    '_RIG', '_TRUTH', '_PARAMS', '_REFERENCE', '_ACTUATE', '_COMPARE', '_SWEEP', '_IDENTIFIED', 'SCHEMAS',
    '_DIM_ATTRS', '_LIST_ATTRS', '_ROOT_ATTRS', 'unit_of', 'spec_for', '_decode', 'Artifact',
    '_as_array', '_dtype_of', '_refuse_foreign_storage', '_check_root', 'open_artifact', 'check_artifact',
    'iter_datasets', 'ShapeSet', 'write_shape_set', 'read_shape_set', 'ReferenceSet', 'write_reference',
    'reference_checksum', 'read_reference', 'reusable_reference', 'ParamsResult', 'write_params', '_ROOT_KNOWN',
    'read_prb_params', 'read_params', 'ActuateSet', 'write_actuate', 'read_actuate', 'write_compare',
    'read_compare_summary', 'read_compare_differences', 'RigData', '_WALL_DESC', '_rig_datasets', 'write_rig',
    '_read_rig', 'read_rig', 'write_truth', 'write_sweep', 'read_sweep', '_nan_inf', 'write_identified',
    'read_identified'
]

OLD_CONFIG_REFERENCE = [
    'KINDS', 'EXAMPLES', '_REFERENCED', 'FieldRow', 'unit_of', '_members', '_constraints',
    'type_name', '_default', 'field_rows', '_doc', 'show_text', 'schema_json', '_cell', 'reference_markdown'
]

PACKAGES = {"config": ("base", "catheter", "model", "dynamics", "thermal", "simulate", "compare", "loader", "calibrate", "actuate",
                       "workspace", "vision", "sweep", "identify", "control", "reference"),
            "artifacts": ("provenance", "specs", "writer", "thermal", "reader", "shape_set", "dynamics", "results", "workspace",
                          "control", "check")}
"""Each package's modules in their import order (a module imports only siblings before it)."""

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module, names", [("mricath_cli.config", OLD_CONFIG), ("mricath_cli.artifacts", OLD_ARTIFACTS),
                                           ("mricath_cli.config_reference", OLD_CONFIG_REFERENCE)])
def test_old_names_importable(module, names):
    mod = importlib.import_module(module)
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{module} lost {missing}"


def test_reexports_are_the_definitions():
    """The package's name is the very object its defining module holds (not a copy that could drift)."""
    import mricath_cli.artifacts as A
    import mricath_cli.config as C

    for pkg, names in ((C, OLD_CONFIG), (A, OLD_ARTIFACTS)):
        owners = {}
        for m in PACKAGES[pkg.__name__.rsplit(".", 1)[1]]:
            sub = importlib.import_module(f"{pkg.__name__}.{m}")
            for n, v in vars(sub).items():
                if getattr(v, "__module__", None) == sub.__name__:
                    owners[n] = v
        for n in names:
            if n in owners:
                assert getattr(pkg, n) is owners[n], n
    # the output transactions' state is one list, shared by the writer and the package
    from mricath_cli.artifacts import writer

    assert A._PENDING is writer._PENDING


@pytest.mark.parametrize("pkg", sorted(PACKAGES))
def test_imports_run_downward_and_modules_are_small(pkg):
    """No sibling import runs up the documented order (hence no cycle), and no module is over 800 lines."""
    order = PACKAGES[pkg]
    folder = ROOT / "mricath_cli" / pkg
    assert sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__") == sorted(order)
    for m in order:
        text = (folder / f"{m}.py").read_text(encoding="utf-8")
        assert len(text.splitlines()) <= 800, m
        tree = ast.parse(text)
        assert ast.get_docstring(tree), f"{m} has no docstring"
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                assert node.module in order and order.index(node.module) < order.index(m), (m, node.module)
