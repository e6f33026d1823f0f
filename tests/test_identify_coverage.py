"""Coverage of identify's 95 % intervals.

Fast (default suite): the fit linearized at the truth (one Jacobian of the rod over the 16 sample frames),
with errors drawn the way a reconstruction's arise, without images (tests/_identify_data.reconstruction_errors:
iid, smooth within a frame, common to all frames, a lateral scale per view); each property checked is one
that fails for the method that does not model the error (so the checks can fail).

Slow (``make identify-coverage``, MRICATH_SLOW=1): the full pipeline, synth → reconstruct → identify over
MRICATH_COVERAGE_SEEDS (default 16) seeds with the sensor noise varied (tests/_identify_pipeline.py), and
the iid study (40 noisy repetitions of rod shapes) as a second row. The tables print with -s.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from _identify_data import clean_shapes, nominal, perturbed, reconstruction_errors, sample_currents, write_measured
from test_identify import RECOVERY_FREE, _cfg, _row

slow = pytest.mark.skipif(os.environ.get("MRICATH_SLOW") != "1", reason="slow: make identify-coverage")
PHYS = ["E_mpa", "G_mpa", "b0_tilt_a_deg", "b0_tilt_b_deg"]
BASE = ["base_rx_deg", "base_ry_deg", "base_x_mm", "base_y_mm", "base_z_mm"]
SCALES = ["recon_scale_x_pct", "recon_scale_y_pct", "recon_scale_z_pct"]


@pytest.fixture(scope="module")
def design():
    """The nominal catheter's rod shapes under the 16 sample frames, 10 points each (the truth)."""
    from mricath_cli.physics.rod import RodParams, solve_rod

    cat, rod = nominal(), RodParams()
    I = sample_currents()
    s = np.linspace(0, cat.length_mm, 41)
    sol = solve_rod(cat, I, None, s, rod)
    assert sol.converged.all()
    return cat, rod, I, s, sol.positions_mm, np.arange(4, 41, 4)


def _problem(design, free, common=False):
    from mricath_cli.stages.identify import Problem, catalogue

    cat, rod, I, s, X, q = design
    P = catalogue(cat, rod)
    for p in P:
        p.initial, p.free = p.nominal, p.name in free
    return Problem(cat, rod, P, I, s[q], X[:, q], np.ones(len(I)), common_offsets=common)


_LINEARIZED: dict = {}


def _linearized(design, free, common):
    """The problem, its free names, its Jacobian at the truth and that Jacobian's SVD, computed once per (design,
    free, common) and shared by the studies of this module (read-only: every draw uses them as they are). The
    design is kept in the entry, so its id cannot be reused by another design while the entry lives."""
    key = (id(design), tuple(free), bool(common))
    if key not in _LINEARIZED:
        prob = _problem(design, free, common)
        names = [p.name for p in prob.params if p.free]
        J = prob.jacobian(np.zeros(len(names)), 1e-4)
        _LINEARIZED[key] = (design, prob, names, J, *np.linalg.svd(J, full_matrices=False))
    return _LINEARIZED[key][1:]


def linear_coverage(design, free, errors: dict, covariance="points", common=False, reps=200, seed=1,
                    marginal: tuple | None = None, sigma_c: list | None = None) -> dict:
    """Share of draws whose 95 % interval covers the truth, per physical parameter, for the fit linearized at
    the truth: x̂ = J⁺ e (the SVD solve truncated as the covariance is), r = J x̂ − e. ``marginal``
    (length_mm, sd_mm): a frame-common error field marginalized (fit.common_error); σ_c per draw is appended
    to ``sigma_c``."""
    from mricath_cli.models.linearized import linear_uncertainty

    prob, names, J, U, S, Vt = _linearized(design, free, common)
    keep = S > 1e-3 * S[0]
    _, _, _, s, X, q = design
    T = X.shape[0]
    clusters = np.repeat(np.arange(T), q.size * 3) if covariance != "points" else None
    M = prob.common_modes(marginal[0]) if marginal else None
    rng = np.random.default_rng(seed)
    hits = np.zeros(len(names))
    for _ in range(reps):
        e = prob.weigh(reconstruction_errors(rng, s, X, **errors)[:, q])
        x = Vt[keep].T @ ((U[:, keep].T @ e) / S[keep])
        u = linear_uncertainty(J, J @ x - e, names, prob.scales(), x, x, clusters=clusters, n_nuisance=prob.n_nuisance,
                               jackknife=covariance == "frames_cr3", common=M,
                               common_sd=marginal[1] if marginal else 0.0)
        if sigma_c is not None:
            sigma_c.append(u.sigma_common)
        hits += np.abs(x) <= u.t_quantile * u.std
    return {n: hits[i] / reps for i, n in enumerate(names) if n in PHYS}


