"""The schema specs: what each dataset of each artifact kind must hold (:class:`Spec`, :data:`SCHEMAS`),
the checks they name, and the unit a dataset's name promises (:func:`unit_of`, :func:`spec_for`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..units import unit_of as _unit_of_name


# ---- the schema: what every dataset must hold ----------------------------------------------
@dataclass(frozen=True)
class Spec:
    """What one dataset must hold (the tables of ``docs/artifacts.md``).

    ``shape`` holds ints (exact sizes) and dimension names; a name is bound by the root
    attribute that fixes it (e.g. ``n_cases`` → ``T``) or by the first dataset read that
    carries it, and every later dataset must agree. ``"n+1"`` is one more than ``n``.
    ``dtype``: ``"f"`` real numbers, ``"i"`` integers, ``"b"`` booleans, ``"s"`` strings.
    ``finite``: True (every value), False (NaN allowed, ±inf never), or the name of a
    boolean dataset over the first axis whose true rows must be finite.
    ``gt``/``ge``/``le`` bound the finite values; ``check`` names an identity of
    :data:`_CHECKS` (unit quaternions, rotations, arc lengths from 0).
    """

    shape: tuple = ()
    dtype: str = "f"
    finite: bool | str = True
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    check: str | None = None


def _rows(arr: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    return arr if mask is None else arr[mask]


def _check_arc(a: np.ndarray, mask) -> str | None:
    if a.size < 2 or abs(a[0]) > 1e-9 * max(1.0, abs(a[-1])):
        return f"arc lengths must start at 0 mm (base mount) and hold at least 2 samples, found {a[:1].tolist()} … ({a.size} values)"
    bad = np.flatnonzero(np.diff(a) <= 0)
    if bad.size:
        return f"arc lengths must increase strictly from 0 to L; they do not at index {bad[0] + 1} ({a[bad[0]]:.6g} → {a[bad[0] + 1]:.6g} mm)"
    return None


def _check_unit(a: np.ndarray, mask, what: str) -> str | None:
    v = _rows(a, mask)
    v = v[np.isfinite(v).all(axis=-1)] if v.size else v
    n = np.linalg.norm(v, axis=-1) if v.size else np.ones(1)
    if np.any(np.abs(n - 1.0) > 1e-6):
        return f"expected {what} (norm 1), found norm {float(n.flat[np.argmax(np.abs(n - 1.0))]):.6g}"
    return None


def _check_rotation(a: np.ndarray, mask) -> str | None:
    R = _rows(a, mask).reshape(-1, 3, 3)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0)
    if err > 1e-6 or np.any(np.linalg.det(R) < 0):
        return "expected a rotation matrix (orthonormal, det +1)"
    return None


def _check_psd(a: np.ndarray, mask) -> str | None:
    C = _rows(a, mask).reshape(-1, 3, 3)
    if not C.size:
        return None
    if np.abs(C - np.swapaxes(C, -1, -2)).max() > 1e-9 * max(1.0, np.abs(C).max()):
        return "expected symmetric 3 × 3 covariances"
    if np.linalg.eigvalsh(C).min() < -1e-12 * max(1.0, np.abs(C).max()):
        return "expected positive semi-definite 3 × 3 covariances"
    return None


_CHECKS = {
    "arc": _check_arc,
    "psd": _check_psd,
    "unit_quat": lambda a, m: _check_unit(a, m, "unit quaternions"),
    "unit_vector": lambda a, m: _check_unit(a, m, "a unit vector"),
    "rotation": _check_rotation,
}

_S = Spec  # short alias for the tables below
_SHAPE_SET = {
    "s_mm": _S(("S",), check="arc"),
    "positions_mm": _S(("T", "S", 3), finite="valid"),
    "quaternions_wxyz": _S(("T", "S", 4), finite="valid", check="unit_quat"),
    "tip/position_mm": _S(("T", 3), finite="valid"),
    "tip/quaternion_wxyz": _S(("T", 4), finite="valid", check="unit_quat"),
    "currents_a": _S(("T", "K")),
    "valid": _S(("T",), "b"),
    "flag_reason": _S(("T",), "s"),
    "case_names": _S(("T",), "s"),
    "convergence/converged": _S(("T",), "b"),
    "convergence/iterations": _S(("T",), "i", ge=0),
    "convergence/residual": _S(("T",), finite=False, ge=0),
    "convergence/solve_time_s": _S(("T",), finite=False, ge=0),
    "convergence/stable": _S(("T",), "b"),
    "convergence/*": _S(("T",), finite=False),
    "joint_angles_rad": _S(("T", "n", 3), finite="valid"),
    "model/lengths_mm": _S(("n+1",), gt=0),
    "model/stiffness_nmm_per_rad": _S(("n", 3), gt=0),
    "reconstruct/frames": _S(("T",), "s"),
    "reconstruct/n_matches": _S(("T",), "i", ge=0),
    "reconstruct/*": _S(("T", ...), finite=False),
    "accuracy/*": _S(("T",), finite=False, ge=0),
    "contact/active": _S(("T",), "b"),
    "contact/normal_force_n": _S(("T",), finite="valid", ge=0),
    "contact/tangential_force_n": _S(("T", 3), finite="valid"),
    "contact/normal": _S(("T", 3), finite="valid", check="unit_vector"),
    "contact/point_mm": _S(("T", 3), finite="valid"),
    "contact/gap_mm": _S(("T",), finite="valid"),
    "contact/body_contact": _S(("T",), "b"),
    "contact/body_contact_s_mm": _S(("T",), finite=False, ge=0),
    "contact/body_penetration_mm": _S(("T",), finite="valid", ge=0),
    "contact/mode": _S(("T",), "s"),
    "uncertainty/position_cov_mm2": _S(("T", "S", 3, 3), finite="valid", check="psd"),
    # simulate with dynamics: (issue 25; docs/dynamics.md) — one case per kept time step
    "dynamics/time_s": _S(("T",), ge=0),
    "dynamics/theta_dot_rad_per_s": _S(("T", "n", 3)),
    "dynamics/kinetic_energy_nmm": _S(("T",), ge=0),
    "dynamics/potential_energy_nmm": _S(("T",)),
    "dynamics/base_position_mm": _S(("T", 3)),
    "dynamics/base_rotation": _S(("T", 3, 3), check="rotation"),
    "dynamics/newton_iterations": _S(("T",), "i", ge=0),
    "modes/*/natural_hz": _S(("M",), finite=False, ge=0),
    "modes/*/undamped_hz": _S(("M",), finite=False, gt=0),
    "modes/*/damping_ratio": _S(("M",), finite=False),
    "modes/*/kind": _S(("M",), "s"),
    "modes/*/frequency_error": _S(("M",), finite=False),
    "step_response/overshoot": _S((), ge=0),
    "step_response/peak_time_s": _S((), ge=0),
    "step_response/settling_time_s": _S((), finite=False, ge=0),
    "step_response/damped_frequency_hz": _S((), finite=False, gt=0),
    "step_response/axis": _S((3,), check="unit_vector"),
    "step_response/band": _S((), gt=0, le=1),
}
_RIG = {
    "camera/K": _S((3, 3)),
    "camera/dist": _S((5,)),
    "camera/image_size_px": _S((2,), "i", gt=0, le=100_000),
    "mirror/normal": _S((3,), check="unit_vector"),
    "mirror/d_mm": _S((), gt=0),
    "registration/R_cam_cath": _S((3, 3), check="rotation"),
    "registration/t_cam_cath_mm": _S((3,)),
    "calibration/images": _S(("B",), "s"),
    "calibration/ids_verified": _S(("B",), "b"),
    "calibration/R_cam_board": _S(("B", 3, 3), check="rotation"),
    "calibration/t_cam_board_mm": _S(("B", 3)),
    "calibration/rms_per_image_px": _S(("B", 2), finite=False, ge=0),
    "calibration/focal_estimated": _S((), "b"),
    "calibration/rejected_images": _S((...,), "s"),
    "calibration/key": _S((), "s"),
    "calibration/distortion_sigma": _S((2,), finite=False, ge=0),
    "calibration/rig_cov": _S(("Q", "Q")),
    "calibration/rig_cov_names": _S(("Q",), "s"),
    "calibration/rig_cov_x": _S(("Q",)),
    "mirror/outline_px": _S(("V", 2)),
    "mirror/corners_cam_mm": _S((4, 3)),
    "tank_wall/normal": _S((3,), check="unit_vector"),
    "tank_wall/distance_mm": _S((), gt=0),
    "tank_wall/thickness_mm": _S((), ge=0),
    "tank_wall/n_glass": _S((), ge=1, le=3),
    "tank_wall/n_water": _S((), ge=1, le=3),
    "calibration/*": _S((...,), finite=False),
}
_TRUTH = {**_SHAPE_SET, **{f"rig/{k}": v for k, v in _RIG.items()},
          "rig/mirror/corners_cam_mm": _S((4, 3)), "rig/*": _S((...,)),
          "frames/files": _S(("T",), "s"), "calib/files": _S(("B",), "s"),
          "frames/*": _S(("T", ...), finite=False), "calib/*": _S((...,)), "registration/*": _S((...,)),
          "scene/*": _S((...,)), "experiment/files": _S(("F",), "s"), "experiment/sha256": _S(("F",), "s")}
_PARAMS = {
    "params/lengths_mm": _S(("n+1",), gt=0),
    "params/stiffness_nmm_per_rad": _S(("n", 3), gt=0),
    "params/vector": _S(("D",), ge=0, le=1),
    "params/vector_names": _S(("D",), "s"),
    "objective/total": _S((), ge=0),
    "objective/group_names": _S(("G",), "s"),
    "objective/group_weights": _S(("G",), ge=0),
    "objective/per_group": _S(("G",), ge=0),
    "objective/point_names": _S(("P",), "s"),
    "objective/point_s_mm": _S(("P",), ge=0),
    "objective/alpha": _S(("P",), ge=0),
    "objective/beta": _S(("P",), ge=0),
    "objective/per_point": _S(("P",), ge=0),
    "objective/per_point_position": _S(("P",), ge=0),
    "objective/per_point_orientation": _S(("P",), ge=0),
    "objective/case_names": _S(("C",), "s"),
    "objective/case_groups": _S(("C",), "s"),
    "objective/per_case": _S(("C",), ge=0),
    "objective/position_error_mm": _S(("C", "P"), finite=False, ge=0),
    "objective/angle_error_rad": _S(("C", "P"), finite=False, ge=0),
    "objective/converged": _S(("C",), "b"),
    "history/best_cost": _S(("I",), ge=0),
    "history/mean_pbest_cost": _S(("I",), ge=0),
    "comparison/names": _S(("M",), "s"),
    "comparison/objective": _S(("M",), ge=0),
    "comparison/per_group": _S(("M", "G"), ge=0),
    "comparison/per_point": _S(("M", "P"), ge=0),
    "comparison/tip_error_mean_mm": _S(("M",), finite=False, ge=0),
    "comparison/tip_error_max_mm": _S(("M",), finite=False, ge=0),
    "comparison/n_converged": _S(("M",), "i", ge=0),
    "comparison/n_joints": _S(("M",), "i", ge=0),
    "uncertainty/names": _S(("U",), "s"),
    "uncertainty/estimate": _S(("U",)),
    "uncertainty/ci_low": _S(("U",), finite=False),
    "uncertainty/ci_high": _S(("U",), finite=False),
    "uncertainty/identifiable": _S(("U",), "b"),
    "uncertainty/correlation": _S(("U", "U"), finite=False, ge=-1, le=1),
    "uncertainty/condition_number": _S((), finite=False, ge=1),
    "uncertainty/sigma": _S((), ge=0),
    "uncertainty/series_twist_compliance": _S((3,), finite=False),
    "uncertainty/combinations": _S(("N",), "s"),
    "uncertainty/seed": _S(("S",), "i", ge=0),
    "uncertainty/seed_objective": _S(("S",), ge=0),
    "uncertainty/seed_estimate": _S(("S", "U")),
    "uncertainty/seed_inside": _S(("S", "U"), "b"),
    "uncertainty/seed_coverage": _S((), finite=False, ge=0, le=1),
    "uncertainty/surrogate_offset": _S(("U",), finite=False),
}
_REFERENCE = {
    "points/s_mm": _S(("P",), ge=0),
    "points/names": _S(("P",), "s"),
    "positions_mm": _S(("C", "P", 3), finite="cases/valid"),
    "quaternions_wxyz": _S(("C", "P", 4), finite="cases/valid", check="unit_quat"),
    "cases/names": _S(("C",), "s"),
    "cases/groups": _S(("C",), "s"),
    "cases/valid": _S(("C",), "b"),
    "cases/flag_reason": _S(("C",), "s"),
    "currents_a": _S(("C", "K")),
    "loads/s_mm": _S(("W",), ge=0),
    "loads/world": _S(("W",), "b"),
    "loads/force_n": _S(("C", "W", 3)),
    "loads/torque_nmm": _S(("C", "W", 3)),
}
_ACTUATE = {
    "target/position_mm": _S(("T", 3)),
    "target/plane_normal": _S((3,), check="unit_vector"),
    "currents_a": _S(("T", "K")),
    "achieved/position_mm": _S(("T", 3), finite=False),
    "residual_mm": _S(("T",), finite=False, ge=0),
    "distance_mm": _S(("T",), finite=False, ge=0),
    "converged": _S(("T",), "b"),
    "reached": _S(("T",), "b"),
    "unreachable": _S(("T",), "b"),
    "flag_reason": _S(("T",), "s"),
    "iterations": _S(("T",), "i", ge=0),
    "rank": _S(("T",), "i", ge=0),
    "solve_time_s": _S(("T",), finite=False, ge=0),
    "joint_angles_rad": _S(("T", "n", 3), finite=False),
    "evaluation/labels": _S(("M",), "s"),
    "evaluation/tip_position_mm": _S(("M", "T", 3), finite=False),
    "evaluation/tip_error_mm": _S(("M", "T"), finite=False, ge=0),
    "evaluation/converged": _S(("M", "T"), "b"),
    "evaluation/solve_time_s": _S(("M", "T"), finite=False, ge=0),
    "evaluation/first_call_s": _S(("M",), finite=False, ge=0),
    "approach/currents_a": _S(("A", "K")),
    "approach/tip_position_mm": _S(("A", 3), finite=False),
    "replay/tip_position_mm": _S(("T", 3), finite=False),
    "replay/error_mm": _S(("T",), finite=False, ge=0),
    "surrogate/currents_a": _S(("T", "K"), finite=False),
    "status": _S(("T",), "s"),
    "restarts": _S(("T",), "i", ge=0),
    "trail/currents_a": _S(("H", "K")),
    "trail/path_index": _S(("H",), "i", ge=-1),
    "branch/jump_currents_a": _S(("T",), finite=False, ge=0),
    "branch/jump_tip_mm": _S(("T",), finite=False, ge=0),
    "contact/stable": _S(("T",), "b"),
    "evaluation/flag_reason": _S(("M", "T"), "s"),
    "contact/target_force_n": _S(("T",), gt=0),
    "contact/force_n": _S(("T",), finite=False),
    "contact/replay_force_n": _S(("T",), finite=False),
    "evaluation/contact_force_n": _S(("M", "T"), finite=False),
}
_COMPARE = {
    "measured/s_mm": _S(("S",), check="arc"),
    "measured/positions_mm": _S(("T", "S", 3), finite="measured/valid"),
    "measured/currents_a": _S(("T", "K")),
    "measured/valid": _S(("T",), "b"),
    "models/*/positions_mm": _S(("T", "S", 3), finite=False),
    "models/*/converged": _S(("T",), "b"),
    "models/*": _S(("T",), finite=False),
    "summary/label": _S(("M",), "s"),
    "summary/models": _S(("M",), "s"),
    "series/models": _S(("M",), "s"),
    "series/time_index": _S(("T",), "i", ge=0),
    "series/measured_valid": _S(("T",), "i", ge=0, le=1),
    "series/*": _S(("M", "T"), finite=False),
    "summary/*_ci_low_mm": _S(("M",), finite=False, ge=0),
    "summary/*_ci_high_mm": _S(("M",), finite=False, ge=0),
    "summary/*": _S(("M",), finite=False),
    "differences/model_a": _S(("D",), "s"),
    "differences/model_b": _S(("D",), "s"),
    "differences/mean_tip_error_mm": _S(("D",), finite=False),
    "differences/ci_mm": _S(("D", 2), finite=False),
    "differences/p_value": _S(("D",), finite=False, ge=0, le=1),
    "differences/significant": _S(("D",), "b"),
    "differences/n_frames": _S(("D",), "i", ge=0),
}
_SWEEP = {
    "points/index": _S(("N",), "i", ge=0),
    "points/id": _S(("N",), "s"),
    "points/status": _S(("N",), "s"),
    "points/exit_code": _S(("N",), "i"),
    "points/reason": _S(("N",), "s"),
    "points/elapsed_s": _S(("N",), ge=0),
    "parameters/names": _S(("P",), "s"),
    "parameters/text": _S(("N", "P"), "s"),
    "parameters/values": _S(("N", "P"), finite=False),
    "outputs/names": _S(("Q",), "s"),
    "outputs/values": _S(("N", "Q"), finite=False),
    "sensitivity/first_order": _S(("Q", "P"), finite=False, ge=0, le=1),
    "sensitivity/linear": _S(("Q", "P"), finite=False, ge=0),
    "sensitivity/effect_per_sd": _S(("Q", "P"), finite=False),
}
_IDENTIFIED = {  # identify (issue 16): P parameters, F free, T frames, Q points, N combinations, R profiles, G grid
    "parameters/names": _S(("P",), "s"),
    "parameters/units": _S(("P",), "s"),
    "parameters/descriptions": _S(("P",), "s"),
    "parameters/free": _S(("P",), "b"),
    "parameters/identifiable": _S(("P",), "b"),
    "parameters/estimate": _S(("P",)),
    "parameters/initial": _S(("P",)),
    "parameters/lower": _S(("P",)),
    "parameters/upper": _S(("P",)),
    "parameters/scale": _S(("P",), gt=0),
    "parameters/std": _S(("P",), finite=False, ge=0),
    "parameters/ci_low": _S(("P",), finite=False),
    "parameters/ci_high": _S(("P",), finite=False),
    "parameters/truth": _S(("P",), finite=False),
    "free/names": _S(("F",), "s"),
    "free/covariance": _S(("F", "F"), finite=False),
    "free/correlation": _S(("F", "F"), finite=False, ge=-1, le=1),
    "free/singular_values": _S(("F",), ge=0),
    "free/singular_vectors": _S(("F", "F")),
    "fit/condition_number": _S((), finite=False, ge=1),
    "fit/sigma_mm": _S((), finite=False, ge=0),
    "fit/rss": _S((), ge=0),
    "fit/dof": _S((), "i"),
    "fit/n_residuals": _S((), "i", ge=0),
    "fit/initial_rms_mm": _S((), ge=0),
    "fit/final_rms_mm": _S((), ge=0),
    "fit/frames": _S(("T",), "i", ge=0),
    "fit/weights": _S(("T",), gt=0),
    "fit/frame_rms_mm": _S(("T",), ge=0),
    "fit/s_mm": _S(("Q",), ge=0),
    "combinations/kind": _S(("N",), "s"),
    "combinations/parameters": _S(("N",), "s"),
    "combinations/text": _S(("N",), "s"),
    "combinations/note": _S(("N",), "s"),
    "combinations/estimate": _S(("N",), finite=False),
    "combinations/std": _S(("N",), finite=False, ge=0),
    "profile/names": _S(("R",), "s"),
    "profile/values": _S(("R", "G")),
    "profile/rss": _S(("R", "G"), finite=False, ge=0),
    "profile/threshold": _S(("R",), ge=0),
    "profile/ci": _S(("R", 2), finite=False),
    "profile/linear_ci": _S(("R", 2), finite=False),
}
# issue 27: coil heating (thermal/, in shape sets and actuate artifacts too) and the workspace kind
_THERMAL = {
    "thermal/set_names": _S(("J",), "s"),
    "thermal/resistance_ohm": _S(("K",), gt=0),
    "thermal/power_w": _S(("T", "J"), ge=0),
    "thermal/steady_rise_k": _S(("T", "J"), finite=False, ge=0),
    "thermal/transient_rise_k": _S(("T", "J"), ge=0),
    "thermal/time_constant_s": _S(("J",), gt=0),
    "thermal/flagged": _S(("T",), "b"),
    "thermal/flag_reason": _S(("T",), "s"),
    "thermal/set_length_mm": _S(("J",), gt=0),
    "thermal/set_conductance_w_per_k": _S(("J",), gt=0),
    "thermal/set_heat_capacity_j_per_k": _S(("J",), gt=0),
    "thermal/turns": _S(("K",), "i", gt=0),
    "thermal/area_mm2": _S(("K",), gt=0),
    "thermal/turn_length_mm": _S(("K",), gt=0),
    "thermal/wire_length_mm": _S(("K",), gt=0),
    "thermal/wire_diameter_mm": _S(("K",), gt=0),
}
"""The heating datasets (``artifacts/thermal.write_heating``); T is the artifact's case or point axis."""

