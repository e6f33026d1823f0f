"""The ``control`` artifact (issue 26): the closed loop's (and the open loop's) time series, the controller state,
the metrics; :func:`write_control` and the checked :func:`read_control`. Layout: ``docs/control.md``.
"""

from __future__ import annotations

import json

import numpy as np

from ..errors import ArtifactError
from .provenance import Provenance
from .reader import open_artifact
from .thermal import write_heating_if_any
from .writer import ArtifactWriter

METRIC_NAMES = ("rms_error_mm", "max_error_mm", "final_error_mm", "settling_time_s", "overshoot_pct", "current_rms_a",
                "current_peak_a", "saturated_fraction", "slew_limited_fraction", "growth", "spectral_radius_median",
                "spectral_radius_max", "linear_unstable_fraction")
_STEP = (("t_s", "s", "(N,) simulation clock"), ("target_mm", "mm", "(N, 3) target tip, catheter frame"),
         ("true_tip_mm", "mm", "(N, 3) the true catheter's tip (base motion included)"),
         ("currents_a", "A", "(N, K) currents applied over (t_n, t_{n+1}]"),
         ("currents_eff_a", "A", "(N, K) the currents the catheter followed at t_n (after its lag)"),
         ("base_mm", "mm", "(N, 3) base displacement"), ("plant_ok", "", "(N,) the plant's solve converged"),
         ("tracking_error_mm", "mm", "(N,) ‖E (true tip − target)‖ on the matched components"),
         ("slew_limited", "", "(N,) the slew limit held the currents back"))
_FRAME_TIMES = (("frames/t_s", "s", "(F,) time each frame was taken"),
                ("frames/arrival_s", "s", "(F,) time it reached the controller"))
_FRAME_TIP = (("frames/measured_mm", "mm", "(F, 3) the measured tip (noise included)"),)
_FRAMES = _FRAME_TIMES + _FRAME_TIP
# the datasets both modes' controllers write (issues 26: position and force mode)
_UPDATE_HEAD = (("controller/t_s", "s", "(U,) time of each controller update"),
                ("controller/command_a", "A", "(U, K) commanded currents after the update"),
                ("controller/feedforward_a", "A", "(U, K) the feed-forward part"))
_UPDATE_FLAGS = (("controller/model_ok", "", "(U,) the model's solve converged"),
                 ("controller/saturated", "", "(U,) the command hit the current limit"))
_UPDATES = _UPDATE_HEAD + (
            ("controller/error_mm", "mm", "(U, m) matched error E (target − measured) used"),
            ("controller/model_tip_mm", "mm", "(U, 3) the controller model's tip at the command"),
            ("controller/sigma_min", "mm/A", "(U,) smallest kept singular value of E dx/du"),
            ("controller/rank", "", "(U,) rank of E dx/du kept"), ("controller/broyden_norm", "mm/A", "(U,) ‖D‖_F of the Broyden correction"),
            ) + _UPDATE_FLAGS + (
            ("controller/step_time_s", "s", "(U,) wall time of the update (model solve + Jacobian + step)"),
            ("controller/spectral_radius", "", "(U,) of the loop linearized at the update (NaN: not computed)"))
_LOOP_ATTR = {"t_s": "t_s", "target_mm": "target_mm", "true_tip_mm": "true_tip_mm", "currents_a": "currents_a",
              "currents_eff_a": "currents_eff_a", "base_mm": "base_mm", "plant_ok": "plant_ok", "slew_limited": "slew_limited",
              "frames/t_s": "frame_t_s", "frames/arrival_s": "frame_arrival_s", "frames/measured_mm": "measured_mm",
              "controller/t_s": "update_t_s", "controller/command_a": "command_a", "controller/feedforward_a": "feedforward_a",
              "controller/error_mm": "update_error_mm", "controller/model_tip_mm": "model_tip_mm",
              "controller/sigma_min": "sigma_min", "controller/rank": "rank", "controller/broyden_norm": "broyden_norm",
              "controller/model_ok": "model_ok", "controller/saturated": "saturated", "controller/step_time_s": "step_time_s",
              "controller/spectral_radius": "spectral_radius"}


