"""identify: recovery of perturbed physical parameters, non-identifiability, the linearized uncertainty
against a linear problem, profile likelihood, the identified catheter YAML and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from _identify_data import clean_shapes, perturbed, sample_currents, write_measured
from conftest import CONFIGS, run_cli
from mricath_cli.config import IdentifyConfig, parse_config
from mricath_cli.stages.identify import _tilt_angles, perpendicular_basis, run_identify, tilt, truth_values, catalogue
from mricath_cli.models.linearized import linear_uncertainty

RECOVERY_FREE = ["E_mpa", "G_mpa", "tilt_side_x_a_deg", "tilt_side_x_b_deg", "b0_tilt_a_deg", "b0_tilt_b_deg",
                 "base_x_mm", "base_y_mm", "base_z_mm"]


def _cfg(measured, free, **extra):
    d = {"catheter": str(CONFIGS / "catheter.yaml"), "measured": str(measured), "parameters": {n: {} for n in free},
         "fit": {"points": 8}}
    d.update(extra)
    return parse_config(IdentifyConfig, d, "test")


def _row(res, name):
    i = [p.name for p in res.params].index(name)
    return res.estimate[i], res.ci[i], res.identifiable[i]


@pytest.fixture(scope="module")
def recovery(tmp_path_factory):
    """The prototype perturbed (E ×1.03, G ×0.96, side_x axis tilted 2°, B0 tilted 1°, base offset 0.5 mm),
    8 frames of the sample currents, 0.02 mm noise; identify starts from the nominal catheter."""
    I = sample_currents(8)
    s, sol = clean_shapes(perturbed(1.03, 0.96, 2.0, 1.0), I)
    p = write_measured(tmp_path_factory.mktemp("rec") / "m.h5", s, sol, I, offset_mm=(0.5, 0.0, 0.0), noise_mm=0.02, seed=1)
    return run_identify(_cfg(p, RECOVERY_FREE))


def test_recovery_each_parameter_inside_its_interval(recovery):
    from _identify_data import nominal

    cat = nominal()
    E0, G0 = cat.tube.youngs_modulus_mpa, cat.tube.shear_modulus_mpa
    # the true values in identify's parametrization: side_x = e_x turned +2° about body z; for û = e_x the
    # tilt basis is e_a = −e_y, e_b = −e_z (perpendicular_basis), so b = −2°; B0 = e_y turned +1° about
    # e_x, and for û = e_y, e_a = e_x: a = +1°
    truth = {"E_mpa": 1.03 * E0, "G_mpa": 0.96 * G0, "tilt_side_x_a_deg": 0.0, "tilt_side_x_b_deg": -2.0,
             "b0_tilt_a_deg": 1.0, "b0_tilt_b_deg": 0.0, "base_x_mm": 0.5, "base_y_mm": 0.0, "base_z_mm": 0.0}
    assert not recovery.failed and recovery.converged
    for name, tv in truth.items():
        est, (lo, hi), ident = _row(recovery, name)
        assert ident, name
        assert lo <= tv <= hi, (name, est, lo, hi, tv)
        assert hi - lo < {"E_mpa": 0.05, "G_mpa": 0.05}.get(name, 0.5), (name, lo, hi)  # and tight
    assert recovery.final_rms_mm < 0.05 < recovery.initial_rms_mm
    assert not recovery.unc.combinations
    # residual-based σ̂ recovers the noise (0.02 mm per coordinate)
    assert 0.015 < recovery.unc.sigma < 0.025


def test_tilt_basis_and_angles_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = rng.normal(size=3)
        a, b = rng.uniform(-15, 15, 2)
        ea, eb = perpendicular_basis(u)
        assert abs(ea @ u) < 1e-12 and abs(eb @ u) < 1e-12 and np.isclose(np.cross(ea, eb) @ u, np.linalg.norm(u))
        assert np.allclose(_tilt_angles(u, tilt(u, a, b)), (a, b), atol=1e-9)
        assert np.isclose(np.degrees(np.arccos(tilt(u, a, b) @ u / np.linalg.norm(u))), np.hypot(a, b))


def test_in_plane_bending_reports_g_non_identifiable(tmp_path):
    """Only the axial coil: its couple (μ e_z) × B0 bends the tube in the yz plane and never twists it,
    so the shapes do not depend on G: G is reported non-identifiable (no interval), E still is."""
    I = np.zeros((6, 3))
    I[:, 0] = np.linspace(-0.1, 0.1, 6)
    s, sol = clean_shapes(perturbed(1.03, 0.96), I)
    assert np.abs(sol.positions_mm[..., 0]).max() < 1e-9  # truly in-plane
    p = write_measured(tmp_path / "m.h5", s, sol, I, noise_mm=0.01, seed=2)
    res = run_identify(_cfg(p, ["E_mpa", "G_mpa", "base_y_mm", "base_z_mm"]))
    est, (lo, hi), ident = _row(res, "G_mpa")
    assert not ident and not np.isfinite(lo) and not np.isfinite(hi)
    assert any(c.kind == "flat" and c.parameters == ["G_mpa"] for c in res.unc.combinations)
    e, (elo, ehi), eident = _row(res, "E_mpa")
    assert eident and elo <= 1.03 * 5.05 <= ehi


def test_linear_uncertainty_matches_ordinary_least_squares():
    """On a linear model the Gauss–Newton covariance is the OLS one, σ̂² (XᵀX)⁻¹ with σ̂² = RSS/(N − p)."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 3)) * [1.0, 2.0, 0.5]
    r = rng.normal(size=50)
    r -= X @ np.linalg.lstsq(X, r, rcond=None)[0]  # a residual at the optimum is orthogonal to the columns
    u = linear_uncertainty(X, r, ["a", "b", "c"], np.ones(3), np.zeros(3), np.zeros(3))
    s2 = r @ r / 47
    assert np.isclose(u.sigma**2, s2)
    assert np.allclose(u.covariance, s2 * np.linalg.inv(X.T @ X))
    assert u.identifiable.all() and not u.combinations
    from scipy.stats import t

    assert np.isclose(u.t_quantile, t.ppf(0.975, 47))
    assert np.isclose(u.condition_number, np.linalg.cond(X))