def test_self_calibration_restores_coverage_under_a_lateral_scale_per_view(design):
    """A lateral scale per view (0.03 %, common to all frames) biases E: the plain fit covers E in < 50 % of the
    draws; with the reconstruction's scales estimated with the physics every interval covers ≥ 90 %."""
    err = {"iid_mm": 0.005, "scale_sd": 3e-4}
    plain = linear_coverage(design, PHYS + BASE, err)
    selfcal = linear_coverage(design, PHYS + BASE + SCALES, err)
    assert plain["E_mpa"] < 0.5, plain
    assert min(selfcal.values()) >= 0.9, selfcal


def test_frame_sandwich_covers_errors_smooth_within_a_frame(design):
    """Errors smooth along each frame's curve (independent between frames): the points covariance covers
    < 75 %, the frame sandwich (16 frames > 12 parameters) ≥ 85 % (its t on T − 1 = 15 dof)."""
    err = {"iid_mm": 0.003, "smooth_mm": 0.008}
    pts = linear_coverage(design, PHYS + BASE + SCALES, err)
    frm = linear_coverage(design, PHYS + BASE + SCALES, err, "frames")
    assert max(pts.values()) < 0.75, pts
    assert min(frm.values()) >= 0.85, frm


def test_cr3_frame_sandwich_covers_mixed_reconstruction_errors(design):
    """All four modes at once (smooth 0.004, common 0.005, scale 0.03 %, iid 0.003 mm), self-calibrated: the CR3
    sandwich (each frame's leverage removed) covers every parameter ≥ 90 %, and E more often than CR1 does."""
    err = {"iid_mm": 0.003, "smooth_mm": 0.004, "common_mm": 0.005, "scale_sd": 3e-4}
    cr1 = linear_coverage(design, PHYS + BASE + SCALES, err, "frames")
    cr3 = linear_coverage(design, PHYS + BASE + SCALES, err, "frames_cr3")
    assert min(cr3.values()) >= 0.9 and cr3["E_mpa"] > cr1["E_mpa"], (cr1, cr3)


def test_common_offsets_cover_a_frame_common_error_field(design):
    """A smooth error field common to all frames (the centreline extraction's systematic part): neither the
    points covariance nor the frame sandwich sees it (E covers < 80 %); estimating a common offset per point
    (fit.common_offsets) restores ≥ 90 %."""
    err = {"iid_mm": 0.003, "common_mm": 0.008}
    pts = linear_coverage(design, PHYS + BASE + SCALES, err)
    frm = linear_coverage(design, PHYS + BASE + SCALES, err, "frames")
    common = linear_coverage(design, PHYS + ["base_rx_deg", "base_ry_deg"] + SCALES, err, common=True)
    assert pts["E_mpa"] < 0.8 and frm["E_mpa"] < 0.8, (pts, frm)
    assert min(common.values()) >= 0.9, common


def test_marginalized_common_error_covers_a_frame_common_field(design):
    """A smooth error field common to all frames (0.008 mm, correlation length 30 mm): the CR3 sandwich alone
    covers E < 85 % (the part the parameters absorb shows in no residual); with the field marginalized
    (fit.common_error, no prior: σ_c estimated from the residuals by moments) every parameter covers ≥ 90 % and
    σ_c is recovered to within −40/+20 %; under iid errors σ_c is estimated ≈ 0 (no widening)."""
    err = {"iid_mm": 0.003, "common_mm": 0.008}
    free = PHYS + BASE + SCALES
    cr3 = linear_coverage(design, free, err, "frames_cr3", reps=120)
    sc: list[float] = []
    marg = linear_coverage(design, free, err, "frames_cr3", reps=120, marginal=(30.0, 0.0), sigma_c=sc)
    assert cr3["E_mpa"] < 0.85, cr3
    assert min(marg.values()) >= 0.9, marg
    assert 0.6 * 0.008 <= np.median(sc) <= 1.2 * 0.008, np.median(sc)
    sc_iid: list[float] = []
    linear_coverage(design, free, {"iid_mm": 0.01}, "frames_cr3", reps=40, marginal=(30.0, 0.0), sigma_c=sc_iid)
    assert np.median(sc_iid) < 0.1 * 0.01, sc_iid