def write_control(path, res, provenance: Provenance, attrs: dict | None = None) -> None:
    """Write a :class:`~mricath_cli.stages.control.ControlResult`: groups ``closed/`` and ``open/`` (N steps, F
    frames, U updates, K coils, m matched components), ``metrics/`` (names × runs), ``feedforward/`` knots."""
    from ..physics.control import tracking_error

    runs = [r for r in (res.closed, res.open) if r is not None]
    a = {"n_steps": int(res.closed.loop.t_s.size), "coil_names": json.dumps(list(res.coil_names)),
         "runs": json.dumps([r.kind for r in runs]), "plant": res.plant_label, "model": res.model_label,
         "static_target": bool(res.static_target), "improvement": float(res.improvement)}
    for r in runs:
        a[f"{r.kind}_status"], a[f"{r.kind}_reason"] = r.metrics.status, r.metrics.reason
    a.update(attrs or {})
    with ArtifactWriter(path, "control", provenance, a) as w:
        w.dataset("basis", res.basis, "", "(m, 3) the matched components E (rows: catheter-frame directions)")
        for r in runs:
            L = r.loop
            data = {k: getattr(L, v) for k, v in _LOOP_ATTR.items()}
            data["tracking_error_mm"] = tracking_error(L, res.basis)
            for name, unit, desc in _STEP + _FRAMES + (_UPDATES if r.kind == "closed" else ()):
                w.dataset(f"{r.kind}/{name}", data[name], unit, desc)
            if getattr(L, "measured_shape_mm", None) is not None:  # measurement.shape: the shapes the imaging saw
                w.dataset(f"{r.kind}/frames/measured_shape_mm", L.measured_shape_mm, "mm",
                          "(F, S, 3) the measured shape (reconstruction-like errors drawn from measurement.shape)")
                w.dataset(f"{r.kind}/frames/shape_s_mm", L.shape_s_mm, "mm", "(S,) arc lengths of the measured shape")
        w.dataset("metrics/names", np.array(METRIC_NAMES, dtype=object), "", "(Q,) metric names (units in the names)")
        w.dataset("metrics/runs", np.array([r.kind for r in runs], dtype=object), "", "(R,) closed, open")
        w.dataset("metrics/values", np.array([[getattr(r.metrics, n) for n in METRIC_NAMES] for r in runs], float), "",
                  "(R, Q) metric values (NaN: not defined for the run)")
        w.dataset("metrics/status", np.array([r.metrics.status for r in runs], dtype=object), "",
                  "(R,) settled | tracking | unstable | plant failed (docs/control.md)")
        w.dataset("feedforward/t_s", res.ff_knots_t_s, "s", "(P,) knot times of the feed-forward inverse")
        w.dataset("feedforward/currents_a", res.ff_knots_a, "A", "(P, K) the model's inverse at the knots")
        w.dataset("feedforward/reached", np.asarray(res.ff_reached, bool), "", "(P,) the inverse reached the knot")
        write_heating_if_any(w, getattr(res, "heating", None))  # thermal/: the closed loop's steps (issue 27)