def test_linear_uncertainty_flags_flat_and_correlated_directions():
    rng = np.random.default_rng(1)
    a = rng.normal(size=40)
    b = rng.normal(size=40)
    J = np.column_stack([a, a, b])  # only the sum of the first two is seen
    u = linear_uncertainty(J, rng.normal(size=40), ["p", "q", "w"], np.ones(3), np.zeros(3), np.array([1.0, 2.0, 0.0]))
    assert list(u.identifiable) == [False, False, True] and np.isinf(u.std[:2]).all() and np.isfinite(u.std[2])
    (c,) = u.combinations
    assert c.kind == "flat" and c.parameters == ["p", "q"]
    assert np.allclose(c.coefficients, [np.sqrt(0.5)] * 2) and np.isclose(c.estimate, 3.0 * np.sqrt(0.5))
    assert np.isfinite(c.std)
    J2 = np.column_stack([a, a + 0.05 * rng.normal(size=40), b])  # nearly collinear: finite but strongly correlated
    u2 = linear_uncertainty(J2, rng.normal(size=40), ["p", "q", "w"], np.ones(3), np.zeros(3), np.zeros(3), rcond=1e-6)
    assert np.isfinite(u2.std).all() and abs(u2.correlation[0, 1]) > 0.98
    assert [c.kind for c in u2.combinations] == ["correlated"] and not u2.identifiable[:2].any()
    # the combination it reports is the best-determined one: its σ is the smallest eigenvalue's
    assert u2.combinations[0].std < 0.2 * min(u2.std[:2])


def test_profile_likelihood_interval_close_to_linear_on_a_mild_problem(tmp_path):
    I = sample_currents(4)
    s, sol = clean_shapes(perturbed(1.03, 0.96), I)
    p = write_measured(tmp_path / "m.h5", s, sol, I, noise_mm=0.02, seed=4)
    res = run_identify(_cfg(p, ["E_mpa", "base_x_mm"], profile=["E_mpa"], profile_options={"points": 5, "width": 2.5}))
    (pr,) = res.profiles
    lin = np.array(pr.linear_ci)
    assert np.all(np.isfinite(pr.ci))
    assert pr.ci[0] < res.estimate[0] < pr.ci[1]
    assert np.allclose(pr.ci, lin, atol=0.15 * (lin[1] - lin[0]))  # nearly linear here: the two agree
    assert np.nanmin(pr.rss) >= res.rss * (1 - 1e-6)  # the estimate is the profile's minimum


