"""Plausible ranges of the physical config fields: the one table (issue 22).

A value that passes its type and sign checks can still be a unit slip: a length in
metres (a 0.1 mm catheter), E in Pa, a density in kg/m³, B0 in gauss, currents in mA.
Every physical field has a range here; outside it the run stops (exit 2) with one line
that names the field and suggests the likely slip. ``--allow-implausible`` (on every
stage command; or ``MRICATH_ALLOW_IMPLAUSIBLE=1`` in the environment) runs it anyway:
each such value is printed as a warning and recorded in the artifact's root attribute
``allow_implausible`` (a JSON list). ``docs/config-reference.md``'s *plausible* column is
generated from :data:`RANGES`.

The ranges also bound every float that reaches a solver or OpenCV, so an extreme value
(1e308, 1e-300) exits 2 in one line instead of overflowing, underflowing or hanging; those
bounds hold even under ``--allow-implausible`` (:attr:`Range.hard`).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
from dataclasses import dataclass
from typing import Any, Iterator

ALLOW_ENV = "MRICATH_ALLOW_IMPLAUSIBLE"

METRES = (1e3, "metres")
CM = (10.0, "cm")
UM = (1e-3, "µm")


@dataclass(frozen=True)
class Range:
    """The plausible magnitudes of one field: ``lo ≤ |v| ≤ hi`` (a vector: its norm).

    ``zero``: 0 is allowed as well (a solid tube's inner diameter). ``slips``: (factor, unit)
    pairs, the field's value being ``factor ×`` the value given in that unit; the message
    suggests the slip whose corrected value lies in range, closest to ``typical``. ``hard``:
    the solver's own limits (by default 10⁹ beyond the range on either side), refused even
    under ``--allow-implausible``.
    """

    lo: float | None
    hi: float
    unit: str
    label: str = ""
    typical: float | None = None
    slips: tuple[tuple[float, str], ...] = ()
    zero: bool = False
    norm: bool = False
    hard: tuple[float, float] | None = None

    def text(self) -> str:
        """The range as the docs print it (``0.3–20 mm``, ``‖v‖ ≤ 12 T`` for a vector's norm, ``0 or 0.05–20 mm``)."""
        core = f"≤ {self.hi:g}" if self.lo is None else f"{self.lo:g}–{self.hi:g}"
        core = ("‖v‖ " if self.norm else "") + core
        return (f"0 or {core}" if self.zero and self.lo is not None else core) + (f" {self.unit}" if self.unit else "")

    def hard_bounds(self) -> tuple[float, float]:
        if self.hard is not None:
            return self.hard
        return ((self.lo or 0.0) * 1e-9, self.hi * 1e9)


_LEN = (METRES, CM, UM)
_E = ((1e-6, "Pa"), (1e-3, "kPa"), (1e3, "GPa"))
_RHO = ((1e-9, "kg/m³"), (1e-6, "g/cm³"))
_A = ((1e-3, "mA"),)
_N = ((1e-3, "mN"),)

RANGES: dict[str, Range] = {
    # catheter (Table III)
    "TubeConfig.outer_diameter_mm": Range(0.3, 20.0, "mm", "outer diameter", 3.0, _LEN),
    "TubeConfig.inner_diameter_mm": Range(0.05, 19.0, "mm", "inner diameter", 2.0, _LEN, zero=True),
    "TubeConfig.length_mm": Range(5.0, 2000.0, "mm", "length", 100.0, _LEN),
    "TubeConfig.youngs_modulus_mpa": Range(0.01, 1e5, "MPa", "E", 5.0, _E),
    "TubeConfig.shear_modulus_mpa": Range(0.003, 1e5, "MPa", "G", 2.0, _E),
    "TubeConfig.density_kg_per_mm3": Range(1e-7, 2.5e-5, "kg/mm³", "density", 1.1e-6, _RHO),
    "SegmentConfig.length_mm": Range(0.1, 2000.0, "mm", "segment length", 30.0, _LEN),
    "SegmentConfig.outer_diameter_mm": Range(0.3, 20.0, "mm", "outer diameter", 3.0, _LEN),
    "SegmentConfig.inner_diameter_mm": Range(0.05, 19.0, "mm", "inner diameter", 2.0, _LEN, zero=True),
    "SegmentConfig.youngs_modulus_mpa": Range(0.01, 1e5, "MPa", "E", 5.0, _E),
    "SegmentConfig.shear_modulus_mpa": Range(0.003, 1e5, "MPa", "G", 2.0, _E),
    "SegmentConfig.density_kg_per_mm3": Range(1e-7, 2.5e-5, "kg/mm³", "density", 1.1e-6, _RHO),
    "CoilSetConfig.s_mm": Range(0.1, 2000.0, "mm", "coil-set position", 70.0, _LEN, zero=True),
    "CoilSetConfig.length_mm": Range(0.1, 500.0, "mm", "coil-set length", 5.0, _LEN, zero=True),
    "CoilSetConfig.mass_kg": Range(1e-6, 0.1, "kg", "coil-set mass", 2e-4, ((1e-3, "g"), (1e-6, "mg")), zero=True),
    "CoilSetConfig.wire_diameter_mm": Range(0.005, 2.0, "mm", "wire diameter", 0.1, _LEN),
    "CoilConfig.turns": Range(1.0, 1e5, "", "turns", 50.0),
    "CoilConfig.area_mm2": Range(0.01, 2000.0, "mm²", "coil area", 20.0, ((1e6, "m²"), (100.0, "cm²"))),
    "FieldConfig.b0_t": Range(None, 12.0, "T", "B0", 3.0, ((1e-3, "mT"), (1e-4, "gauss")), zero=True, norm=True,
                              hard=(0.0, 1e5)),
    "GravityConfig.acceleration_mps2": Range(0.1, 100.0, "m/s²", "g", 9.81, ((1e-3, "mm/s²"),)),
    "GravityConfig.fluid_density_kg_per_mm3": Range(1e-10, 2.5e-5, "kg/mm³", "fluid density", 1e-6, _RHO, zero=True),
    # rod options
    "RodOptions.youngs_scale": Range(1e-3, 1e3, "", "rod.youngs_scale", 1.0, hard=(1e-6, 1e6)),
    "RodOptions.shear_scale": Range(1e-3, 1e3, "", "rod.shear_scale", 1.0, hard=(1e-6, 1e6)),
    "RodOptions.intrinsic_curvature_per_mm": Range(None, 2.0, "rad/mm", "intrinsic curvature", 0.01, zero=True, norm=True,
                                                   hard=(0.0, 100.0)),
    "RodOptions.shear_stiffness_n": Range(1e-3, 1e9, "N", "κGA", 1e3),
    "RodOptions.extension_stiffness_n": Range(1e-3, 1e9, "N", "EA", 1e3),
    # PRB parameters
    "PRBParamsFile.lengths_mm": Range(1e-3, 2000.0, "mm", "link length", 20.0, _LEN),
    "PRBParamsFile.k_pairs_nmm_per_rad": Range(1e-6, 1e6, "N·mm/rad", "stiffness", 1.0, ((1e3, "N·m/rad"),)),
    "PRBParamsFile.stiffness_nmm_per_rad": Range(1e-6, 1e6, "N·mm/rad", "stiffness", 1.0, ((1e3, "N·m/rad"),)),
    "CalibrateParamsConfig.min_link_mm": Range(1e-4, 100.0, "mm", "min_link_mm", 0.1, _LEN),
    "CalibrateParamsConfig.bend_nmm_per_rad": Range(1e-6, 1e6, "N·mm/rad", "bending stiffness bound", 1.0),
    "CalibrateParamsConfig.twist_nmm_per_rad": Range(1e-6, 1e6, "N·mm/rad", "twist stiffness bound", 1.0),
    # loads, currents, contact
    "WrenchConfig.force_n": Range(None, 100.0, "N", "force", 0.05, _N, zero=True, norm=True, hard=(0.0, 1e6)),
    "WrenchConfig.torque_nmm": Range(None, 1e4, "N·mm", "torque", 1.0, ((1e3, "N·m"),), zero=True, norm=True,
                                     hard=(0.0, 1e9)),
    "ActuationConfig.currents_a": Range(None, 5.0, "A", "current", 0.2, _A, zero=True, hard=(0.0, 1e5)),
    "ActuateSolverConfig.max_current_a": Range(1e-6, 5.0, "A", "max_current_a", 0.3, _A),
    "ActuateSolverConfig.initial_currents_a": Range(None, 5.0, "A", "initial current", 0.1, _A, zero=True, hard=(0.0, 1e5)),
    "ActuateSolverConfig.max_step_a": Range(1e-9, 5.0, "A", "max_step_a", 0.05, _A),
    "ActuateSolverConfig.fd_step_a": Range(1e-12, 0.1, "A", "fd_step_a", 1e-6),
    "ContactForceTargetConfig.force_n": Range(1e-6, 100.0, "N", "contact force", 0.01, _N),
    "SurfaceConfig.stiffness_n_per_mm": Range(1e-6, 1e6, "N/mm", "contact stiffness", 1.0, ((1e-3, "N/m"),)),
    "SurfaceConfig.point_mm": Range(None, 1e4, "mm", "surface point", 100.0, zero=True, norm=True),
    "SurfaceConfig.radius_mm": Range(0.1, 1e4, "mm", "sphere radius", 50.0, _LEN),
    "ContactConfig.friction_coefficient": Range(1e-4, 5.0, "", "μ", 0.3, zero=True),
    "CirclePathConfig.center_mm": Range(None, 1e4, "mm", "circle centre", 100.0, zero=True, norm=True),
    "CirclePathConfig.radius_mm": Range(1e-3, 1e4, "mm", "circle radius", 10.0, _LEN),
    # dynamics (issue 25; docs/dynamics.md)
    "FluidConfig.added_mass_coefficient": Range(0.01, 5.0, "", "C_a", 1.0, zero=True),
    "FluidConfig.drag_coefficient": Range(0.01, 50.0, "", "C_d", 1.2, zero=True),
    "FluidConfig.linear_drag_ns_per_mm2": Range(1e-15, 1e-2, "N·s/mm²", "linear drag", 1e-8, zero=True),
    "FluidConfig.kelvin_voigt_time_s": Range(1e-7, 1.0, "s", "Kelvin–Voigt time", 2e-3, ((1e-3, "ms"),), zero=True),
    "DynamicsConfig.dt_s": Range(1e-7, 0.5, "s", "time step", 1e-3, ((1e-3, "ms"),)),
    "DynamicsContactConfig.penalty_stiffness_n_per_mm": Range(1e-6, 1e6, "N/mm", "contact stiffness", 1.0, ((1e-3, "N/m"),)),
    "DynamicsContactConfig.damping_s_per_mm": Range(1e-9, 10.0, "s/mm", "contact damping", 0.05, zero=True),
    "DynamicsContactConfig.friction_velocity_mm_per_s": Range(1e-6, 1e4, "mm/s", "friction regularization velocity", 0.5),
    "DynamicsContactConfig.penetration_tolerance_mm": Range(1e-9, 100.0, "mm", "penetration tolerance", 0.01),
    "DynamicsConfig.t_end_s": Range(1e-6, 1e5, "s", "simulated time", 2.0),
    "CurrentsStepConfig.before_a": Range(None, 5.0, "A", "current", 0.2, _A, zero=True, hard=(0.0, 1e5)),
    "CurrentsStepConfig.after_a": Range(None, 5.0, "A", "current", 0.2, _A, zero=True, hard=(0.0, 1e5)),
    "CurrentsSineConfig.offset_a": Range(None, 5.0, "A", "current", 0.2, _A, zero=True, hard=(0.0, 1e5)),
    "CurrentsSineConfig.amplitude_a": Range(None, 5.0, "A", "current", 0.2, _A, zero=True, hard=(0.0, 1e5)),
    "CurrentsSineConfig.frequency_hz": Range(1e-4, 1e4, "Hz", "frequency", 1.0),
    "BaseSineConfig.amplitude_mm": Range(None, 1e3, "mm", "base amplitude", 2.0, _LEN, zero=True, norm=True),
    "BaseSineConfig.rotation_amplitude_rad": Range(None, 3.0, "rad", "base rotation amplitude", 0.05, zero=True, norm=True),
    "BaseSineConfig.frequency_hz": Range(1e-4, 1e3, "Hz", "base frequency", 1.0),
    # vision: boards, walls, cameras
    "BoardConfig.square_mm": Range(0.2, 500.0, "mm", "square_mm", 5.0, _LEN),
    "BoardConfig.marker_mm": Range(0.1, 500.0, "mm", "marker_mm", 3.0, _LEN),
    "BoardConfig.margin_mm": Range(0.01, 1000.0, "mm", "margin_mm", 3.0, _LEN, zero=True),
    "TankWallConfig.distance_mm": Range(1.0, 1e5, "mm", "tank-wall distance", 5000.0, _LEN),
    "TankWallConfig.thickness_mm": Range(0.01, 200.0, "mm", "tank-wall thickness", 6.0, _LEN, zero=True),
    "SynthCameraConfig.focal_mm": Range(1.0, 5000.0, "mm", "focal length", 300.0, _LEN),
    "SynthCameraConfig.pixel_mm": Range(1e-4, 0.1, "mm", "pixel pitch", 0.005, (UM,)),
    "SynthCameraConfig.position_mm": Range(None, 1e5, "mm", "camera position", 6000.0, zero=True, norm=True),
    "ReconCameraConfig.focal_mm": Range(1.0, 5000.0, "mm", "focal length", 300.0, _LEN),
    "ReconCameraConfig.pixel_mm": Range(1e-4, 0.1, "mm", "pixel pitch", 0.005, (UM,)),
    "SynthMirrorConfig.width_mm": Range(1.0, 1e4, "mm", "mirror width", 170.0, _LEN),
    "SynthMirrorConfig.height_mm": Range(1.0, 1e4, "mm", "mirror height", 130.0, _LEN),
    "SynthMirrorConfig.center_mm": Range(None, 1e5, "mm", "mirror centre", 100.0, zero=True, norm=True),
    "SynthCameraConfig.look_at_mm": Range(None, 1e5, "mm", "camera target", 100.0, zero=True, norm=True),
    "SynthCameraConfig.distortion": Range(None, 1e3, "", "distortion coefficient", 0.1, zero=True),
    "SynthCameraConfig.principal_offset_px": Range(None, 1e4, "px", "principal offset", 10.0, zero=True),
    "SynthBoardPoseConfig.center_mm": Range(None, 1e5, "mm", "board centre", 50.0, zero=True, norm=True),
    "SynthBoardPoseConfig.tilt_deg": Range(None, 360.0, "deg", "board tilt", 10.0, zero=True, norm=True),
    "BoardFrameConfig.origin_mm": Range(None, 1e5, "mm", "board origin", 50.0, zero=True, norm=True),
    "SynthOutputConfig.render_step_mm": Range(1e-3, 100.0, "mm", "render step", 0.75, hard=(1e-4, 1e4)),
    "SceneConfig.blur_sigma_px": Range(0.01, 100.0, "px", "blur σ", 1.0, zero=True, hard=(0.0, 1e3)),
    "SceneConfig.clutter_size_px": Range(0.1, 1e4, "px", "clutter size", 20.0, hard=(1e-3, 1e5)),
    "SceneConfig.coil_band_mm": Range(0.01, 500.0, "mm", "coil band", 6.0, zero=True),
    "SceneConfig.tip_cap_mm": Range(0.01, 50.0, "mm", "tip cap", 1.0, zero=True),
    "SegmentationConfig.step_px": Range(0.1, 100.0, "px", "profile spacing", 3.0, hard=(1e-2, 1e4)),
    "FitConfig.tip_cap_mm": Range(0.01, 50.0, "mm", "tip cap", 1.0),
    # solver steps whose extremes would stall a solve
    "RodOptions.first_step_level": Range(1e-6, 100.0, "rad", "first_step_level", 1.0, hard=(1e-9, 1e4)),
    "RodOptions.max_step_rotation_rad": Range(1e-3, 10.0, "rad", "max_step_rotation_rad", 1.5, hard=(1e-4, 100.0)),
    "IdentifyFitConfig.fd_step": Range(1e-10, 1.0, "", "fd_step", 1e-4, hard=(1e-14, 10.0)),
    "LoadGroupConfig.values": Range(None, 1e4, "", "load value (N or N·mm)", 0.1, zero=True, hard=(0.0, 1e9)),
}
"""``"<config model>.<field>"`` → its plausible range (the one source of the docs' column)."""

IDENTIFY_PARAMETERS = {r"E(_.+)?_mpa": "TubeConfig.youngs_modulus_mpa", r"G(_.+)?_mpa": "TubeConfig.shear_modulus_mpa",
                       r"b0_magnitude_t": "FieldConfig.b0_t", r"s_.+_mm": "CoilSetConfig.s_mm"}
"""identify's parameters by name (regular expression) → the range of their ``initial`` and ``bounds``."""

_LOCAL = threading.local()  # per thread (a sweep runs points in threads); the flag reaches them by the environment


def _state() -> dict[str, Any]:
    d = _LOCAL.__dict__
    d.setdefault("allow", False)
    d.setdefault("notes", [])
    return d


def allowed() -> bool:
    """Whether implausible values are allowed: ``--allow-implausible`` or ``MRICATH_ALLOW_IMPLAUSIBLE=1``."""
    return bool(_state()["allow"]) or os.environ.get(ALLOW_ENV, "").strip().lower() in ("1", "true", "yes", "on")


@contextlib.contextmanager
def allowing(flag: bool) -> Iterator[None]:
    """One command's run: ``flag`` is its ``--allow-implausible``; the notes start empty. While a flagged run
    lasts, ``MRICATH_ALLOW_IMPLAUSIBLE=1`` is set too, so the worker processes a sweep starts inherit it."""
    st = _state()
    saved = dict(st, notes=list(st["notes"]))
    env = os.environ.get(ALLOW_ENV)
    st.update(allow=bool(flag) or bool(st["allow"]), notes=[])
    if flag:
        os.environ[ALLOW_ENV] = "1"
    try:
        yield
    finally:
        st.update(saved)
        if flag:
            if env is None:
                os.environ.pop(ALLOW_ENV, None)
            else:
                os.environ[ALLOW_ENV] = env


def notes() -> list[str]:
    """The implausible values let through in this run (for the artifact's provenance)."""
    return list(_state()["notes"])


def _numbers(value, norm: bool) -> list[float]:
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, (list, tuple)):
        if norm and value and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            return [math.hypot(*map(float, value))]
        return [x for v in value for x in _numbers(v, norm)]
    return []


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def problem(r: Range, value) -> tuple[str, bool] | None:
    """(message, hard) for the first implausible number of ``value``, or None."""
    for v in _numbers(value, r.norm):
        m = abs(v)
        if not math.isfinite(m):
            return f"{r.label or 'value'} = {v}: not a finite number", True
        if m == 0 and (r.zero or r.lo is None):
            continue
        inside = (r.lo is None or m >= r.lo) and m <= r.hi
        if inside:
            continue
        h_lo, h_hi = r.hard_bounds()
        hard = m < h_lo or m > h_hi
        what = f"{'|' + r.label + '|' if r.norm else r.label} = {_fmt(v if not r.norm else m)}" + (f" {r.unit}" if r.unit else "")
        fits = [(abs(math.log10(m * f / (r.typical or m * f))), name) for f, name in r.slips
                if (r.lo is None or m * f >= r.lo) and m * f <= r.hi]
        tail = "beyond what the solvers take" if hard else "--allow-implausible runs it anyway"
        if fits:
            return f"{what}: did you give {min(fits)[1]}? (plausible {r.text()}; {tail})", hard
        return f"{what} is outside the plausible range {r.text()} ({tail})", hard
    return None


def _report(source, field: str, msg: str, hard: bool) -> None:
    from .errors import InputError

    if hard or not allowed():
        raise InputError(source, field, msg)
    note = f"{field}: {msg.split(' (')[0]}"
    if note not in _state()["notes"]:
        _state()["notes"].append(note)
        print(f"warning: {source}: {note} (implausible; allowed by --allow-implausible)", file=sys.stderr)


def _models(annotation) -> list:
    """The config models a field's annotation holds (through Annotated, unions, lists, tuples, dicts)."""
    import types
    import typing

    from pydantic import BaseModel

    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _models(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType, list, tuple, dict):
        args = typing.get_args(annotation)
        return [m for a in (args[1:] if origin is dict else args) for m in _models(a)]
    return [annotation] if isinstance(annotation, type) and issubclass(annotation, BaseModel) else []


def check_plausible(model, data, source, loc: str = "") -> None:
    """Check every field of the raw config ``data`` for ``model`` (recursively, before validation, so a
    unit slip is named before what it breaks downstream) against :data:`RANGES`.

    Raises a one-line :class:`~mricath_cli.errors.InputError` naming ``source`` and the field,
    unless implausible values are :func:`allowed` (then each is a warning and a note).
    """
    if not isinstance(data, dict):
        return
    for name, v in data.items():
        info = model.model_fields.get(name) if isinstance(name, str) else None
        if info is None:
            continue
        key = f"{loc}{name}"
        r = RANGES.get(f"{model.__name__}.{name}")
        if r is not None and v is not None:
            hit = problem(r, v)
            if hit:
                _report(source, key, *hit)
        if model.__name__ == "IdentifyConfig" and name == "parameters" and isinstance(v, dict):
            _check_identify_parameters(v, source, key)
        subs = _models(info.annotation)
        if not subs:
            continue
        dict_field = isinstance(v, dict) and not any(set(v) <= set(m.model_fields) for m in subs)
        items = list(v.items()) if dict_field else list(enumerate(v)) if isinstance(v, list) else [(None, v)]
        for k, x in items:
            m = next((m for m in subs if isinstance(x, dict) and set(x) <= set(m.model_fields)), None)
            if m is not None:
                check_plausible(m, x, source, f"{key}." if k is None else f"{key}.{k}.")


def _check_identify_parameters(params: dict, source, key: str) -> None:
    """identify's ``initial`` and ``bounds`` of the moduli, B0 and coil-set positions, in their fields' ranges."""
    import re

    for pname, pv in params.items():
        rkey = next((k for rx, k in IDENTIFY_PARAMETERS.items() if isinstance(pname, str) and re.fullmatch(rx, pname)), None)
        if rkey is None or not isinstance(pv, dict):
            continue
        for which in ("initial", "bounds"):
            hit = problem(RANGES[rkey], pv.get(which)) if pv.get(which) is not None else None
            if hit:
                _report(source, f"{key}.{pname}.{which}", *hit)


def check_array(key: str, values, source, field: str) -> None:
    """Check the numbers of an input table (e.g. a currents CSV column) against ``RANGES[key]``:
    its largest magnitude and its smallest non-zero one."""
    import numpy as np

    a = np.asarray(values, float).ravel()
    nz = a[a != 0]
    for v in ([a[np.argmax(np.abs(a))]] if a.size else []) + ([nz[np.argmin(np.abs(nz))]] if nz.size else []):
        hit = problem(RANGES[key], float(v))
        if hit:
            _report(source, field, *hit)
            return