_WORKSPACE = {
    "currents_a": _S(("T", "K")),
    "tip_position_mm": _S(("T", 3), finite="reached"),
    "reached": _S(("T",), "b"),
    "snapped": _S(("T",), "b"),
    "joint_angles_rad": _S(("T", "n", 3)),
    "jacobian_mm_per_a": _S(("T", 3, "K"), finite="reached"),
    "rank": _S(("T",), "i", ge=-1),
    "singular_values_mm_per_a": _S(("T", "k"), finite="reached", ge=0),
    "manipulability": _S(("T",), finite="reached", ge=0, le=1),
    "sigma_r_mm_per_a": _S(("T",), finite="reached", ge=0),
    "singularity_distance_a": _S(("T",), finite=False, ge=0),
    "singular": _S(("T",), "b"),
    "boundary/slice_lo_mm": _S(("L",)),
    "boundary/slice_hi_mm": _S(("L",)),
    "boundary/slice_area_mm2": _S(("L",), ge=0),
    "boundary/slice_volume_mm3": _S(("L",), ge=0),
    "boundary/polygon_mm": _S(("V", 2)),
    "boundary/polygon_slice": _S(("V",), "i", ge=0),
    "boundary/footprint_mm": _S(("F", 2)),
    "summary/volume_mm3": _S((), ge=0),
    "summary/footprint_area_mm2": _S((), ge=0),
    "summary/extent_min_mm": _S((3,), finite=False),
    "summary/extent_max_mm": _S((3,), finite=False),
    "summary/mean_manipulability": _S((), finite=False, ge=0, le=1),
    "summary/fraction_singular": _S((), finite=False, ge=0, le=1),
    "summary/n_reached": _S((), "i", ge=0),
    "summary/volume_within_thermal_limits_mm3": _S((), ge=0),
    "summary/max_power_w": _S((), ge=0),
    "summary/max_steady_rise_k": _S((), finite=False, ge=0),
    **_THERMAL,
}