def _random_design(rng, solve=True):
    """A random catheter (tests/_dynamics_cases: uniform tube L 60–150 mm, one three-coil set) under 16 random
    frames of currents, its rod shapes at 41 arc lengths and the 10 fitted points (the truth of a linear study).
    ``solve=False``: the draws only (the solve takes nothing from ``rng``), to skip to a later draw."""
    from _dynamics_cases import random_catheter
    from mricath_cli.physics.rod import RodParams, solve_rod

    cat, rod = random_catheter(rng), RodParams()
    I = rng.uniform(-1, 1, (16, 3)) * 0.3 * np.array([1.0, 0.5, 0.5])
    if not solve:
        return cat, rod, I
    s = np.linspace(0, cat.length_mm, 41)
    sol = solve_rod(cat, I, None, s, rod)
    assert sol.converged.all()
    return cat, rod, I, s, sol.positions_mm, np.arange(4, 41, 4)


@pytest.mark.parametrize("k", [3] if os.environ.get("MRICATH_SLOW") != "1" else [0, 1, 2, 3])
def test_marginalized_common_error_covers_on_random_catheters(k):
    """Catheters the study did not see (draw k of seed 7): a frame-common field of 0.02 mm whose correlation
    length is drawn in [L/6, 2L/3], marginalized with the rule ℓ = L/3 (fit.common_error, no prior): every
    parameter covers ≥ 90 % of 80 draws. CR3 alone covers E in < 50 % on draw 3 (the default suite's; the slow
    run has all four; on the other three CR3 alone covers 88–100 %)."""
    rng = np.random.default_rng(7)
    for j in range(k + 1):
        design = _random_design(rng, solve=j == k)
        true_l = design[0].length_mm * rng.uniform(1 / 6, 2 / 3)
    err = {"iid_mm": 0.003, "common_mm": 0.02, "length_mm": true_l}
    free = PHYS + BASE + SCALES
    marg = linear_coverage(design, free, err, "frames_cr3", reps=80, marginal=(design[0].length_mm / 3, 0.0))
    assert min(marg.values()) >= 0.9, marg
    if k == 3:
        cr3 = linear_coverage(design, free, err, "frames_cr3", reps=80)
        assert cr3["E_mpa"] < 0.5, cr3


def test_common_variance_is_unbiased_on_a_linear_model():
    """The moments estimator of σ_c² (models/linearized.common_variance) on e = M z σ_c + ε σ with a random J and
    modes M partly inside J's span: the mean estimate over draws is σ_c² within 10 %, and σ² A + σ_c² G Gᵀ is the
    Monte-Carlo variance of x̂ (within 15 %; the shared part is most of it for the columns that absorb modes)."""
    from mricath_cli.models.linearized import common_variance

    rng = np.random.default_rng(3)
    N, F, m = 400, 5, 12
    M = rng.normal(size=(N, m))
    J = np.column_stack([M[:, :3] @ rng.normal(size=(3, 3)), rng.normal(size=(N, F - 3))])  # 3 columns absorb modes
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    inv2, flat = 1.0 / S**2, np.zeros(F, bool)
    sc, sd = 0.3, 1.0
    est, xs = [], []
    for _ in range(400):
        z = rng.normal(size=m)
        e = sc * M @ z + sd * rng.normal(size=N)
        x = Vt.T @ ((U.T @ e) / S)
        s_c, G = common_variance(J, e - J @ x, M, Vt, inv2, S, flat, N - F)
        est.append(s_c**2)
        xs.append(x)
    assert abs(np.mean(est) / sc**2 - 1) < 0.1, np.mean(est)
    model = sd**2 * np.diag((Vt.T * inv2) @ Vt) + sc**2 * np.diag(G @ G.T)
    assert np.allclose(np.var(np.array(xs), axis=0), model, rtol=0.15), (np.var(np.array(xs), axis=0), model)
    # a prior above the estimate is used instead (fit.common_error.sd_mm), and its spread added to the plain covariance
    from mricath_cli.models.linearized import linear_uncertainty

    names = [f"p{i}" for i in range(F)]
    plain = linear_uncertainty(J, e - J @ x, names, np.ones(F), x, x)
    prior = linear_uncertainty(J, e - J @ x, names, np.ones(F), x, x, common=M, common_sd=2.0)
    assert prior.sigma_common == 2.0 and prior.sigma_common_estimate < 1.0
    assert np.allclose(prior.std**2, plain.std**2 + 4.0 * np.diag(G @ G.T))