def test_truth_from_synth_config():
    from _identify_data import nominal
    from mricath_cli.physics.rod import RodParams

    cat = nominal()
    params = catalogue(cat, RodParams())
    tv = dict(zip([p.name for p in params], truth_values(CONFIGS / "synth.yaml", params, cat)))
    assert np.isclose(tv["E_mpa"], 5.05 * 1.03) and np.isclose(tv["G_mpa"], 1.87 * 0.96)
    assert np.isclose(tv["curvature_x_per_mm"], 3e-4) and np.isclose(tv["curvature_y_per_mm"], -2e-4)
    assert tv["b0_tilt_a_deg"] == 0.0 and tv["base_x_mm"] == 0.0 and np.isclose(tv["b0_magnitude_t"], 3.0)


@pytest.fixture
def work(tmp_path):
    I = sample_currents(4)
    s, sol = clean_shapes(perturbed(1.03, 0.96), I)  # synth.yaml's E and G (its curvature is not fitted here)
    write_measured(tmp_path / "m.h5", s, sol, I, noise_mm=0.02, seed=5, rms_px=np.full((4, 2), 0.1))
    (tmp_path / "id.yaml").write_text(
        f"catheter: {CONFIGS / 'catheter.yaml'}\nmeasured: m.h5\ntruth: {CONFIGS / 'synth.yaml'}\n"
        "parameters: {E_mpa: {}, G_mpa: {}, b0_tilt_a_deg: {}}\nfit: {points: 6}\n")
    return tmp_path


def test_cli_identify_json_artifact_and_catheter_yaml_usable(work):
    from mricath_cli.artifacts import check_artifact, read_identified
    from mricath_cli.config import CatheterConfig, load_config

    out = work / "idf.h5"
    r = run_cli("identify", work / "id.yaml", "-o", out, "--json", "--strict", "--set", "profile=[E_mpa]",
                "--set", "profile_options.points=3", "--figure-format", "svg", env={"MRICATH_PROGRESS": "0"})
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["stage"] == "identify" and d["n_flagged"] == 0
    from conftest import assert_figures

    assert Path(d["artifacts"]["figure:profile_E_mpa"]).exists() and d["summary"]["profiles"][0]["name"] == "E_mpa"
    assert_figures(work, {"idf_profile_E_mpa": ["profile likelihood of E_mpa", "E_mpa (MPa)", "truth", "linearized"]})
    rows = {x["name"]: x for x in d["summary"]["parameters"]}
    assert set(rows) == {"E_mpa", "G_mpa", "b0_tilt_a_deg"}
    assert np.isclose(rows["E_mpa"]["truth"], 5.05 * 1.03) and rows["b0_tilt_a_deg"]["truth"] == 0.0
    assert all(x["covered"] == (x["ci"][0] <= x["truth"] <= x["ci"][1]) for x in rows.values())
    assert check_artifact(out)[0] == "identified"
    a = read_identified(out)
    assert list(a["free/names"]) == ["E_mpa", "G_mpa", "b0_tilt_a_deg"] and a["free/correlation"].shape == (3, 3)
    assert np.allclose(np.diag(a["free/correlation"]), 1.0)
    yml = Path(d["artifacts"]["catheter_yaml"])
    cfg, _ = load_config(CatheterConfig, yml)  # the normal config path
    i = list(a["parameters/names"]).index("E_mpa")
    assert np.isclose(cfg.tube.youngs_modulus_mpa, a["parameters/estimate"][i])
    j = list(a["parameters/names"]).index("b0_tilt_a_deg")  # B0 = e_y turned about e_a = e_x
    assert np.isclose(cfg.field.b0_t[2], 3.0 * np.sin(np.radians(a["parameters/estimate"][j])), rtol=1e-9, atol=1e-12)
    # any stage takes it: simulate with the identified catheter
    (work / "sim.yaml").write_text(f"catheter: {yml.name}\nmodel: {{type: prb, n: 3}}\nactuation: {{currents_a: [[0.05, 0.0, 0.0]]}}\n")
    r2 = run_cli("simulate", work / "sim.yaml", "-o", work / "s.h5", env={"MRICATH_PROGRESS": "0"})
    assert r2.returncode == 0, r2.stderr


