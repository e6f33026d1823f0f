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
        a["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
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


def write_shape_set(path, shapes: ShapeSet, provenance: Provenance, attrs: dict | None = None) -> None:
    T = shapes.n_cases
    a = {"model": shapes.model, "n_cases": T, "coil_names": json.dumps(list(shapes.coil_names))}
    a.update(attrs or {})
    with ArtifactWriter(path, "shape_set", provenance, a) as w:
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
            "convergence/residual": (shapes.residual, "N·mm", "(T,) final residual"),
            "convergence/solve_time_s": (shapes.solve_time_s, "s", "(T,) wall time per case"),
            "joint_angles_rad": (shapes.joint_angles_rad, "rad", "(T, n, 3) PRB joint exponential coordinates"),
            "model/lengths_mm": (shapes.prb_lengths_mm, "mm", "(n+1,) PRB link lengths r_0..r_n"),
            "model/stiffness_nmm_per_rad": (shapes.prb_stiffness_nmm_per_rad, "N·mm/rad", "(n, 3) PRB joint stiffness (bend x, bend y, twist)"),
        }
        for name, (data, unit, desc) in opt.items():
            if data is not None:
                w.dataset(name, data, unit, desc)
        if shapes.case_names is not None:
            w.dataset("case_names", np.array(list(shapes.case_names), dtype=object), "", "(T,) load-case names")
        for name, (data, unit, desc) in shapes.extras.items():
            w.dataset(name, data, unit, desc)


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