def test_common_error_and_common_offsets_are_refused_together():
    from mricath_cli.config import IdentifyFitConfig
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="common_error and common_offsets"):
        IdentifyFitConfig(common_offsets=True, common_error={"sd_mm": None, "length_mm": 30.0})


def test_frame_sandwich_with_too_few_frames_falls_back_and_says_so():
    """T ≤ F frames: the sandwich (rank ≤ T − 1) would shrink by construction: the plain covariance is reported,
    with a note; with more frames a sandwich below the plain variance is raised to it, with a note."""
    from mricath_cli.models.linearized import linear_uncertainty

    rng = np.random.default_rng(5)
    T, Q, F = 8, 30, 12
    J = rng.normal(size=(T * Q, F))
    r = rng.normal(size=T * Q)
    plain = linear_uncertainty(J, r, [f"p{i}" for i in range(F)], np.ones(F), np.zeros(F), np.zeros(F))
    frm = linear_uncertainty(J, r, [f"p{i}" for i in range(F)], np.ones(F), np.zeros(F), np.zeros(F),
                             clusters=np.repeat(np.arange(T), Q))
    assert frm.method == "points (frames refused)" and "8 ≤ 12" in frm.notes[0]
    assert np.allclose(frm.std, plain.std) and frm.dof == plain.dof
    T = 40
    J = rng.normal(size=(T * Q, 3))
    r = rng.normal(size=T * Q)  # iid: the sandwich is noise about the plain value, some components below it
    plain = linear_uncertainty(J, r, ["a", "b", "c"], np.ones(3), np.zeros(3), np.zeros(3))
    frm = linear_uncertainty(J, r, ["a", "b", "c"], np.ones(3), np.zeros(3), np.zeros(3), clusters=np.repeat(np.arange(T), Q))
    assert np.all(frm.std >= plain.std * (1 - 1e-12))
    assert frm.notes and "raised to the plain one" in frm.notes[0]


# ---------------------------------------------------------------------------------------------------------
# slow: the full pipeline, and the iid study
# ---------------------------------------------------------------------------------------------------------
PIPELINE_METHODS = {  # name: (extra free parameters, fit options)
    "plain (demo parameters, 16 frames)": ([], {"covariance": "points"}),
    "frame sandwich": ([], {"covariance": "frames"}),
    "self-calibration + frame sandwich": (SCALES, {"covariance": "frames"}),
    "self-calibration + CR3 frame sandwich": (SCALES, {"covariance": "frames_cr3"}),
    "self-calibration + common offsets + frame sandwich": (SCALES, {"covariance": "frames", "common_offsets": True}),
    "self-calibration + common error field marginalized (ℓ 30 mm) + points": (
        SCALES, {"covariance": "points", "common_error": {"sd_mm": None, "length_mm": 30.0}}),
    "self-calibration + common error field marginalized (ℓ 30 mm) + CR3": (
        SCALES, {"covariance": "frames_cr3", "common_error": {"sd_mm": None, "length_mm": 30.0}}),
}
DEMO_METHOD = "self-calibration + common error field marginalized (ℓ 30 mm) + CR3"
"""The row of configs/identify.yaml's fit options (checked against the file in the test)."""


def _pipeline_cfg(shapes, truth, extra, fit):
    import yaml

    from conftest import CONFIGS
    from mricath_cli.config import IdentifyConfig, parse_config

    d = yaml.safe_load((CONFIGS / "identify.yaml").read_text())
    d["catheter"], d["measured"], d["truth"] = str(CONFIGS / "catheter.yaml"), str(shapes), str(truth)
    d["parameters"] = {n: {} for n in d["parameters"] if n not in SCALES} | {n: {} for n in extra}
    d["fit"] = {"frames": None, "points": 10} | fit
    if fit.get("common_offsets"):
        for n in ("base_x_mm", "base_y_mm", "base_z_mm"):  # a common shift is a common offset: not identifiable
            d["parameters"].pop(n, None)
    return parse_config(IdentifyConfig, d, "coverage")