def test_cli_strict_exit_3_when_non_identifiable_and_bad_names_exit_2(work):
    I = np.zeros((4, 3))
    I[:, 0] = [-0.1, -0.03, 0.04, 0.1]  # the axial coil only: in-plane bending, G unseen
    s, sol = clean_shapes(perturbed(1.03, 0.96), I)
    write_measured(work / "plane.h5", s, sol, I, noise_mm=0.01, seed=6)
    r = run_cli("identify", work / "id.yaml", "-o", work / "x.h5", "--set", "measured=" + str(work / "plane.h5"),
                "--set", "parameters={E_mpa: {}, G_mpa: {}}", "--strict", env={"MRICATH_PROGRESS": "0"})
    assert r.returncode == 3, r.stderr
    assert "non-identifiable: G_mpa" in r.stdout and "strict:" in r.stderr and (work / "x.h5").exists()
    bad = run_cli("identify", work / "id.yaml", "-o", work / "y.h5", "--set", "parameters.E_gpa={}")
    assert bad.returncode == 2 and "parameters.E_gpa" in bad.stderr and "E_mpa" in bad.stderr
    assert "Traceback" not in bad.stderr and not (work / "y.h5").exists()
    oob = run_cli("identify", work / "id.yaml", "-o", work / "z.h5", "--set", "parameters.E_mpa={initial: 50.0}")
    assert oob.returncode == 2 and "parameters.E_mpa" in oob.stderr and "bounds" in oob.stderr


def test_frame_sandwich_is_white_with_singleton_clusters_and_robust_to_shared_frame_errors():
    """With one residual per cluster the cluster-robust covariance is White's HC1,
    N/(N−1)·(N−1)/(N−p)·(XᵀX)⁻¹ Σ r_i² x_i x_iᵀ (XᵀX)⁻¹; with an error shared by every point of a
    frame (a frame-wide offset), the frame sandwich sees the variance the point formula misses."""
    rng = np.random.default_rng(7)
    X = rng.normal(size=(30, 2))
    r = rng.normal(size=30) * (0.2 + np.abs(X).sum(1))  # heteroscedastic: White's HC1 above the plain variance
    r -= X @ np.linalg.lstsq(X, r, rcond=None)[0]
    u = linear_uncertainty(X, r, ["a", "b"], np.ones(2), np.zeros(2), np.zeros(2), clusters=np.arange(30))
    A = np.linalg.inv(X.T @ X)
    hc1 = 30 / 28 * A @ (X.T * r**2) @ X @ A
    assert np.all(np.diag(hc1) > np.diag(A) * (r @ r) / 28)
    assert np.allclose(u.covariance, hc1) and u.dof == 29 and u.method == "frames" and not u.notes
    # a mean over T frames × Q points with a frame-wide error of σ_f: Var(mean) ≈ σ_f²/T, not σ_f²/(TQ)
    T, Q, sf = 40, 25, 1.0
    e = np.repeat(rng.normal(0, sf, T), Q) + rng.normal(0, 0.01, T * Q)
    J = np.ones((T * Q, 1))
    res = e - e.mean()
    pts = linear_uncertainty(J, res, ["m"], np.ones(1), np.zeros(1), np.zeros(1))
    frm = linear_uncertainty(J, res, ["m"], np.ones(1), np.zeros(1), np.zeros(1), clusters=np.repeat(np.arange(T), Q))
    assert 0.6 < frm.std[0] / (sf / np.sqrt(T)) < 1.4
    assert pts.std[0] < 0.3 * frm.std[0]


def test_prb_option_recovers_and_a_params_file_makes_e_flat(tmp_path):
    """identify with a PRB model: 3R (uniform layout, stiffness from E and G) shapes of the prototype with
    E ×1.03, B0 tilted 1° and a 0.5 mm offset are recovered within their intervals; with a params file
    (stiffness given, E does not enter) E is reported non-identifiable."""
    from mricath_cli.config import ModelConfig
    from mricath_cli.physics.prb.equilibrium import SolverOptions
    from mricath_cli.models.shapes import shapes_for_model

    I = sample_currents(6)
    cat = perturbed(1.03, 1.0, 0.0, 1.0)
    s = np.linspace(0, cat.length_mm, 41)
    sh, _ = shapes_for_model(ModelConfig(type="prb", n=3), cat, I, None, s, SolverOptions(), False)

    class Sol:  # the layout write_measured takes
        positions_mm, rotations = sh.positions_mm, None

    from mricath_cli.physics._so3 import quat_to_matrix

    Sol.rotations = quat_to_matrix(sh.quaternions_wxyz)
    p = write_measured(tmp_path / "m.h5", s, Sol, I, offset_mm=(0.5, 0, 0), noise_mm=0.01, seed=8)
    res = run_identify(_cfg(p, ["E_mpa", "b0_tilt_a_deg", "base_x_mm"], prb={"type": "prb", "n": 3}))
    for name, tv in (("E_mpa", 1.03 * 5.05), ("b0_tilt_a_deg", 1.0), ("base_x_mm", 0.5)):
        est, (lo, hi), ident = _row(res, name)
        assert ident and lo <= tv <= hi, (name, est, lo, hi)
    assert not any(p.name.startswith("curvature") for p in res.params)  # the PRB has none
    res2 = run_identify(_cfg(p, ["E_mpa", "base_x_mm"], prb={"type": "prb", "params": str(CONFIGS / "prb_3r_star_paper.yaml")}))
    assert not _row(res2, "E_mpa")[2] and _row(res2, "base_x_mm")[2]