def read_control(path) -> dict:
    """A control artifact, every dataset checked (a force-mode one: :func:`_read_force`'s layout, ``"mode": "force"``): ``{"attrs", "basis", "metrics": {run: {name: value}}, "status":
    {run: status}, "closed": {name: array}, "open": {…} (if written), "feedforward": {…}}``."""
    with open_artifact(path, "control") as art:
        if "N" not in art.dims:
            raise ArtifactError(art.path, "n_steps", "attribute missing")
        runs = art.json_attr("runs", list)
        if not runs or runs[0] != "closed" or not set(runs) <= {"closed", "open"}:
            raise ArtifactError(art.path, "runs", f"expected ['closed'] or ['closed', 'open'], found {runs}")
        if art.attrs.get("mode") == "force":
            return _read_force(art, runs)
        names = [str(x) for x in art.read("metrics/names")]
        if tuple(names) != METRIC_NAMES:
            raise ArtifactError(art.path, "metrics/names", f"expected {list(METRIC_NAMES)}")
        vals, st = art.read("metrics/values"), [str(x) for x in art.read("metrics/status")]
        if vals.shape != (len(runs), len(names)) or len(st) != len(runs):
            raise ArtifactError(art.path, "metrics/values", f"expected shape ({len(runs)}, {len(names)})")
        out = {"attrs": dict(art.attrs), "basis": art.read("basis"), "coil_names": art.json_attr("coil_names", list),
               "metrics": {r: dict(zip(names, map(float, v))) for r, v in zip(runs, vals)},
               "status": dict(zip(runs, st))}
        for r in runs:
            keys = [n for n, _, _ in _STEP + _FRAMES + (_UPDATES if r == "closed" else ())]
            out[r] = {k: art.read(f"{r}/{k}") for k in keys}
            for k in ("frames/measured_shape_mm", "frames/shape_s_mm"):
                v = art.read(f"{r}/{k}", optional=True)
                if v is not None:
                    out[r][k] = v
        out["feedforward"] = {k: art.read(f"feedforward/{k}") for k in ("t_s", "currents_a", "reached")}
        return out


# ---------------------------------------------------------------------------------------
# force mode (contact: in the config): attribute mode = "force"
# ---------------------------------------------------------------------------------------
_F_STEP = (("t_s", "s", "(N,) simulation clock"), ("target_force_n", "N", "(N,) target normal contact force"),
           ("target_point_mm", "mm", "(N, 3) target tip (centreline) point on the surface, catheter frame"),
           ("force_n", "N", "(N,) the true normal contact force (0: open)"),
           ("true_tip_mm", "mm", "(N, 3) the true tip (base motion included)"),
           ("active", "", "(N,) the true tip presses on the surface"),
           ("stable", "", "(N,) the true contact state passed the stability check (reduced Hessian > 0)"),
           ("min_eig_nmm_per_rad", "N·mm/rad", "(N,) smallest reduced-Hessian eigenvalue of the true state"),
           ("body_contact", "", "(N,) another part of the body penetrates the surface"),
           ("plant_ok", "", "(N,) the plant's contact solve converged"),
           ("currents_a", "A", "(N, K) currents applied over (t_n, t_{n+1}]"),
           ("currents_eff_a", "A", "(N, K) the currents the catheter followed at t_n (after its lag)"),
           ("base_mm", "mm", "(N, 3) base displacement"), ("slew_limited", "", "(N,) the slew limit held the currents back"),
           ) + _FRAME_TIMES + (("frames/measured_force_n", "N", "(F,) the measured normal force (noise included)"),) + _FRAME_TIP
_F_UPDATES = _UPDATE_HEAD + (
              ("controller/force_error_n", "N", "(U,) target − measured force used"),
              ("controller/tangent_error_mm", "mm", "(U,) tangent · (target − measured tip) used (NaN: not matched)"),
              ("controller/model_force_n", "N", "(U,) the controller model's force at the command"),
              ("controller/model_active", "", "(U,) the model's tip presses on its surface"),
              ("controller/sigma_min", "", "(U,) smallest kept singular value of the weighted Jacobian, mm/A"),
              ("controller/rank", "", "(U,) its rank kept")) + _UPDATE_FLAGS + (
              ("controller/step_time_s", "s", "(U,) wall time of the update"),)
_F_ATTR = {"frames/t_s": "frame_t_s", "frames/arrival_s": "frame_arrival_s", "frames/measured_force_n": "measured_force_n",
           "frames/measured_mm": "measured_mm", "min_eig_nmm_per_rad": "min_eig", "controller/t_s": "update_t_s",
           "controller/command_a": "command_a", "controller/feedforward_a": "feedforward_a",
           "controller/model_force_n": "model_force_n", "controller/model_active": "model_active",
           "controller/sigma_min": "sigma_min", "controller/rank": "rank", "controller/model_ok": "model_ok",
           "controller/saturated": "saturated", "controller/step_time_s": "step_time_s"}