@slow
def test_pipeline_coverage_over_seeds():
    """synth → reconstruct → identify over seeds (sensor read noise 0.3–2.4 DN): coverage per parameter and
    interval method; the method of configs/identify.yaml (DEMO_METHOD) must cover every physical parameter in
    ≥ 90 % of the seeds (the target of issue 28; measured: docs/identify.md)."""
    import yaml

    from _identify_pipeline import pipeline_case
    from conftest import CONFIGS
    from mricath_cli.stages.identify import run_identify

    demo_fit = yaml.safe_load((CONFIGS / "identify.yaml").read_text())["fit"]
    assert {k: demo_fit.get(k) for k in PIPELINE_METHODS[DEMO_METHOD][1]} == PIPELINE_METHODS[DEMO_METHOD][1], demo_fit

    n = int(os.environ.get("MRICATH_COVERAGE_SEEDS", "16"))
    root = Path(os.environ.get("MRICATH_COVERAGE_DIR", "build/identify-coverage"))
    table: dict[str, dict[str, list[bool]]] = {}
    for k in range(n):
        shapes, truth = pipeline_case(k, root)
        runs = [(m, shapes, extra, fit) for m, (extra, fit) in PIPELINE_METHODS.items()]
        bend = shapes.with_name("shapes_tip_bend.h5")  # built by `_identify_pipeline.py ROOT N chord,tip_bend`
        if bend.exists():
            runs += [(f"{m}, tip_bend", bend, *PIPELINE_METHODS[m]) for m in ("self-calibration + CR3 frame sandwich", DEMO_METHOD)]
        for m, sh, extra, fit in runs:
            res = run_identify(_pipeline_cfg(sh, truth, extra, fit))
            for i, p in enumerate(res.params):
                if p.free and np.isfinite(res.truth[i]):
                    lo, hi = res.ci[i]
                    table.setdefault(m, {}).setdefault(p.name, []).append(bool(lo <= res.truth[i] <= hi))
            z = {p.name: round(float((res.estimate[i] - res.truth[i]) / res.std[i]), 2) for i, p in enumerate(res.params)
                 if p.free and np.isfinite(res.truth[i])}
            flagged = [p.name for i, p in enumerate(res.params) if p.free and not res.identifiable[i]]
            print(f"case {k} {m}: (estimate − truth)/std {z}; σ_c {res.unc.sigma_common:.3g} mm; not identifiable or "
                  f"strongly correlated: {', '.join(flagged) or 'none'}; {'; '.join(res.unc.notes)}", flush=True)
    names = list(table[DEMO_METHOD])
    print(f"\ncoverage of the 95 % intervals, full pipeline, {n} seeds")
    print("| method | " + " | ".join(names) + " |")
    for m, row in table.items():
        print(f"| {m} | " + " | ".join(f"{sum(row[c])}/{len(row[c])}" if c in row else "–" for c in names) + " |")
    chosen = table[DEMO_METHOD]
    assert all(np.mean(v) >= 0.9 for v in chosen.values()), chosen


@slow
def test_interval_coverage_over_seeded_repetitions(tmp_path):
    """The iid row: the prototype perturbed as in the recovery test, 6 frames, 0.03 mm iid noise per coordinate,
    40 seeds; each parameter's interval must cover its truth in 85–100 % of the repetitions."""
    from mricath_cli.stages.identify import run_identify

    reps = int(os.environ.get("MRICATH_COVERAGE_REPS", "40"))
    cat = nominal()
    truth = {"E_mpa": 1.03 * cat.tube.youngs_modulus_mpa, "G_mpa": 0.96 * cat.tube.shear_modulus_mpa,
             "tilt_side_x_a_deg": 0.0, "tilt_side_x_b_deg": -2.0, "b0_tilt_a_deg": 1.0, "b0_tilt_b_deg": 0.0,
             "base_x_mm": 0.5, "base_y_mm": 0.0, "base_z_mm": 0.0}
    I = sample_currents(6)
    s, sol = clean_shapes(perturbed(1.03, 0.96, 2.0, 1.0), I)
    hits = {n: 0 for n in truth}
    for k in range(reps):
        p = write_measured(tmp_path / f"m{k}.h5", s, sol, I, offset_mm=(0.5, 0.0, 0.0), noise_mm=0.03, seed=1000 + k)
        res = run_identify(_cfg(p, RECOVERY_FREE, fit={"points": 6}))
        assert not res.failed
        for n, tv in truth.items():
            _, (lo, hi), _ = _row(res, n)
            hits[n] += bool(lo <= tv <= hi)
        p.unlink()
    cover = {n: h / reps for n, h in hits.items()}
    print(f"\ncoverage of the 95 % intervals, iid noise, {reps} repetitions:")
    print("| iid 0.03 mm | " + " | ".join(f"{n} {100 * c:.1f} %" for n, c in cover.items()) + " |")
    assert all(0.85 <= c <= 1.0 for c in cover.values()), cover
