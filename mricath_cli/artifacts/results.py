"""The per-stage result artifacts, each with its writer and checked reader: calibrated parameters
(:class:`ParamsResult`), actuation (:class:`ActuateSet`), comparison, rig and truth (:class:`RigData`),
sweep and identified parameters.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..errors import ArtifactError

from .provenance import Provenance
from .specs import _IDENTIFIED, _ROOT_ATTRS
from .writer import ArtifactWriter
from .reader import Artifact, open_artifact
from .shape_set import ShapeSet, write_shape_set
from .thermal import write_heating_if_any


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
    uncertainty: dict = field(default_factory=dict)  # "uncertainty/…" → (data, unit, description) (issue 16)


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
        w.optional(p.uncertainty)


_ROOT_KNOWN = {"model", "n_joints", "objective", *_ROOT_ATTRS}


def read_prb_params(art: Artifact, prefix: str = "params/") -> tuple[np.ndarray, np.ndarray]:
    """Checked PRB parameters (link lengths > 0, stiffnesses > 0, shapes (n+1,) and (n, 3))."""
    lengths = art.read(f"{prefix}lengths_mm")
    k = art.read(f"{prefix}stiffness_nmm_per_rad")
    if lengths.size < 2:
        raise ArtifactError(art.path, f"{prefix}lengths_mm", f"expected at least 2 link lengths (n ≥ 1 joints), found {lengths.size}")
    return lengths, k


def read_params(path) -> ParamsResult:
    """A params artifact, every dataset checked (:data:`SCHEMAS`)."""
    with open_artifact(path, "params") as art:
        g = art.read
        lengths, k = read_prb_params(art)
        meta = {key: v for key, v in art.attrs.items() if key not in _ROOT_KNOWN}
        L = list
        return ParamsResult(
            model_name=str(art.attr("model", "prb")), lengths_mm=lengths, stiffness_nmm_per_rad=k,
            vector=g("params/vector"), vector_names=L(g("params/vector_names")),
            objective=float(g("objective/total")), group_names=L(g("objective/group_names")),
            group_weights=g("objective/group_weights"), per_group=g("objective/per_group"),
            point_names=L(g("objective/point_names")), point_s_mm=g("objective/point_s_mm"), alpha=g("objective/alpha"),
            beta=g("objective/beta"), per_point=g("objective/per_point"),
            per_point_position=g("objective/per_point_position"), per_point_orientation=g("objective/per_point_orientation"),
            case_names=L(g("objective/case_names")), case_groups=L(g("objective/case_groups")),
            per_case=g("objective/per_case"), position_error_mm=g("objective/position_error_mm"),
            angle_error_rad=g("objective/angle_error_rad"), converged=g("objective/converged"),
            history_best_cost=g("history/best_cost"), history_mean_pbest_cost=g("history/mean_pbest_cost"),
            comparison_names=L(g("comparison/names")), comparison_objective=g("comparison/objective"),
            comparison_per_group=g("comparison/per_group"), comparison_per_point=g("comparison/per_point"),
            comparison_tip_error_mean_mm=g("comparison/tip_error_mean_mm"),
            comparison_tip_error_max_mm=g("comparison/tip_error_max_mm"),
            comparison_n_converged=g("comparison/n_converged"), comparison_n_joints=g("comparison/n_joints"), meta=meta,
            uncertainty={f"uncertainty/{k}": (g(f"uncertainty/{k}"), "", "") for k in (art.h5["uncertainty"] if art.has("uncertainty") else ())},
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
    status: list[str] | None = None  # (T,) reached | not reached | outside the reachable set (docs/actuate.md)
    restarts: np.ndarray | None = None  # (T,) restarts of points the local solve did not reach
    trail_currents_a: np.ndarray | None = None  # (H, n_coils) every accepted currents vector from zero, in solve order
    trail_point: np.ndarray | None = None  # (H,) path index of the row holding that point's currents, −1 otherwise
    eval_flag_reason: list[list[str]] | None = None  # (M, T) why an evaluated model's case failed ("" if solved)
    target_force_n: np.ndarray | None = None  # (T,) contact_force target: normal force
    contact_force_n: np.ndarray | None = None  # (T,) achieved normal force of the inverted model
    replay_force_n: np.ndarray | None = None  # (T,) normal force of the inverted model re-simulated under the currents
    eval_contact_force_n: np.ndarray | None = None  # (M, T) normal force of each evaluated model under the currents
    branch_jump_a: np.ndarray | None = None  # (T,) max |Δu| from the previous point to a point on another branch (NaN: continuous)
    branch_jump_mm: np.ndarray | None = None  # (T,) its tip jump from the previous point (NaN: continuous)
    contact_stable: np.ndarray | None = None  # (T,) contact_force: the state passed the model's stability check
    first_call_s: float = float("nan")  # the inverted model's first forward solve, timed apart (kernel load or compile)
    eval_first_call_s: np.ndarray | None = None  # (M,) each evaluated model's first call (one case), timed apart
    heating: object = None  # models.thermal.Heating of the path points (issue 27), written under thermal/

    @property
    def n_points(self) -> int:
        return self.target_mm.shape[0]


def write_actuate(path, a: ActuateSet, provenance: Provenance) -> None:
    T = a.n_points
    attrs = {"model": a.model, "n_points": T, "n_reached": int(np.sum(a.reached)), "coil_names": json.dumps(list(a.coil_names)),
             "match": a.match, "path_kind": a.path_kind, "reach_tol_mm": float(a.reach_tol_mm),
             "max_current_a": float(a.max_current_a), "eval_labels": json.dumps(list(a.eval_labels)),
             "surrogate": a.surrogate, "first_call_s": float(a.first_call_s)}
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
            "evaluation/first_call_s": (a.eval_first_call_s, "s", "(M,) each evaluated model's first call (one case alone: "
                                        "kernel load or compile, thread start), not among the per-case times"),
            "approach/currents_a": (a.approach_currents_a, "A", "(A, n_coils) currents from zero to the first point, applied in order before the path"),
            "approach/tip_position_mm": (a.approach_tip_mm, "mm", "(A, 3) tip of the inverted model along the approach"),
            "replay/tip_position_mm": (a.replay_tip_mm, "mm", "(T, 3) inverted model re-simulated from zero currents along approach + path"),
            "surrogate/currents_a": (a.surrogate_currents_a, "A", "(T, n_coils) currents of the surrogate PRB inverse (the predictor)"),
            "trail/currents_a": (a.trail_currents_a, "A", "(H, n_coils) every accepted currents vector from zero, in solve order "
                                 "(replayed in order with warm starts it reproduces the achieved equilibria)"),
            "trail/path_index": (a.trail_point, "", "(H,) path index of the row that is that point's currents, −1 otherwise"),
            "replay/error_mm": (a.replay_error_mm, "mm", "(T,) distance replay − achieved (non-zero: the sequence reaches another equilibrium branch)"),
            "contact/target_force_n": (a.target_force_n, "N", "(T,) target normal force of the tip on the surface"),
            "contact/force_n": (a.contact_force_n, "N", "(T,) normal force achieved by the inverted model"),
            "contact/replay_force_n": (a.replay_force_n, "N", "(T,) normal force of the inverted model re-simulated (simulate) under the currents"),
            "evaluation/contact_force_n": (a.eval_contact_force_n, "N", "(M, T) normal force of each evaluated model under the currents (0: no contact)"),
            "branch/jump_currents_a": (a.branch_jump_a, "A", "(T,) max |Δu| from the previous point to a point reached on another equilibrium branch (NaN: continuous)"),
            "branch/jump_tip_mm": (a.branch_jump_mm, "mm", "(T,) tip jump from the previous point to a point on another branch (NaN: continuous)"),
            "contact/stable": (None if a.contact_stable is None else np.asarray(a.contact_stable, bool), "",
                               "(T,) contact_force: the state passed the stability check (PRB reduced Hessian > 0; rod parity)"),
        }
        w.optional(opt)
        if a.eval_labels:
            w.dataset("evaluation/labels", np.array(list(a.eval_labels), dtype=object), "", "(M,) evaluated model labels")
        if a.eval_flag_reason is not None:
            w.dataset("evaluation/flag_reason", np.array(a.eval_flag_reason, dtype=object).reshape(len(a.eval_labels), T), "",
                      "(M, T) why an evaluated model's case failed ('' if solved)")
        if a.status is not None:
            w.dataset("status", np.array(list(a.status), dtype=object), "",
                      "(T,) reached | not reached (best distance after the starts) | outside the reachable set (certified)")
        if a.restarts is not None:
            w.dataset("restarts", np.asarray(a.restarts, int), "", "(T,) restarts tried for a point the local solve did not reach")
        write_heating_if_any(w, a.heating)


def read_actuate(path) -> ActuateSet:
    """An actuate artifact, every dataset checked (:data:`SCHEMAS`)."""
    with open_artifact(path, "actuate") as art:
        if "T" not in art.dims:
            raise ArtifactError(art.path, "n_points", "attribute missing")
        r = art.read
        g = lambda n: art.read(n, optional=True)  # noqa: E731
        labels = g("evaluation/labels")
        return ActuateSet(
            target_mm=r("target/position_mm"), currents_a=r("currents_a"), coil_names=art.json_attr("coil_names", list),
            tip_mm=r("achieved/position_mm"), residual_mm=r("residual_mm"), distance_mm=r("distance_mm"),
            converged=r("converged"), reached=r("reached"), flag_reason=[str(x) for x in r("flag_reason")],
            iterations=r("iterations"), model=str(art.attr("model", "")), match=str(art.attr("match", "position")),
            plane_normal=g("target/plane_normal"), reach_tol_mm=art.float_attr("reach_tol_mm"),
            max_current_a=art.float_attr("max_current_a"), path_kind=str(art.attr("path_kind", "")),
            rank=g("rank"), solve_time_s=g("solve_time_s"), joint_angles_rad=g("joint_angles_rad"),
            eval_labels=[] if labels is None else [str(x) for x in labels],
            eval_tip_mm=g("evaluation/tip_position_mm"),
            eval_error_mm=g("evaluation/tip_error_mm") if labels is None else r("evaluation/tip_error_mm"),  # labels need it
            eval_converged=g("evaluation/converged"), eval_solve_time_s=g("evaluation/solve_time_s"),
            approach_currents_a=g("approach/currents_a"), approach_tip_mm=g("approach/tip_position_mm"),
            replay_tip_mm=g("replay/tip_position_mm"), replay_error_mm=g("replay/error_mm"),
            surrogate=str(art.attr("surrogate", "")), surrogate_currents_a=g("surrogate/currents_a"),
            status=None if g("status") is None else [str(x) for x in g("status")], restarts=g("restarts"),
            trail_currents_a=g("trail/currents_a"), trail_point=g("trail/path_index"),
            eval_flag_reason=None if g("evaluation/flag_reason") is None else [[str(x) for x in r] for r in g("evaluation/flag_reason")],
            target_force_n=g("contact/target_force_n"), contact_force_n=g("contact/force_n"),
            replay_force_n=g("contact/replay_force_n"), eval_contact_force_n=g("evaluation/contact_force_n"),
            branch_jump_a=g("branch/jump_currents_a"), branch_jump_mm=g("branch/jump_tip_mm"),
            contact_stable=g("contact/stable"),
            first_call_s=float(art.attr("first_call_s", float("nan"))), eval_first_call_s=g("evaluation/first_call_s"),
        )


# --- compare (issue 5): kind "compare" -----------------------------------------------------
def write_compare(path, res, provenance: Provenance, figures: dict[str, str] | None = None) -> None:
    """Write a :class:`~mricath_cli.stages.compare.CompareResult`.

    Layout: ``measured/`` (s_mm, positions_mm, currents_a, valid), one group
    ``models/<k>/`` per model (attrs label, color; positions_mm, tip_error_mm,
    shape_rms_mm, tip_angle_deg, converged, solve_time_s), ``summary/`` (one entry
    per model: label, mean/max tip error, mean shape RMS, mean tip angle, solve time) and
    ``series/`` (the per-time-index metrics as (models, time_index) tables). ``summary/``
    and ``series/`` carry netCDF-4 style coordinates (``models``: the labels,
    ``time_index``), so ``xarray.open_dataset(path, group="summary", engine="h5netcdf")``
    reads them without mricath.
    """
    rows = res.summary_rows()
    attrs = {"n_models": len(res.models), "labels": json.dumps([m.label for m in res.models]),
             "figures": json.dumps(figures or {}), "margin_mm": float(getattr(res, "margin_mm", 0.0)),
             "tip_uncertainty_mm": float(getattr(res, "tip_uncertainty_mm", float("nan")))}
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
            w.dataset(f"{g}/case_time_s", mc.case_times_s(), "s", "(T,) steady-state time per case: the solve plus its "
                      "share of the shape sampling and the Python around it (summary: the median of cases 1..T−1)")
            if mc.contact_force_n is not None:
                w.dataset(f"{g}/contact_force_n", mc.contact_force_n, "N", "(T,) tip normal force against the contact surface")
                w.dataset(f"{g}/contact_force_error_n", mc.contact_force_error_n, "N",
                          "(T,) |force − measured set's contact/normal_force_n| (NaN: no reference force)")
        labels = np.array([r["model"] for r in rows], dtype=object)
        w.dataset("summary/label", labels, "", "model labels")
        keys = [("mean_tip_error_mm", "mm"), ("max_tip_error_mm", "mm"), ("mean_shape_rms_mm", "mm"),
                ("mean_tip_angle_deg", "deg"), ("solve_time_per_case_s", "s"), ("paper_solve_time_s", "s")]
        keys += [("first_call_s", "s")] if rows and "first_call_s" in rows[0] else []
        keys += [(k, "N") for k in ("mean_contact_force_error_n", "max_contact_force_error_n") if rows and k in rows[0]]
        for key, unit in keys:
            w.dataset(f"summary/{key}", np.array([r[key] for r in rows], float), unit, key.replace("_", " "))
        ci_keys = []
        for key, ci in getattr(res, "intervals", {}).items():
            for j, bound in enumerate(("low", "high")):
                name = f"summary/{key.replace('_mm', f'_ci_{bound}_mm')}"
                w.dataset(name, ci[:, j], "mm", f"(M,) {bound} end of the {100 * res.level:.0f} % bootstrap interval over frames "
                          f"of the {key.replace('_', ' ')}")
                ci_keys.append(name)
        w.dimension("summary/models", labels, "", "(M,) model labels: the coordinate of the summary table",
                    ("summary/label", *(f"summary/{k}" for k, _ in keys), *ci_keys))
        pairs = getattr(res, "pairs", [])
        if pairs:
            s = lambda xs: np.array(list(xs), dtype=object)  # noqa: E731
            w.dataset("differences/model_a", s(p.a for p in pairs), "", "(D,) first model of each pair")
            w.dataset("differences/model_b", s(p.b for p in pairs), "", "(D,) second model of each pair")
            w.dataset("differences/mean_tip_error_mm", np.array([p.mean_diff for p in pairs]), "mm",
                      "(D,) mean over common frames of tip error a − b")
            w.dataset("differences/ci_mm", np.array([p.ci for p in pairs], float).reshape(len(pairs), 2), "mm",
                      "(D, 2) bootstrap interval of that mean difference")
            w.dataset("differences/p_value", np.array([p.p_value for p in pairs]), "", "(D,) two-sided sign-flip permutation p-value")
            w.dataset("differences/significant", np.array([p.significant for p in pairs], bool), "",
                      "(D,) p < 0.05 and the interval beyond ±margin_mm (attribute)")
            w.dataset("differences/n_frames", np.array([p.n_frames for p in pairs], int), "", "(D,) common frames")
        # series/: the per-time-index metrics as (models, time_index) tables, netCDF-4 readable
        series = [("tip_error_mm", "mm", "tip position error (paper Fig. 4)", lambda mc: mc.tip_error_mm),
                  ("shape_rms_mm", "mm", "RMS over arc length of the position error", lambda mc: mc.shape_rms_mm),
                  ("tip_angle_deg", "deg", "angle between tip tangents", lambda mc: mc.tip_angle_deg),
                  ("converged", "", "1: the model's solve converged", lambda mc: mc.shapes.valid_mask().astype(np.int8)),
                  ("solve_time_s", "s", "solve time per case", lambda mc: mc.shapes.solve_time_s
                   if mc.shapes.solve_time_s is not None else np.full(m.n_cases, np.nan))]
        for key, unit, desc, get in series:
            w.dataset(f"series/{key}", np.stack([get(mc) for mc in res.models]), unit, f"(M, T) {desc}")
        w.dataset("series/measured_valid", res.valid.astype(np.int8), "", "(T,) 1: the measured frame is usable")
        w.dimension("series/models", labels, "", "(M,) model labels", tuple(f"series/{k}" for k, *_ in series))
        w.dimension("series/time_index", np.arange(m.n_cases), "", "(T,) time index", ("series/measured_valid",))
        for key, *_ in series:
            w.h5[f"series/{key}"].dims[1].attach_scale(w.h5["series/time_index"])


def read_compare_summary(path) -> list[dict]:
    """The summary table of a compare artifact (one dict per model)."""
    with open_artifact(path, "compare") as art:
        labels = list(art.read("summary/label"))
        keys = ["mean_tip_error_mm", "max_tip_error_mm", "mean_shape_rms_mm", "mean_tip_angle_deg",
                "solve_time_per_case_s", "paper_solve_time_s"]
        keys += [k for k in ("mean_contact_force_error_n", "max_contact_force_error_n", "first_call_s")
                 if art.read(f"summary/{k}", optional=True) is not None]
        cols = {k: art.read(f"summary/{k}") for k in keys}
        cis = {f"{k}_ci_mm": (art.read(f"summary/{k}_ci_low_mm", optional=True), art.read(f"summary/{k}_ci_high_mm", optional=True))
               for k in ("mean_tip_error", "max_tip_error", "mean_shape_rms")}
        figs = art.json_attr("figures", dict, {})
    rows = [{"model": lab, **{k: float(cols[k][i]) for k in keys},
             **{k: [float(lo[i]), float(hi[i])] for k, (lo, hi) in cis.items() if lo is not None and hi is not None}}
            for i, lab in enumerate(labels)]
    for r in rows:
        r["figures"] = figs
    return rows


def read_compare_differences(path) -> list[dict]:
    """The paired model differences of a compare artifact (empty when it has none)."""
    with open_artifact(path, "compare") as art:
        if not art.has("differences/model_a"):
            return []
        names = ["model_a", "model_b", "mean_tip_error_mm", "ci_mm", "p_value", "significant", "n_frames"]
        d = {n: art.read(f"differences/{n}") for n in names}
        margin = float(art.attr("margin_mm", 0.0))
        margin = margin if np.isfinite(margin) and margin >= 0 else 0.0
    return [{**{n: (d[n][i].tolist() if n == "ci_mm" else d[n][i].item() if hasattr(d[n][i], "item") else d[n][i])
                for n in names}, "margin_mm": margin} for i in range(len(d["model_a"]))]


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
    tank_wall: dict | None = None  # flat tank wall the views refract through: normal, distance_mm, thickness_mm, n_glass, n_water


_WALL_DESC = {"normal": "(3,) unit normal w of the tank wall's outer face wᵀX = distance_mm (camera frame, into the tank)",
              "distance_mm": "camera centre to the wall's outer face along w", "thickness_mm": "wall thickness",
              "n_glass": "refractive index of the wall", "n_water": "refractive index of the tank's liquid"}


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
    for k, v in (rig.tank_wall or {}).items():
        d[f"{prefix}tank_wall/{k}"] = (np.asarray(v, float), "mm" if k.endswith("_mm") else "", _WALL_DESC[k])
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
    r = lambda n: art.read(prefix + n)  # noqa: E731
    opt = lambda n: art.read(prefix + n, optional=True)  # noqa: E731
    K = r("camera/K")
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1 and K[1, 0] == K[2, 0] == K[2, 1] == 0):
        raise ArtifactError(art.path, f"{prefix}camera/K", "expected camera intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    size = r("camera/image_size_px")
    return RigData(K=K, dist=r("camera/dist"), width=int(size[0]), height=int(size[1]),
                   mirror_normal=r("mirror/normal"), mirror_d_mm=float(r("mirror/d_mm")),
                   R_cam_cath=r("registration/R_cam_cath"), t_cam_cath_mm=r("registration/t_cam_cath_mm"),
                   source=str(art.attr("source", "calibrated")),
                   mirror_outline_px=opt("mirror/outline_px"), mirror_corners_cam_mm=opt("mirror/corners_cam_mm"),
                   tank_wall=({k: r(f"tank_wall/{k}") for k in _WALL_DESC} if opt("tank_wall/normal") is not None else None))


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


# --- sweep (issue 14): kind "sweep" ----------------------------------------------------------
def write_sweep(path, res, provenance: Provenance, attrs: dict | None = None) -> None:
    """Write a :class:`~mricath_cli.sweep.SweepResult`: N points, P parameters, Q outputs."""
    d = res.design
    a = {"n_points": d.n_points, "design": d.kind, "n_failed": res.n_failed, "n_flagged": res.n_flagged}
    a.update(attrs or {})
    s = lambda xs: np.array(list(xs), dtype=object)  # noqa: E731
    with ArtifactWriter(path, "sweep", provenance, a) as w:
        R = res.results
        w.dataset("points/index", np.array([r.index for r in R], int), "", "(N,) point number")
        w.dataset("points/id", s(r.id for r in R), "", "(N,) point folder name (points/<id>): hash of stage, base config and overrides")
        w.dataset("points/status", s(r.status for r in R), "", "(N,) ok | flagged | failed")
        w.dataset("points/exit_code", np.array([r.exit_code for r in R], int), "", "(N,) the stage's exit code")
        w.dataset("points/reason", s(r.reason for r in R), "", "(N,) one-line reason of a failed or flagged point")
        w.dataset("points/elapsed_s", np.array([r.elapsed_s for r in R], float), "s", "(N,) wall time of the point")
        w.dataset("parameters/names", s(d.names), "", "(P,) parameter paths")
        w.dataset("parameters/text", np.array(d.text, dtype=object).reshape(d.n_points, len(d.names)), "", "(N, P) values as set")
        w.dataset("parameters/values", d.values, "", "(N, P) values as numbers (NaN: not numeric)")
        w.dataset("outputs/names", s(res.output_names), "", "(Q,) collected outputs")
        w.dataset("outputs/values", res.outputs, "", "(N, Q) collected outputs (NaN: the point failed)")
        if res.sensitivity is not None:
            w.dataset("sensitivity/first_order", np.nan_to_num(res.sensitivity, nan=0.0), "", "(Q, P) first-order sensitivity indices")
        if getattr(res, "linear", None) is not None:
            w.dataset("sensitivity/linear", res.linear, "", "(Q, P) squared standardized regression coefficients (NaN: no fit)")
            w.dataset("sensitivity/effect_per_sd", res.per_sd, "", "(Q, P) linear fit's change of the output per σ of the parameter")


def read_sweep(path) -> dict:
    """A sweep artifact's tables (checked), as a dict of arrays."""
    with open_artifact(path, "sweep") as art:
        if "N" not in art.dims:
            raise ArtifactError(art.path, "n_points", "attribute missing")
        names = ["points/index", "points/id", "points/status", "points/exit_code", "points/reason", "parameters/names",
                 "parameters/text", "parameters/values", "outputs/names", "outputs/values"]
        out = {n: art.read(n) for n in names}
        out["sensitivity/first_order"] = art.read("sensitivity/first_order", optional=True)
        return out