def write_force_control(path, res, provenance: Provenance) -> None:
    """Write a :class:`~mricath_cli.stages.control.ForceControlResult` (``mode`` = force): groups ``closed/``, ``open/``,
    ``force_metrics/`` (names × runs), ``feedforward/`` (one knot per held target), ``tangent``."""
    from ..physics.control.force_metrics import FORCE_METRIC_NAMES

    runs = [r for r in (res.closed, res.open) if r is not None]
    a = {"mode": "force", "n_steps": int(res.closed.loop.t_s.size), "coil_names": json.dumps(list(res.coil_names)),
         "runs": json.dumps([r.kind for r in runs]), "plant": res.plant_label, "model": res.model_label,
         "improvement": float(res.improvement), "max_force_n": float(res.max_force_n), "match_tangent": bool(res.match_tangent)}
    for r in runs:
        a[f"{r.kind}_status"], a[f"{r.kind}_reason"] = r.metrics.status, r.metrics.reason
        a[f"{r.kind}_flags"] = json.dumps(r.metrics.flags)
    with ArtifactWriter(path, "control", provenance, a) as w:
        w.dataset("tangent", res.tangent, "", "(3,) the matched tangent of the surface (unit, catheter frame)")
        for r in runs:
            L = r.loop
            err = L.update_error
            data = {"controller/force_error_n": err[:, 0],
                    "controller/tangent_error_mm": err[:, 1] if err.shape[1] > 1 else np.full(err.shape[0], np.nan)}
            for name, unit, desc in _F_STEP + (_F_UPDATES if r.kind == "closed" else ()):
                v = data[name] if name in data else getattr(L, _F_ATTR.get(name, name))
                w.dataset(f"{r.kind}/{name}", v, unit, desc)
        w.dataset("force_metrics/names", np.array(FORCE_METRIC_NAMES, dtype=object), "", "(Q,) metric names (units in the names)")
        w.dataset("force_metrics/runs", np.array([r.kind for r in runs], dtype=object), "", "(R,) closed, open")
        w.dataset("force_metrics/values", np.array([[float(getattr(r.metrics, n)) for n in FORCE_METRIC_NAMES]
                                                    for r in runs], float), "", "(R, Q) metric values (NaN: not defined)")
        w.dataset("force_metrics/status", np.array([r.metrics.status for r in runs], dtype=object), "",
                  "(R,) settled | tracking | unstable | plant failed | unstable contact | lost contact | force limit")
        w.dataset("feedforward/t_s", res.ff_knots_t_s, "s", "(P,) start of each held target")
        w.dataset("feedforward/currents_a", res.ff_knots_a, "A", "(P, K) the model's contact inverse at each target")
        w.dataset("feedforward/reached", np.asarray(res.ff_reached, bool), "", "(P,) the inverse reached it (stable)")
        write_heating_if_any(w, getattr(res, "heating", None))


def _read_force(art, runs: list[str]) -> dict:
    from ..physics.control.force_metrics import FORCE_METRIC_NAMES

    names = [str(x) for x in art.read("force_metrics/names")]
    if tuple(names) != FORCE_METRIC_NAMES:
        raise ArtifactError(art.path, "force_metrics/names", f"expected {list(FORCE_METRIC_NAMES)}")
    vals, st = art.read("force_metrics/values"), [str(x) for x in art.read("force_metrics/status")]
    if vals.shape != (len(runs), len(names)) or len(st) != len(runs):
        raise ArtifactError(art.path, "force_metrics/values", f"expected shape ({len(runs)}, {len(names)})")
    out = {"mode": "force", "attrs": dict(art.attrs), "tangent": art.read("tangent"),
           "coil_names": art.json_attr("coil_names", list),
           "metrics": {r: dict(zip(names, map(float, v))) for r, v in zip(runs, vals)}, "status": dict(zip(runs, st))}
    for r in runs:
        out[r] = {k: art.read(f"{r}/{k}") for k, _, _ in _F_STEP + (_F_UPDATES if r == "closed" else ())}
    out["feedforward"] = {k: art.read(f"feedforward/{k}") for k in ("t_s", "currents_a", "reached")}
    return out