_SHAPE_SET.update(_THERMAL)
_ACTUATE.update(_THERMAL)
SCHEMAS: dict[str, dict[str, Spec]] = {"shape_set": _SHAPE_SET, "truth": _TRUTH, "rig": _RIG, "params": _PARAMS,
                                       "reference": _REFERENCE, "actuate": _ACTUATE, "compare": _COMPARE, "sweep": _SWEEP,
                                       "identified": _IDENTIFIED, "workspace": _WORKSPACE}
# root attributes that fix a dimension: integer counts, and JSON lists whose length counts
_DIM_ATTRS = {"shape_set": {"T": "n_cases"}, "truth": {"T": "n_cases"}, "reference": {"C": "n_cases", "P": "n_points"},
              "actuate": {"T": "n_points"}, "compare": {"M": "n_models"}, "sweep": {"N": "n_points"},
              "identified": {"P": "n_parameters", "F": "n_free"}, "workspace": {"T": "n_points"}}
_LIST_ATTRS = {"shape_set": {"K": "coil_names"}, "truth": {"K": "coil_names"}, "reference": {"K": "coil_names"},
               "actuate": {"K": "coil_names", "M": "eval_labels"}, "compare": {"M": "labels"},
               "workspace": {"K": "coil_names"}}
_CONTROL = {  # control (issue 26): N steps, F frames, U updates, K coils, m matched components, R runs, Q metrics, P knots
    "basis": _S(("m", 3)),
    "*/frames/t_s": _S(("F",), ge=0),  # before "*/t_s": the first matching pattern wins
    "*/frames/arrival_s": _S(("F",), ge=0),
    "*/frames/measured_mm": _S(("F", 3), finite=False),
    "*/frames/measured_shape_mm": _S(("F", "S", 3), finite=False),  # measurement.shape
    "*/frames/shape_s_mm": _S(("S",), ge=0),
    "*/t_s": _S(("N",), ge=0),
    "*/target_mm": _S(("N", 3)),
    "*/true_tip_mm": _S(("N", 3), finite=False),
    "*/currents_a": _S(("N", "K")),
    "*/currents_eff_a": _S(("N", "K")),
    "*/base_mm": _S(("N", 3)),
    "*/plant_ok": _S(("N",), "b"),
    "*/tracking_error_mm": _S(("N",), finite=False, ge=0),
    "*/slew_limited": _S(("N",), "b"),
    "closed/controller/t_s": _S(("U",), ge=0),
    "closed/controller/command_a": _S(("U", "K")),
    "closed/controller/feedforward_a": _S(("U", "K")),
    "closed/controller/error_mm": _S(("U", "m"), finite=False),
    "closed/controller/model_tip_mm": _S(("U", 3), finite=False),
    "closed/controller/sigma_min": _S(("U",), finite=False, ge=0),
    "closed/controller/rank": _S(("U",), "i", ge=0),
    "closed/controller/broyden_norm": _S(("U",), ge=0),
    "closed/controller/model_ok": _S(("U",), "b"),
    "closed/controller/saturated": _S(("U",), "b"),
    "closed/controller/step_time_s": _S(("U",), ge=0),
    "closed/controller/spectral_radius": _S(("U",), finite=False, ge=0),
    "metrics/names": _S(("Q",), "s"),
    "metrics/runs": _S(("R",), "s"),
    "metrics/values": _S(("R", "Q"), finite=False),
    "metrics/status": _S(("R",), "s"),
    "feedforward/t_s": _S(("P",), ge=0),
    "feedforward/currents_a": _S(("P", "K")),
    "feedforward/reached": _S(("P",), "b"),
    # force mode (contact: in the config; attribute mode = force)
    "tangent": _S((3,)),
    "*/target_force_n": _S(("N",), ge=0),
    "*/target_point_mm": _S(("N", 3)),
    "*/force_n": _S(("N",), finite=False, ge=0),
    "*/active": _S(("N",), "b"),
    "*/stable": _S(("N",), "b"),
    "*/body_contact": _S(("N",), "b"),
    "*/frames/measured_force_n": _S(("F",), finite=False),
    "force_metrics/names": _S(("Q",), "s"),
    "force_metrics/runs": _S(("R",), "s"),
    "force_metrics/values": _S(("R", "Q"), finite=False),
    "force_metrics/status": _S(("R",), "s"),
}
_CONTROL.update(_THERMAL)  # the closed loop's heating, T = its steps (issue 27)
SCHEMAS["control"] = _CONTROL
_DIM_ATTRS["control"] = {"N": "n_steps"}
_LIST_ATTRS["control"] = {"K": "coil_names"}
_ROOT_ATTRS = ("format", "kind", "schema_version", "mricath_version", "stage", "created_utc", "config_text",
               "config_path", "inputs_json")


# the unit a dataset's name promises (docs/conventions.md: units go in names), longest suffix first
def unit_of(name: str) -> str | None:
    """The unit the dataset name ends in (``positions_mm`` → ``mm``; :func:`mricath_cli.units.unit_of`), or None."""
    return _unit_of_name(name) or None


def spec_for(kind: str, name: str) -> Spec | None:
    """The :class:`Spec` of dataset ``name`` in an artifact of ``kind`` (exact name first, then patterns)."""
    import fnmatch

    table = SCHEMAS.get(kind, {})
    if name in table:
        return table[name]
    return next((s for pat, s in table.items() if "*" in pat and fnmatch.fnmatchcase(name, pat)), None)