def _nan_inf(a) -> np.ndarray:
    """±inf (an unbounded interval, a non-identifiable σ) stored as NaN (datasets hold no infinities)."""
    a = np.array(a, float)
    a[~np.isfinite(a)] = np.nan
    return a


def write_identified(path, res, provenance: Provenance, attrs: dict | None = None) -> None:
    """Write a :class:`~mricath_cli.stages.identify.IdentifyResult` (kind ``identified``; docs/artifacts.md)."""
    P = res.params
    u = res.unc
    free = np.array([p.free for p in P], bool)
    sc = np.array([p.scale for p in P])[free]
    a = {"n_parameters": len(P), "n_free": int(free.sum()), "status": res.status, "message": res.message,
         "converged": bool(res.converged), "failed": bool(res.failed), "n_solves": res.n_solves,
         "n_evaluations": res.n_evaluations, "level": float(res.level), "covariance": u.method}
    if np.isfinite(u.sigma_common):
        a["sigma_common_mm"] = float(u.sigma_common)
    a.update(attrs or {})
    s = lambda xs: np.array(list(xs), dtype=object)  # noqa: E731
    with ArtifactWriter(path, "identified", provenance, a) as w:
        w.dataset("parameters/names", s(p.name for p in P), "", "(P,) parameter names (unit suffix; docs/identify.md)")
        w.dataset("parameters/units", s(p.unit for p in P), "", "(P,) unit of each parameter")
        w.dataset("parameters/descriptions", s(p.description for p in P), "", "(P,) what each parameter sets")
        w.dataset("parameters/free", free, "", "(P,) fitted (true) or held fixed")
        w.dataset("parameters/identifiable", np.asarray(res.identifiable, bool), "", "(P,) false: flat or strongly correlated")
        w.dataset("parameters/estimate", res.estimate, "", "(P,) estimate (fixed: the held value), each in its unit")
        w.dataset("parameters/initial", np.array([p.initial for p in P]), "", "(P,) start of the fit")
        w.dataset("parameters/lower", np.array([p.lower for p in P]), "", "(P,) lower bound")
        w.dataset("parameters/upper", np.array([p.upper for p in P]), "", "(P,) upper bound")
        w.dataset("parameters/scale", np.array([p.scale for p in P]), "", "(P,) scale of the fit's unknowns x = (θ − θ0)/scale")
        w.dataset("parameters/std", _nan_inf(res.std), "", "(P,) linearized standard error (NaN: fixed or non-identifiable)")
        w.dataset("parameters/ci_low", _nan_inf(res.ci[:, 0]), "", "(P,) lower end of the interval (NaN: unbounded)")
        w.dataset("parameters/ci_high", _nan_inf(res.ci[:, 1]), "", "(P,) upper end of the interval (NaN: unbounded)")
        if res.truth is not None:
            w.dataset("parameters/truth", res.truth, "", "(P,) true value (from the synth config's truth model)")
        cov = _nan_inf(u.covariance * np.outer(sc, sc))
        w.dataset("free/names", s(res.free_names), "", "(F,) the free parameters")
        w.dataset("free/covariance", cov, "", "(F, F) Gauss–Newton covariance σ̂² (JᵀJ)⁻¹, parameters' units (NaN: non-identifiable)")
        w.dataset("free/correlation", np.clip(_nan_inf(u.correlation), -1.0, 1.0), "", "(F, F) correlation matrix")
        w.dataset("free/singular_values", u.singular_values, "", "(F,) singular values of the scaled, weighted Jacobian")
        w.dataset("free/singular_vectors", u.singular_vectors, "", "(F, F) right singular vectors (rows), scaled parameters")
        w.dataset("fit/condition_number", _nan_inf(u.condition_number), "", "S_max / S_min of the scaled Jacobian (NaN: singular)")
        w.dataset("fit/sigma_mm", _nan_inf(u.sigma), "mm", "residual-based σ̂ = sqrt(RSS / (N − p)) of a weighted coordinate")
        w.dataset("fit/rss", res.rss, "mm²", "weighted residual sum of squares at the estimate")
        w.dataset("fit/dof", int(u.dof), "", "degrees of freedom N − p")
        w.dataset("fit/n_residuals", int(res.n_residuals), "", "residuals N (frames × points × 3)")
        w.dataset("fit/initial_rms_mm", res.initial_rms_mm, "mm", "RMS point distance at the start of the fit")
        w.dataset("fit/final_rms_mm", res.final_rms_mm, "mm", "RMS point distance at the estimate")
        w.dataset("fit/frames", np.asarray(res.frames, int), "", "(T,) time indices fitted")
        w.dataset("fit/weights", res.weights, "", "(T,) frame weights w_t = median(ρ)/ρ_t")
        w.dataset("fit/frame_rms_mm", res.frame_rms_mm, "mm", "(T,) RMS point distance per frame at the estimate")
        w.dataset("fit/s_mm", res.s_mm, "mm", "(Q,) arc lengths fitted")
        C = res.unc.combinations
        if C:
            w.dataset("combinations/kind", s(c.kind for c in C), "", "(N,) flat | correlated")
            w.dataset("combinations/parameters", s(", ".join(c.parameters) for c in C), "", "(N,) the parameters involved")
            w.dataset("combinations/text", s(c.text for c in C), "", "(N,) the identifiable combination Σ c_j θ_j / scale_j")
            w.dataset("combinations/note", s(c.note for c in C), "", "(N,) what is not identifiable, in words")
            w.dataset("combinations/estimate", _nan_inf([c.estimate for c in C]), "", "(N,) value of the combination")
            w.dataset("combinations/std", _nan_inf([c.std for c in C]), "", "(N,) its standard error (NaN: none)")
        if res.profiles:
            pr = res.profiles
            w.dataset("profile/names", s(p.name for p in pr), "", "(R,) profiled parameters")
            w.dataset("profile/values", np.array([p.values for p in pr]), "", "(R, G) grid of the profiled parameter")
            w.dataset("profile/rss", _nan_inf([p.rss for p in pr]), "", "(R, G) RSS with the others refitted (mm²)")
            w.dataset("profile/threshold", np.array([p.threshold for p in pr]), "", "(R,) RSS_min (1 + t²/dof)")
            w.dataset("profile/ci", _nan_inf([p.ci for p in pr]), "", "(R, 2) profile-likelihood interval (NaN: open)")
            w.dataset("profile/linear_ci", _nan_inf([p.linear_ci for p in pr]), "", "(R, 2) the linearized interval")


def read_identified(path) -> dict:
    """An identified artifact's datasets (checked), as a dict of arrays (optional ones None when absent)."""
    with open_artifact(path, "identified") as art:
        for d, name in (("P", "n_parameters"), ("F", "n_free")):
            if d not in art.dims:
                raise ArtifactError(art.path, name, "attribute missing")
        out = {n: art.read(n, optional=n.startswith(("combinations/", "profile/")) or n == "parameters/truth")
               for n in _IDENTIFIED}
        out["attrs"] = {k: v for k, v in art.attrs.items() if k not in _ROOT_ATTRS}
        return out

