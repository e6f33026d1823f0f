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

Every dataset has a ``unit`` attribute ("" for dimensionless) and a ``description``.
Files are written to a temporary file in the target directory and renamed, so an
interrupted run never leaves a partial artifact. ``docs/artifacts.md`` documents the
layouts; this module owns them.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import __version__
from .errors import ArtifactError

SCHEMA_VERSION = 1
FORMAT = "mricath"
KINDS = ("shape_set", "rig", "truth", "params", "reference", "compare", "actuate")


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class Provenance:
    """What wrote an artifact, from what."""

    stage: str
    config_text: str = ""
    config_path: str = ""
    inputs: dict[str, str] = field(default_factory=dict)  # path → sha256

    @classmethod
    def for_inputs(cls, stage: str, config_text: str, config_path: str | os.PathLike | None,
                   inputs: list[str | os.PathLike] = ()) -> "Provenance":
        hashes = {}
        for p in ([config_path] if config_path else []) + list(inputs):
            if p and Path(p).is_file():
                hashes[str(p)] = sha256_file(p)
        return cls(stage, config_text, str(config_path or ""), hashes)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` only on success.

    For side files (CSV exports, figures, reports): an interrupted run leaves no partial file.
    ``suffix`` keeps the file extension for writers that dispatch on it (matplotlib).
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=suffix if suffix is not None else p.suffix, dir=p.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class ArtifactWriter:
    """Context manager writing an artifact atomically.

    >>> with ArtifactWriter(path, "shape_set", prov) as w:
    ...     w.dataset("s_mm", s, unit="mm", description="sample arc lengths")
    """

    def __init__(self, path: str | os.PathLike, kind: str, provenance: Provenance, attrs: dict | None = None):
        assert kind in KINDS, kind
        self.path = Path(path)
        self.kind = kind
        self.provenance = provenance
        self.attrs = attrs or {}
        self._tmp: str | None = None
        self.h5 = None

    def __enter__(self) -> "ArtifactWriter":
        import h5py

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self.h5 = h5py.File(self._tmp, "w")
        a = self.h5.attrs
        a["format"] = FORMAT
        a["kind"] = self.kind
        a["schema_version"] = SCHEMA_VERSION
        a["mricath_version"] = __version__
        a["stage"] = self.provenance.stage
        a["created_utc"] = _created_utc()
        a["config_text"] = self.provenance.config_text
        a["config_path"] = self.provenance.config_path
        a["inputs_json"] = json.dumps(self.provenance.inputs, sort_keys=True)
        for k, v in self.attrs.items():
            a[k] = _attr(v)
        return self

    def dataset(self, name: str, data: Any, unit: str = "", description: str = "", **attrs) -> None:
        arr = np.asarray(data)
        if arr.dtype.kind in "UO":
            import h5py

            arr = np.asarray([str(x) for x in arr.ravel()], dtype=object).reshape(arr.shape)
            ds = self.h5.create_dataset(name, data=arr, dtype=h5py.string_dtype())
        else:
            ds = self.h5.create_dataset(name, data=arr)
        ds.attrs["unit"] = unit
        ds.attrs["description"] = description
        for k, v in attrs.items():
            ds.attrs[k] = _attr(v)

    def optional(self, entries: dict[str, tuple[Any, str, str]]) -> None:
        """Write each ``name: (data, unit, description)`` whose data is not None."""
        for name, (data, unit, desc) in entries.items():
            if data is not None:
                self.dataset(name, data, unit, desc)

    def group_attrs(self, name: str, **attrs) -> None:
        g = self.h5.require_group(name)
        for k, v in attrs.items():
            g.attrs[k] = _attr(v)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.h5.close()
        finally:
            if exc_type is None:
                os.replace(self._tmp, self.path)
            elif self._tmp and os.path.exists(self._tmp):
                os.unlink(self._tmp)


def _created_utc() -> str:
    """Now, or ``SOURCE_DATE_EPOCH`` when set (reproducible artifacts, e.g. ``make sample-data``)."""
    sde = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    t = _dt.datetime.fromtimestamp(int(sde), _dt.timezone.utc) if sde.isdigit() else _dt.datetime.now(_dt.timezone.utc)
    return t.isoformat(timespec="seconds")


def _attr(v):
    if isinstance(v, (dict, list, tuple)) and not (isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) for x in v)):
        return json.dumps(v)
    return v


class Artifact:
    """A checked, read-only view of an artifact (use :func:`open_artifact`)."""

    def __init__(self, path: Path, h5):
        self.path = path
        self.h5 = h5

    @property
    def attrs(self) -> dict:
        return dict(self.h5.attrs)

    @property
    def kind(self) -> str:
        return str(self.h5.attrs["kind"])

    @property
    def inputs(self) -> dict[str, str]:
        return json.loads(self.h5.attrs.get("inputs_json", "{}"))

    def has(self, name: str) -> bool:
        return name in self.h5

    def array(self, name: str, ndim: int | None = None, shape_prefix: tuple | None = None) -> np.ndarray:
        if name not in self.h5:
            raise ArtifactError(self.path, name, f"dataset missing; expected a '{self.kind}' artifact with '{name}'")
        data = self.h5[name][()]
        if isinstance(data, bytes):
            data = data.decode()
        arr = np.asarray(data)
        if arr.dtype.kind == "O":
            arr = np.asarray([x.decode() if isinstance(x, bytes) else x for x in arr.ravel()], dtype=object).reshape(arr.shape)
        if ndim is not None and arr.ndim != ndim:
            raise ArtifactError(self.path, name, f"expected {ndim}-D data, found shape {arr.shape}")
        if shape_prefix is not None and arr.shape[: len(shape_prefix)] != tuple(shape_prefix):
            raise ArtifactError(self.path, name, f"expected shape starting {tuple(shape_prefix)}, found {arr.shape}")
        if arr.dtype.kind == "f" and np.isinf(arr).any():
            raise ArtifactError(self.path, name, "contains infinite values")
        return arr

    def attr(self, name: str, default=None):
        v = self.h5.attrs.get(name, default)
        return v.decode() if isinstance(v, bytes) else v

    def close(self) -> None:
        self.h5.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_artifact(path: str | os.PathLike, kind: str | tuple[str, ...] | None = None) -> Artifact:
    """Open an artifact, checking it exists, is HDF5, is mricath's, has the right kind
    and the current schema version. Raises :class:`ArtifactError` with one clear line."""
    import h5py

    p = Path(path)
    if not p.exists():
        raise ArtifactError(p, None, "file not found")
    if not p.is_file():
        raise ArtifactError(p, None, "not a file")
    try:
        if not h5py.is_hdf5(p):
            raise ArtifactError(p, None, "not an HDF5 file (corrupt or foreign); expected an mricath artifact")
        h5 = h5py.File(p, "r")
    except ArtifactError:
        raise
    except Exception as e:  # truncated or unreadable
        raise ArtifactError(p, None, f"cannot be read as HDF5 ({type(e).__name__}); expected an mricath artifact")
    fmt = h5.attrs.get("format")
    if fmt != FORMAT:
        h5.close()
        raise ArtifactError(p, "format", "not an mricath artifact (foreign HDF5 file)")
    ver = h5.attrs.get("schema_version")
    if ver != SCHEMA_VERSION:
        h5.close()
        raise ArtifactError(p, "schema_version", f"found {ver}, this mricath reads version {SCHEMA_VERSION}; re-run the stage that wrote it")
    k = h5.attrs.get("kind")
    kinds = (kind,) if isinstance(kind, str) else kind
    if kinds and k not in kinds:
        h5.close()
        raise ArtifactError(p, "kind", f"is a '{k}' artifact; expected {' or '.join(repr(x) for x in kinds)}")
    return Artifact(p, h5)


def iter_datasets(h5) -> Iterator[tuple[str, Any]]:
    import h5py

    items: list = []
    h5.visititems(lambda name, obj: items.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
    yield from items


# ---- the shape set: the pipeline's common currency ----------------------------------------
@dataclass
class ShapeSet:
    """Catheter shapes for T cases (time indices or load cases) at S arc lengths.

    Written by ``simulate`` (PRB or rod), ``reconstruct`` (measured) and ``synth``
    (ground truth); read by ``compare`` and ``calibrate``.
    """

    s_mm: np.ndarray  # (S,)
    positions_mm: np.ndarray  # (T, S, 3)
    quaternions_wxyz: np.ndarray  # (T, S, 4)
    currents_a: np.ndarray  # (T, n_coils); zeros when the cases are wrench loads
    coil_names: list[str]
    model: str  # e.g. "3R", "rod", "measured"
    valid: np.ndarray | None = None  # (T,) bool
    flag_reason: np.ndarray | None = None  # (T,) str, "" when valid
    converged: np.ndarray | None = None  # (T,) bool
    iterations: np.ndarray | None = None  # (T,) int
    residual: np.ndarray | None = None  # (T,) solver residual (N·mm for PRB, mixed for rod)
    solve_time_s: np.ndarray | None = None  # (T,)
    joint_angles_rad: np.ndarray | None = None  # (T, n, 3) PRB only
    case_names: list[str] | None = None  # (T,) load-case names
    prb_lengths_mm: np.ndarray | None = None  # (n+1,)
    prb_stiffness_nmm_per_rad: np.ndarray | None = None  # (n, 3)
    extras: dict[str, tuple[np.ndarray, str, str]] = field(default_factory=dict)  # name → (data, unit, description)
    residual_unit: str = "N·mm"  # the PRB's residual is a generalized force; the rod's is dimensionless

    @property
    def n_cases(self) -> int:
        return self.positions_mm.shape[0]

    @property
    def tip_position_mm(self) -> np.ndarray:
        return self.positions_mm[:, -1]

    @property
    def tip_quaternion_wxyz(self) -> np.ndarray:
        return self.quaternions_wxyz[:, -1]

    def valid_mask(self) -> np.ndarray:
        v = np.ones(self.n_cases, bool) if self.valid is None else self.valid.astype(bool)
        if self.converged is not None:
            v = v & self.converged.astype(bool)
        return v


def write_shape_set(path, shapes: ShapeSet, provenance: Provenance, attrs: dict | None = None, kind: str = "shape_set") -> None:
    T = shapes.n_cases
    a = {"model": shapes.model, "n_cases": T, "coil_names": json.dumps(list(shapes.coil_names))}
    a.update(attrs or {})
    with ArtifactWriter(path, kind, provenance, a) as w:  # kind "truth" (synth) carries the same layout
        w.dataset("s_mm", shapes.s_mm, "mm", "arc lengths of the sampled frames, from the base mount")
        w.dataset("positions_mm", shapes.positions_mm, "mm", "(T, S, 3) centreline positions in the catheter frame")
        w.dataset("quaternions_wxyz", shapes.quaternions_wxyz, "", "(T, S, 4) body-frame orientations, (w, x, y, z)")
        w.dataset("tip/position_mm", shapes.tip_position_mm, "mm", "(T, 3) tip position")
        w.dataset("tip/quaternion_wxyz", shapes.tip_quaternion_wxyz, "", "(T, 4) tip orientation (w, x, y, z)")
        w.dataset("currents_a", np.asarray(shapes.currents_a, float).reshape(T, -1), "A", "(T, n_coils) coil currents", columns=json.dumps(list(shapes.coil_names)))
        w.dataset("valid", np.ones(T, bool) if shapes.valid is None else shapes.valid.astype(bool), "", "(T,) case usable")
        w.dataset("flag_reason", np.array([""] * T if shapes.flag_reason is None else list(shapes.flag_reason), dtype=object), "", "(T,) why a case is flagged, '' if valid")
        opt = {
            "convergence/converged": (shapes.converged, "", "(T,) solver converged"),
            "convergence/iterations": (shapes.iterations, "", "(T,) solver iterations"),
            "convergence/residual": (shapes.residual, shapes.residual_unit, "(T,) final solver residual"),
            "convergence/solve_time_s": (shapes.solve_time_s, "s", "(T,) wall time per case"),
            "joint_angles_rad": (shapes.joint_angles_rad, "rad", "(T, n, 3) PRB joint exponential coordinates"),
            "model/lengths_mm": (shapes.prb_lengths_mm, "mm", "(n+1,) PRB link lengths r_0..r_n"),
            "model/stiffness_nmm_per_rad": (shapes.prb_stiffness_nmm_per_rad, "N·mm/rad", "(n, 3) PRB joint stiffness (bend x, bend y, twist)"),
        }
        w.optional(opt)
        if shapes.case_names is not None:
            w.dataset("case_names", np.array(list(shapes.case_names), dtype=object), "", "(T,) load-case names")
        w.optional(shapes.extras)


def read_shape_set(path, kinds: tuple[str, ...] = ("shape_set",)) -> ShapeSet:
    with open_artifact(path, kinds) as art:
        s = art.array("s_mm", ndim=1)
        T = int(art.attr("n_cases", art.array("positions_mm").shape[0]))
        pos = art.array("positions_mm", ndim=3, shape_prefix=(T, s.size))
        quat = art.array("quaternions_wxyz", ndim=3, shape_prefix=(T, s.size))
        cur = art.array("currents_a", ndim=2, shape_prefix=(T,))
        get = lambda n: art.array(n) if art.has(n) else None  # noqa: E731
        cn = get("case_names")
        return ShapeSet(
            s_mm=s, positions_mm=pos, quaternions_wxyz=quat, currents_a=cur,
            coil_names=json.loads(art.attr("coil_names", "[]")), model=str(art.attr("model", "")),
            valid=get("valid"), flag_reason=get("flag_reason"), converged=get("convergence/converged"),
            iterations=get("convergence/iterations"), residual=get("convergence/residual"),
            solve_time_s=get("convergence/solve_time_s"), joint_angles_rad=get("joint_angles_rad"),
            case_names=None if cn is None else list(cn), prb_lengths_mm=get("model/lengths_mm"),
            prb_stiffness_nmm_per_rad=get("model/stiffness_nmm_per_rad"),
        )


# --- calibrate (issue 6): kinds "reference" and "params" ------------------------------------
@dataclass
class ReferenceSet:
    """Reference deflections of eq. (9a) at the reference points, one row per load case.

    Written once by ``calibrate`` (rod or fine-PRB model, or measured shapes) and reused
    while its ``key`` (a hash of catheter, loads, points and reference-model options)
    is unchanged.
    """

    key: str
    source: str  # "rod", "prb:<name>" or "measured:<file>"
    point_names: list[str]
    s_mm: np.ndarray  # (P,)
    positions_mm: np.ndarray  # (C, P, 3)
    quaternions_wxyz: np.ndarray  # (C, P, 4)
    valid: np.ndarray  # (C,) bool
    flag_reason: list[str]  # (C,)
    case_names: list[str]  # (C,)
    case_groups: list[str]  # (C,)
    currents_a: np.ndarray  # (C, n_coils)
    coil_names: list[str]
    wrench_s_mm: np.ndarray  # (W,)
    wrench_world: np.ndarray  # (W,) bool
    force_n: np.ndarray  # (C, W, 3)
    torque_nmm: np.ndarray  # (C, W, 3)
    compute_time_s: float = 0.0

    @property
    def n_cases(self) -> int:
        return self.positions_mm.shape[0]


def write_reference(path, ref: ReferenceSet, provenance: Provenance) -> None:
    C, P = ref.positions_mm.shape[:2]
    a = {"reference_key": ref.key, "source": ref.source, "n_cases": C, "n_points": P,
         "coil_names": json.dumps(list(ref.coil_names)), "compute_time_s": float(ref.compute_time_s)}
    with ArtifactWriter(path, "reference", provenance, a) as w:
        w.dataset("points/s_mm", ref.s_mm, "mm", "(P,) arc lengths of the reference points")
        w.dataset("points/names", np.array(ref.point_names, dtype=object), "", "(P,) reference-point labels")
        w.dataset("positions_mm", ref.positions_mm, "mm", "(C, P, 3) reference positions x̄ in the catheter frame")
        w.dataset("quaternions_wxyz", ref.quaternions_wxyz, "", "(C, P, 4) reference orientations q̄ (w, x, y, z)")
        w.dataset("cases/names", np.array(ref.case_names, dtype=object), "", "(C,) load-case names")
        w.dataset("cases/groups", np.array(ref.case_groups, dtype=object), "", "(C,) load group of each case")
        w.dataset("cases/valid", np.asarray(ref.valid, bool), "", "(C,) reference usable (converged / reconstructed)")
        w.dataset("cases/flag_reason", np.array(list(ref.flag_reason), dtype=object), "", "(C,) why a case is flagged, '' if valid")
        w.dataset("currents_a", np.asarray(ref.currents_a, float).reshape(C, -1), "A", "(C, n_coils) coil currents",
                  columns=json.dumps(list(ref.coil_names)))
        w.dataset("loads/s_mm", ref.wrench_s_mm, "mm", "(W,) arc lengths of the wrench slots")
        w.dataset("loads/world", np.asarray(ref.wrench_world, bool), "", "(W,) slot is world-fixed (else body-following)")
        w.dataset("loads/force_n", ref.force_n, "N", "(C, W, 3) force per case and slot")
        w.dataset("loads/torque_nmm", ref.torque_nmm, "N·mm", "(C, W, 3) torque per case and slot")


def read_reference(path) -> ReferenceSet:
    with open_artifact(path, "reference") as art:
        C, P = int(art.attr("n_cases")), int(art.attr("n_points"))
        s = art.array("points/s_mm", ndim=1)
        if s.size != P:
            raise ArtifactError(path, "points/s_mm", f"expected {P} points, found {s.size}")
        ws = art.array("loads/s_mm", ndim=1)
        return ReferenceSet(
            key=str(art.attr("reference_key", "")), source=str(art.attr("source", "")),
            point_names=list(art.array("points/names", ndim=1)), s_mm=s,
            positions_mm=art.array("positions_mm", ndim=3, shape_prefix=(C, P)),
            quaternions_wxyz=art.array("quaternions_wxyz", ndim=3, shape_prefix=(C, P)),
            valid=art.array("cases/valid", ndim=1, shape_prefix=(C,)).astype(bool),
            flag_reason=list(art.array("cases/flag_reason", ndim=1, shape_prefix=(C,))),
            case_names=list(art.array("cases/names", ndim=1, shape_prefix=(C,))),
            case_groups=list(art.array("cases/groups", ndim=1, shape_prefix=(C,))),
            currents_a=art.array("currents_a", ndim=2, shape_prefix=(C,)),
            coil_names=json.loads(art.attr("coil_names", "[]")),
            wrench_s_mm=ws, wrench_world=art.array("loads/world", ndim=1, shape_prefix=(ws.size,)).astype(bool),
            force_n=art.array("loads/force_n", ndim=3, shape_prefix=(C, ws.size)),
            torque_nmm=art.array("loads/torque_nmm", ndim=3, shape_prefix=(C, ws.size)),
            compute_time_s=float(art.attr("compute_time_s", 0.0)),
        )


def read_reference_key(path) -> str | None:
    """The ``reference_key`` of an existing reference artifact, or None when there is no usable one."""
    try:
        with open_artifact(path, "reference") as art:
            return str(art.attr("reference_key", "")) or None
    except ArtifactError:
        return None


@dataclass
class ParamsResult:
    """Calibrated PRB parameters with their eq. (9a) objective, breakdown, history and comparison."""

    model_name: str
    lengths_mm: np.ndarray  # (n+1,)
    stiffness_nmm_per_rad: np.ndarray  # (n, 3)
    vector: np.ndarray  # (D,) position in the unit search cube
    vector_names: list[str]
    objective: float
    group_names: list[str]
    group_weights: np.ndarray  # (G,)
    per_group: np.ndarray  # (G,)
    point_names: list[str]
    point_s_mm: np.ndarray  # (P,)
    alpha: np.ndarray  # (P,)
    beta: np.ndarray  # (P,)
    per_point: np.ndarray  # (P,)
    per_point_position: np.ndarray  # (P,) α-weighted position part
    per_point_orientation: np.ndarray  # (P,) β-weighted orientation part
    case_names: list[str]
    case_groups: list[str]
    per_case: np.ndarray  # (C,)
    position_error_mm: np.ndarray  # (C, P)
    angle_error_rad: np.ndarray  # (C, P) rotation angle between q and q̄ (= 2 acos|q·q̄|)
    converged: np.ndarray  # (C,)
    history_best_cost: np.ndarray  # (I,)
    history_mean_pbest_cost: np.ndarray  # (I,)
    comparison_names: list[str]
    comparison_objective: np.ndarray  # (M,)
    comparison_per_group: np.ndarray  # (M, G)
    comparison_per_point: np.ndarray  # (M, P)
    comparison_tip_error_mean_mm: np.ndarray  # (M,)
    comparison_tip_error_max_mm: np.ndarray  # (M,)
    comparison_n_converged: np.ndarray  # (M,)
    comparison_n_joints: np.ndarray  # (M,)
    meta: dict = field(default_factory=dict)  # scalar run facts (seed, iterations, times, reference key, …)


def write_params(path, p: ParamsResult, provenance: Provenance) -> None:
    n = p.stiffness_nmm_per_rad.shape[0]
    a = {"model": p.model_name, "n_joints": n, "objective": float(p.objective)}
    a.update({k: v for k, v in p.meta.items()})
    s = lambda xs: np.array(list(xs), dtype=object)  # noqa: E731
    with ArtifactWriter(path, "params", provenance, a) as w:
        w.dataset("params/lengths_mm", p.lengths_mm, "mm", "(n+1,) link lengths r_0..r_n (Σ = r_total, eq. 9b)")
        w.dataset("params/stiffness_nmm_per_rad", p.stiffness_nmm_per_rad, "N·mm/rad", "(n, 3) joint stiffness (bend x, bend y, twist)")
        w.dataset("params/vector", p.vector, "", "(D,) best particle in the unit search cube")
        w.dataset("params/vector_names", s(p.vector_names), "", "(D,) search dimensions")
        w.dataset("objective/total", float(p.objective), "", "eq. (9a) objective of the calibrated model")
        w.dataset("objective/group_names", s(p.group_names), "", "(G,) load groups")
        w.dataset("objective/group_weights", p.group_weights, "", "(G,) weight of each group")
        w.dataset("objective/per_group", p.per_group, "", "(G,) objective summed per load group (weighted)")
        w.dataset("objective/point_names", s(p.point_names), "", "(P,) reference points")
        w.dataset("objective/point_s_mm", p.point_s_mm, "mm", "(P,) arc lengths of the reference points")
        w.dataset("objective/alpha", p.alpha, "", "(P,) position weights α_i")
        w.dataset("objective/beta", p.beta, "", "(P,) orientation weights β_i")
        w.dataset("objective/per_point", p.per_point, "", "(P,) objective summed per reference point")
        w.dataset("objective/per_point_position", p.per_point_position, "", "(P,) α‖x − x̄‖/r_total part per point")
        w.dataset("objective/per_point_orientation", p.per_point_orientation, "", "(P,) β acos(|q·q̄|)/π part per point")
        w.dataset("objective/case_names", s(p.case_names), "", "(C,) load cases")
        w.dataset("objective/case_groups", s(p.case_groups), "", "(C,) group of each case")
        w.dataset("objective/per_case", p.per_case, "", "(C,) objective per load case (weighted)")
        w.dataset("objective/position_error_mm", p.position_error_mm, "mm", "(C, P) ‖x − x̄‖")
        w.dataset("objective/angle_error_rad", p.angle_error_rad, "rad", "(C, P) rotation angle between q and q̄ (2 acos|q·q̄|)")
        w.dataset("objective/converged", np.asarray(p.converged, bool), "", "(C,) equilibrium converged")
        w.dataset("history/best_cost", p.history_best_cost, "", "(I,) swarm best cost after each PSO iteration")
        w.dataset("history/mean_pbest_cost", p.history_mean_pbest_cost, "", "(I,) mean personal-best cost per iteration")
        w.dataset("comparison/names", s(p.comparison_names), "", "(M,) compared models (the calibrated one last)")
        w.dataset("comparison/objective", p.comparison_objective, "", "(M,) eq. (9a) objective on the same reference and loads")
        w.dataset("comparison/per_group", p.comparison_per_group, "", "(M, G) objective per load group")
        w.dataset("comparison/per_point", p.comparison_per_point, "", "(M, P) objective per reference point")
        w.dataset("comparison/tip_error_mean_mm", p.comparison_tip_error_mean_mm, "mm", "(M,) mean tip position error")
        w.dataset("comparison/tip_error_max_mm", p.comparison_tip_error_max_mm, "mm", "(M,) largest tip position error")
        w.dataset("comparison/n_converged", p.comparison_n_converged, "", "(M,) load cases that converged")
        w.dataset("comparison/n_joints", p.comparison_n_joints, "", "(M,) joints of each model")


def read_params(path) -> ParamsResult:
    with open_artifact(path, "params") as art:
        g = art.array
        lengths = g("params/lengths_mm", ndim=1)
        k = g("params/stiffness_nmm_per_rad", ndim=2, shape_prefix=(lengths.size - 1,))
        known = {"model", "n_joints", "objective", "format", "kind", "schema_version", "mricath_version", "stage",
                 "created_utc", "config_text", "config_path", "inputs_json"}
        meta = {key: (v.decode() if isinstance(v, bytes) else v) for key, v in art.attrs.items() if key not in known}
        L = list
        return ParamsResult(
            model_name=str(art.attr("model", "prb")), lengths_mm=lengths, stiffness_nmm_per_rad=k,
            vector=g("params/vector", ndim=1), vector_names=L(g("params/vector_names")),
            objective=float(g("objective/total")), group_names=L(g("objective/group_names")),
            group_weights=g("objective/group_weights"), per_group=g("objective/per_group"),
            point_names=L(g("objective/point_names")), point_s_mm=g("objective/point_s_mm"), alpha=g("objective/alpha"),
            beta=g("objective/beta"), per_point=g("objective/per_point"),
            per_point_position=g("objective/per_point_position"), per_point_orientation=g("objective/per_point_orientation"),
            case_names=L(g("objective/case_names")), case_groups=L(g("objective/case_groups")),
            per_case=g("objective/per_case"), position_error_mm=g("objective/position_error_mm", ndim=2),
            angle_error_rad=g("objective/angle_error_rad", ndim=2), converged=g("objective/converged").astype(bool),
            history_best_cost=g("history/best_cost"), history_mean_pbest_cost=g("history/mean_pbest_cost"),
            comparison_names=L(g("comparison/names")), comparison_objective=g("comparison/objective"),
            comparison_per_group=g("comparison/per_group", ndim=2), comparison_per_point=g("comparison/per_point", ndim=2),
            comparison_tip_error_mean_mm=g("comparison/tip_error_mean_mm"),
            comparison_tip_error_max_mm=g("comparison/tip_error_max_mm"),
            comparison_n_converged=g("comparison/n_converged"), comparison_n_joints=g("comparison/n_joints"), meta=meta,
        )


# --- actuate (issue 5): kind "actuate" ------------------------------------------------------
@dataclass
class ActuateSet:
    """Currents that drive a model's tip along a target path, and what they achieve.

    T path points, n_coils coils, M evaluated models (paper Figs. 2–3: the tips of other
    models under the same currents and their distance to the inverted model's tip).
    """

    target_mm: np.ndarray  # (T, 3) target tip positions, catheter frame
    currents_a: np.ndarray  # (T, n_coils)
    coil_names: list[str]
    tip_mm: np.ndarray  # (T, 3) achieved tip of the inverted model (NaN where its solve failed)
    residual_mm: np.ndarray  # (T,) matched-component residual ‖P (x* − x)‖
    distance_mm: np.ndarray  # (T,) full 3-D distance ‖x* − x‖
    converged: np.ndarray  # (T,) Newton on the currents terminated (reached, or the closest reachable point)
    reached: np.ndarray  # (T,) residual ≤ reach_tol_mm
    flag_reason: list[str]  # (T,) "" when reached; "unreachable: …" or the failure
    iterations: np.ndarray  # (T,)
    model: str  # label of the inverted model (e.g. "3R", "rod")
    match: str  # "position" or "in_plane"
    plane_normal: np.ndarray | None  # (3,) for match == "in_plane"
    reach_tol_mm: float
    max_current_a: float
    path_kind: str  # "circle" or "csv"
    rank: np.ndarray | None = None  # (T,) numerical rank of dx/du at the solution
    solve_time_s: np.ndarray | None = None  # (T,)
    joint_angles_rad: np.ndarray | None = None  # (T, n, 3) PRB only
    eval_labels: list[str] = field(default_factory=list)  # (M,)
    eval_tip_mm: np.ndarray | None = None  # (M, T, 3)
    eval_error_mm: np.ndarray | None = None  # (M, T) ‖x_model − x_inverted‖
    eval_converged: np.ndarray | None = None  # (M, T)
    eval_solve_time_s: np.ndarray | None = None  # (M, T)
    approach_currents_a: np.ndarray | None = None  # (A, n_coils) currents from zero to the first point, in order
    approach_tip_mm: np.ndarray | None = None  # (A, 3)
    replay_tip_mm: np.ndarray | None = None  # (T, 3) inverted model re-simulated along approach + path currents
    replay_error_mm: np.ndarray | None = None  # (T,) ‖replay − achieved‖ (≠ 0: another equilibrium branch)
    surrogate: str = ""  # PRB model whose inverse predicted the currents ("" if none)
    surrogate_currents_a: np.ndarray | None = None  # (T, n_coils)

    @property
    def n_points(self) -> int:
        return self.target_mm.shape[0]


def write_actuate(path, a: ActuateSet, provenance: Provenance) -> None:
    T = a.n_points
    attrs = {"model": a.model, "n_points": T, "n_reached": int(np.sum(a.reached)), "coil_names": json.dumps(list(a.coil_names)),
             "match": a.match, "path_kind": a.path_kind, "reach_tol_mm": float(a.reach_tol_mm),
             "max_current_a": float(a.max_current_a), "eval_labels": json.dumps(list(a.eval_labels)),
             "surrogate": a.surrogate}
    with ArtifactWriter(path, "actuate", provenance, attrs) as w:
        w.dataset("target/position_mm", a.target_mm, "mm", "(T, 3) target tip positions, catheter frame")
        w.dataset("currents_a", np.asarray(a.currents_a, float).reshape(T, -1), "A", "(T, n_coils) computed coil currents",
                  columns=json.dumps(list(a.coil_names)))
        w.dataset("achieved/position_mm", a.tip_mm, "mm", "(T, 3) tip of the inverted model under the currents (NaN: solve failed)")
        w.dataset("residual_mm", a.residual_mm, "mm", "(T,) residual of the matched components ‖P (x* − x)‖")
        w.dataset("distance_mm", a.distance_mm, "mm", "(T,) full 3-D distance ‖x* − x‖")
        w.dataset("converged", np.asarray(a.converged, bool), "", "(T,) Newton on the currents terminated (reached or closest reachable point)")
        w.dataset("reached", np.asarray(a.reached, bool), "", "(T,) residual ≤ reach_tol_mm")
        w.dataset("unreachable", ~np.asarray(a.reached, bool), "", "(T,) target not reached (see flag_reason)")
        w.dataset("flag_reason", np.array(list(a.flag_reason), dtype=object), "", "(T,) why a point is not reached, '' if reached")
        w.dataset("iterations", np.asarray(a.iterations, int), "", "(T,) Newton iterations on the currents")
        if a.plane_normal is not None:
            w.dataset("target/plane_normal", np.asarray(a.plane_normal, float), "", "(3,) normal of the matching plane (match: in_plane)")
        opt = {
            "rank": (a.rank, "", "(T,) numerical rank of dx/du at the solution (≤ 2: no torque about B0)"),
            "solve_time_s": (a.solve_time_s, "s", "(T,) wall time per point"),
            "joint_angles_rad": (a.joint_angles_rad, "rad", "(T, n, 3) PRB joint coordinates of the solution"),
            "evaluation/tip_position_mm": (a.eval_tip_mm, "mm", "(M, T, 3) tips of the evaluated models under the currents"),
            "evaluation/tip_error_mm": (a.eval_error_mm, "mm", "(M, T) distance of each evaluated model's tip to the inverted model's tip"),
            "evaluation/converged": (a.eval_converged, "", "(M, T) evaluated model's solve converged"),
            "evaluation/solve_time_s": (a.eval_solve_time_s, "s", "(M, T) wall time per case"),
            "approach/currents_a": (a.approach_currents_a, "A", "(A, n_coils) currents from zero to the first point, applied in order before the path"),
            "approach/tip_position_mm": (a.approach_tip_mm, "mm", "(A, 3) tip of the inverted model along the approach"),
            "replay/tip_position_mm": (a.replay_tip_mm, "mm", "(T, 3) inverted model re-simulated from zero currents along approach + path"),
            "surrogate/currents_a": (a.surrogate_currents_a, "A", "(T, n_coils) currents of the surrogate PRB inverse (the predictor)"),
            "replay/error_mm": (a.replay_error_mm, "mm", "(T,) distance replay − achieved (non-zero: the sequence reaches another equilibrium branch)"),
        }
        w.optional(opt)
        if a.eval_labels:
            w.dataset("evaluation/labels", np.array(list(a.eval_labels), dtype=object), "", "(M,) evaluated model labels")


def read_actuate(path) -> ActuateSet:
    with open_artifact(path, "actuate") as art:
        T = int(art.attr("n_points"))
        g = lambda n, **kw: art.array(n, **kw) if art.has(n) else None  # noqa: E731
        labels = g("evaluation/labels")
        return ActuateSet(
            target_mm=art.array("target/position_mm", ndim=2, shape_prefix=(T, 3)),
            currents_a=art.array("currents_a", ndim=2, shape_prefix=(T,)),
            coil_names=json.loads(art.attr("coil_names", "[]")),
            tip_mm=art.array("achieved/position_mm", ndim=2, shape_prefix=(T, 3)),
            residual_mm=art.array("residual_mm", ndim=1, shape_prefix=(T,)),
            distance_mm=art.array("distance_mm", ndim=1, shape_prefix=(T,)),
            converged=art.array("converged", ndim=1, shape_prefix=(T,)).astype(bool),
            reached=art.array("reached", ndim=1, shape_prefix=(T,)).astype(bool),
            flag_reason=[str(x) for x in art.array("flag_reason", ndim=1, shape_prefix=(T,))],
            iterations=art.array("iterations", ndim=1, shape_prefix=(T,)),
            model=str(art.attr("model", "")), match=str(art.attr("match", "position")),
            plane_normal=g("target/plane_normal"), reach_tol_mm=float(art.attr("reach_tol_mm")),
            max_current_a=float(art.attr("max_current_a")), path_kind=str(art.attr("path_kind", "")),
            rank=g("rank"), solve_time_s=g("solve_time_s"), joint_angles_rad=g("joint_angles_rad"),
            eval_labels=[] if labels is None else [str(x) for x in labels],
            eval_tip_mm=g("evaluation/tip_position_mm"), eval_error_mm=g("evaluation/tip_error_mm"),
            eval_converged=None if g("evaluation/converged") is None else g("evaluation/converged").astype(bool),
            eval_solve_time_s=g("evaluation/solve_time_s"), approach_currents_a=g("approach/currents_a"),
            approach_tip_mm=g("approach/tip_position_mm"), replay_tip_mm=g("replay/tip_position_mm"),
            replay_error_mm=g("replay/error_mm"), surrogate=str(art.attr("surrogate", "")),
            surrogate_currents_a=g("surrogate/currents_a"),
        )


# --- compare (issue 5): kind "compare" -----------------------------------------------------
def write_compare(path, res, provenance: Provenance, figures: dict[str, str] | None = None) -> None:
    """Write a :class:`~mricath_cli.stages.compare.CompareResult`.

    Layout: ``measured/`` (s_mm, positions_mm, currents_a, valid), one group
    ``models/<k>/`` per model (attrs label, color; positions_mm, tip_error_mm,
    shape_rms_mm, tip_angle_deg, converged, solve_time_s) and ``summary/`` (one entry
    per model: label, mean/max tip error, mean shape RMS, mean tip angle, solve time).
    """
    rows = res.summary_rows()
    attrs = {"n_models": len(res.models), "labels": json.dumps([m.label for m in res.models]),
             "figures": json.dumps(figures or {})}
    with ArtifactWriter(path, "compare", provenance, attrs) as w:
        m = res.measured
        w.dataset("measured/s_mm", m.s_mm, "mm", "arc lengths")
        w.dataset("measured/positions_mm", m.positions_mm, "mm", "(T, S, 3) measured shapes")
        w.dataset("measured/currents_a", m.currents_a, "A", "(T, n_coils) currents", columns=json.dumps(list(m.coil_names)))
        w.dataset("measured/valid", res.valid, "", "(T,) measured frame usable")
        for k, mc in enumerate(res.models):
            g = f"models/{k}"
            w.group_attrs(g, label=mc.label, color=mc.color)
            w.dataset(f"{g}/positions_mm", mc.shapes.positions_mm, "mm", "(T, S, 3) model shapes under the measured currents")
            w.dataset(f"{g}/tip_error_mm", mc.tip_error_mm, "mm", "(T,) tip position error (paper Fig. 4)")
            w.dataset(f"{g}/shape_rms_mm", mc.shape_rms_mm, "mm", "(T,) RMS over arc length of the position error")
            w.dataset(f"{g}/tip_angle_deg", mc.tip_angle_deg, "deg", "(T,) angle between tip tangents")
            w.dataset(f"{g}/converged", mc.shapes.valid_mask(), "", "(T,) model solve converged")
            w.dataset(f"{g}/solve_time_s", mc.shapes.solve_time_s if mc.shapes.solve_time_s is not None else np.full(m.n_cases, np.nan), "s", "(T,) solve time per case")
        w.dataset("summary/label", np.array([r["model"] for r in rows], dtype=object), "", "model labels")
        for key, unit in [("mean_tip_error_mm", "mm"), ("max_tip_error_mm", "mm"), ("mean_shape_rms_mm", "mm"),
                          ("mean_tip_angle_deg", "deg"), ("solve_time_per_case_s", "s"), ("paper_solve_time_s", "s")]:
            w.dataset(f"summary/{key}", np.array([r[key] for r in rows], float), unit, key.replace("_", " "))


def read_compare_summary(path) -> list[dict]:
    """The summary table of a compare artifact (one dict per model)."""
    with open_artifact(path, "compare") as art:
        labels = list(art.array("summary/label"))
        keys = ["mean_tip_error_mm", "max_tip_error_mm", "mean_shape_rms_mm", "mean_tip_angle_deg",
                "solve_time_per_case_s", "paper_solve_time_s"]
        cols = {k: art.array(f"summary/{k}") for k in keys}
        figs = json.loads(art.attr("figures", "{}"))
    rows = [{"model": lab, **{k: float(cols[k][i]) for k in keys}} for i, lab in enumerate(labels)]
    for r in rows:
        r["figures"] = figs
    return rows


# --- synth / reconstruct (issue 4): kinds "rig" and "truth" ---------------------------------
@dataclass
class RigData:
    """A catadioptric rig: camera, mirror plane (camera frame) and the catheter frame's pose.

    Written by ``reconstruct`` (calibrated, kind ``rig``) and by ``synth`` (exact, inside
    ``truth.h5`` under ``rig/``).
    """

    K: np.ndarray  # (3, 3)
    dist: np.ndarray  # (5,) k1, k2, p1, p2, k3
    width: int
    height: int
    mirror_normal: np.ndarray  # (3,) unit, camera frame; the camera is on the side nᵀX < d
    mirror_d_mm: float
    R_cam_cath: np.ndarray  # (3, 3) catheter → camera
    t_cam_cath_mm: np.ndarray  # (3,)
    source: str = "calibrated"  # or "truth"
    stats: dict[str, tuple[np.ndarray, str, str]] = field(default_factory=dict)  # name → (data, unit, description)
    mirror_outline_px: np.ndarray | None = None  # (N, 2) the mirror's outline in the image (observed px), if known
    mirror_corners_cam_mm: np.ndarray | None = None  # (4, 3) the mirror rectangle (synthetic rigs: exact)


def _rig_datasets(rig: RigData, prefix: str = "") -> dict:
    d = {
        f"{prefix}camera/K": (rig.K, "px", "(3, 3) intrinsics"),
        f"{prefix}camera/dist": (np.asarray(rig.dist, float), "", "(5,) OpenCV distortion k1, k2, p1, p2, k3"),
        f"{prefix}camera/image_size_px": (np.array([rig.width, rig.height]), "px", "(width, height)"),
        f"{prefix}mirror/normal": (rig.mirror_normal, "", "(3,) unit normal n of the mirror plane nᵀX = d, camera frame"),
        f"{prefix}mirror/d_mm": (float(rig.mirror_d_mm), "mm", "offset d of the mirror plane nᵀX = d (> 0)"),
        f"{prefix}registration/R_cam_cath": (rig.R_cam_cath, "", "(3, 3) rotation catheter → camera frame"),
        f"{prefix}registration/t_cam_cath_mm": (rig.t_cam_cath_mm, "mm", "(3,) X_cam = R X_cath + t"),
    }
    if rig.mirror_outline_px is not None:
        d[f"{prefix}mirror/outline_px"] = (np.asarray(rig.mirror_outline_px, float), "px", "(N, 2) mirror outline in the image (observed px)")
    for k, (data, unit, desc) in rig.stats.items():
        d[f"{prefix}{k}"] = (data, unit, desc)
    return d


def write_rig(path, rig: RigData, provenance: Provenance, attrs: dict | None = None) -> None:
    a = {"source": rig.source}
    a.update(attrs or {})
    with ArtifactWriter(path, "rig", provenance, a) as w:
        w.optional(_rig_datasets(rig))


def _read_rig(art: Artifact, prefix: str = "") -> RigData:
    K = art.array(f"{prefix}camera/K", ndim=2, shape_prefix=(3, 3))
    size = art.array(f"{prefix}camera/image_size_px", ndim=1, shape_prefix=(2,))
    n = art.array(f"{prefix}mirror/normal", ndim=1, shape_prefix=(3,))
    if not np.isfinite(K).all() or abs(np.linalg.norm(n) - 1) > 1e-6:
        raise ArtifactError(art.path, f"{prefix}camera/K", "rig is not finite or its mirror normal is not a unit vector")
    return RigData(K=K, dist=art.array(f"{prefix}camera/dist", ndim=1, shape_prefix=(5,)), width=int(size[0]), height=int(size[1]),
                   mirror_normal=n, mirror_d_mm=float(art.array(f"{prefix}mirror/d_mm")),
                   R_cam_cath=art.array(f"{prefix}registration/R_cam_cath", ndim=2, shape_prefix=(3, 3)),
                   t_cam_cath_mm=art.array(f"{prefix}registration/t_cam_cath_mm", ndim=1, shape_prefix=(3,)),
                   source=str(art.attr("source", "calibrated")),
                   mirror_outline_px=art.array(f"{prefix}mirror/outline_px", ndim=2) if art.has(f"{prefix}mirror/outline_px") else None,
                   mirror_corners_cam_mm=(art.array(f"{prefix}mirror/corners_cam_mm", ndim=2, shape_prefix=(4, 3))
                                          if art.has(f"{prefix}mirror/corners_cam_mm") else None))


def read_rig(path) -> RigData:
    """A rig artifact (``reconstruct``), or the exact rig inside a ``truth`` artifact (``synth``)."""
    with open_artifact(path, ("rig", "truth")) as art:
        return _read_rig(art, "rig/" if art.kind == "truth" else "")


def write_truth(path, shapes: ShapeSet, rig: RigData, provenance: Provenance, extras: dict | None = None,
                attrs: dict | None = None) -> None:
    """Ground truth of a synthetic experiment: the shape-set layout (so ``read_shape_set(path,
    ("truth",))`` reads it) plus the exact rig under ``rig/`` and ``extras`` (name → (data, unit, description))."""
    ex = dict(shapes.extras)
    ex.update(_rig_datasets(rig, "rig/"))
    ex.update(extras or {})
    s2 = ShapeSet(**{**shapes.__dict__, "extras": ex})
    write_shape_set(path, s2, provenance, attrs, kind="truth")