def test_segmented_catheter_moduli_per_segment(tmp_path):
    """A two-segment catheter (configs/examples): E of the shaft +5 %, the distal segment nominal; each
    segment's E and G recovered within its interval, under its own name."""
    from dataclasses import replace

    from mricath_cli.artifacts import Provenance, ShapeSet, write_shape_set
    from mricath_cli.config import CatheterConfig, load_config
    from mricath_cli.physics._so3 import matrix_to_quat
    from mricath_cli.physics.rod import RodParams, solve_rod

    path = CONFIGS / "examples" / "catheter_two_segments.yaml"
    cat = load_config(CatheterConfig, path)[0].to_physics()
    segs = list(cat.segments)
    segs[0] = replace(segs[0], youngs_modulus_mpa=1.05 * segs[0].youngs_modulus_mpa)
    rng = np.random.default_rng(0)
    I = rng.uniform(-0.05, 0.05, (5, cat.n_coils))
    s = np.linspace(0, cat.length_mm, 41)
    sol = solve_rod(replace(cat, segments=tuple(segs)), I, None, s, RodParams())
    X = sol.positions_mm + rng.normal(0, 0.01, sol.positions_mm.shape)
    write_shape_set(tmp_path / "m.h5", ShapeSet(s, X, matrix_to_quat(sol.rotations), I, list(cat.coil_names), "m"),
                    Provenance("test"))
    names = [f"{m}_{sg.name}_mpa" for sg in cat.segments for m in "EG"]
    res = run_identify(parse_config(IdentifyConfig, {"catheter": str(path), "measured": str(tmp_path / "m.h5"),
                                                     "parameters": {n: {} for n in names}, "fit": {"points": 8}}, "t"))
    truth = [segs[0].youngs_modulus_mpa, segs[0].shear_modulus_mpa, segs[1].youngs_modulus_mpa, segs[1].shear_modulus_mpa]
    for n, tv in zip(names, truth):
        est, (lo, hi), ident = _row(res, n)
        assert ident and lo <= tv <= hi, (n, est, lo, hi, tv)


def test_config_errors_name_the_field(tmp_path):
    from mricath_cli.errors import InputError

    I = sample_currents(2)
    s, sol = clean_shapes(perturbed(), I)
    p = write_measured(tmp_path / "m.h5", s, sol, I)
    with pytest.raises(InputError, match="profile"):
        run_identify(_cfg(p, ["E_mpa"], profile=["G_mpa"]))  # G is fixed: nothing to profile
    with pytest.raises(InputError, match="fit.frames"):
        run_identify(_cfg(p, ["E_mpa"], fit={"frames": [7]}))
    with pytest.raises(InputError, match="at least one free"):
        run_identify(_cfg(p, [], parameters={"E_mpa": {"free": False}}))
    with pytest.raises(InputError, match="lower < upper"):
        _cfg(p, [], parameters={"E_mpa": {"bounds": [6.0, 4.0]}})


def test_whitening_matrices_give_unit_covariance():
    from mricath_cli.stages.identify import whitening_matrices

    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 4, 3, 3))
    C = A @ np.swapaxes(A, -1, -2) + 0.5 * np.eye(3)  # λ_min ≥ 0.5: the 10⁻⁶ s_ref² regularization is below atol
    W = whitening_matrices(C)
    s_ref = np.median(np.sqrt(np.trace(C, axis1=-2, axis2=-1) / 3))
    assert np.allclose(W @ C @ np.swapaxes(W, -1, -2), s_ref**2 * np.eye(3), rtol=0, atol=1e-4 * s_ref**2)


def test_per_point_covariance_weights_and_a_reconstruction_scale_are_recovered(tmp_path):
    """Noise drawn from a stated anisotropic per-point covariance (σ 0.005–0.06 mm, varying by frame and axis)
    and a lateral scale of +0.2 % along y applied to the measured shapes: identify whitens by the covariance
    (σ̂ ≈ s_ref, the whitening s_ref/σ per axis), recovers E and the scales (recon_scale_y_pct ≈ 0.2, the others 0) within 3.5 standard errors
    (one draw: not a coverage test), y's to < 0.05 %."""
    from mricath_cli.stages.identify import whitening_matrices

    I = sample_currents(10)
    s, sol = clean_shapes(perturbed(1.03, 1.0), I)
    rng = np.random.default_rng(8)
    sig = rng.uniform(0.005, 0.06, (I.shape[0], 1, 3)) * np.ones((1, s.size, 1))
    cov = np.einsum("tsi,ij->tsij", sig**2, np.eye(3))
    p = write_measured(tmp_path / "m.h5", s, sol, I, cov_mm2=cov, seed=3, scale=(1.0, 1.002, 1.0))
    free = ["E_mpa", "base_x_mm", "base_y_mm", "base_z_mm", "recon_scale_x_pct", "recon_scale_y_pct", "recon_scale_z_pct"]
    res = run_identify(_cfg(p, free))
    s_ref = np.median(np.sqrt(np.trace(cov[:, 1:], axis1=-2, axis2=-1) / 3))
    assert 0.75 < res.unc.sigma / s_ref < 1.3, (res.unc.sigma, s_ref)
    E0 = perturbed(1.03, 1.0).tube.youngs_modulus_mpa
    names = [q.name for q in res.params]
    for name, tv in (("E_mpa", E0), ("recon_scale_x_pct", 0.0), ("recon_scale_y_pct", 0.2), ("recon_scale_z_pct", 0.0)):
        i = names.index(name)
        assert abs(res.estimate[i] - tv) < 3.5 * res.std[i], (name, res.estimate[i], res.std[i])
    assert res.std[names.index("recon_scale_y_pct")] < 0.05
    W = whitening_matrices(cov[res.frames][:, 1:])
    ratio = np.einsum("tsii->tsi", W) * sig[res.frames][:, 1:]  # s_ref/σ per axis: one constant
    assert np.isfinite(W).all() and np.allclose(ratio, ratio.flat[0], rtol=1e-4)


def test_cr3_sandwich_is_the_leave_one_frame_out_jackknife():
    """On a linear model the CR3 frame sandwich equals (T−1)/T Σ_t (β̂_{−t} − β̂)(β̂_{−t} − β̂)ᵀ with β̂_{−t} refitted
    without frame t (exact identity, computed here by T refits)."""
    rng = np.random.default_rng(9)
    T, Q = 12, 8
    X = rng.normal(size=(T * Q, 3))
    cl = np.repeat(np.arange(T), Q)
    gamma = np.repeat(rng.normal(0, 1.0, (T, 3)), Q, axis=0)  # random coefficients per frame: CR3 above plain
    y = X @ [1.0, -2.0, 0.5] + (X * gamma).sum(1) + rng.normal(0, 0.1, T * Q)
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    r = X @ b - y
    u = linear_uncertainty(X, r, ["a", "b", "c"], np.ones(3), np.zeros(3), np.zeros(3), clusters=cl, jackknife=True)
    d = np.array([np.linalg.lstsq(X[cl != t], y[cl != t], rcond=None)[0] - b for t in range(T)])
    jack = (T - 1) / T * d.T @ d
    assert not u.notes and u.method == "frames_cr3" and u.dof == T - 1
    assert np.allclose(u.covariance, jack, rtol=1e-8)


def test_report_states_the_error_model_of_the_intervals():
    """The report's sentence on what identify's intervals assume follows the covariance the artifact records."""
    from mricath_cli.stages.report import _identify_error_model

    assert "independent point errors" in _identify_error_model({"covariance": "points (frames refused)"})
    cr3 = _identify_error_model({"covariance": "frames_cr3 + common error", "sigma_common_mm": 0.0033})
    assert "leverage removed" in cr3 and "σ_c = 0.0033 mm" in cr3 and "independent" not in cr3
    assert "common" not in _identify_error_model({"covariance": "frames"})
