"""compare's rankings at the measurement's resolution (issue 28): a practical margin from the measured tip's
uncertainty, false positives under frame-common systematic errors (generated), the exact model's interval
containing its true error 0, a 0.001 mm difference never significant, no interval for maxima, and
small-sample warnings (issue 22)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mricath_cli.reporting.uncertainty import CHI3_95, DEFAULT_TIP_UNCERTAINTY_MM, error_interval, sign_flip_test, small_sample_warnings, tip_uncertainty


def _trajectory(rng, T=12):
    """Tip positions (T, 3) of a swept catheter: ±50 mm along y, a few mm along x, z ≈ 95–100 mm."""
    t = np.linspace(0, 2 * np.pi, T, endpoint=False)
    y = 50 * np.sin(t + rng.uniform(0, 1))
    return np.column_stack([rng.uniform(-5, 5) * np.cos(t), y, np.sqrt(100.0**2 - y**2) - rng.uniform(0, 3)])


def _null_draw(rng, sigma_common, sigma_random, aligned: bool):
    """Two models equally far from the truth (a = x + δ_t, b = x − δ_t, |δ_t| ≈ 0.3 mm) and a measurement with a
    frame-common error: a constant offset plus a lateral scale per view (0.05 %), and random noise. ``aligned``:
    δ_t along the common error's direction (the audit's worst case)."""
    x = _trajectory(rng)
    T = x.shape[0]
    c = rng.normal(0, sigma_common, 3) + x * np.array([rng.normal(0, 5e-4), rng.normal(0, 5e-4), 0.0])
    n = rng.normal(0, sigma_random, (T, 3))
    if aligned:
        delta = 0.3 * c / np.linalg.norm(c, axis=1, keepdims=True)
    else:
        delta = 0.3 * rng.normal(size=(T, 3)) / np.sqrt(3)
    m = x + c + n
    ea = np.linalg.norm(x + delta - m, axis=1)
    eb = np.linalg.norm(x - delta - m, axis=1)
    return ea, eb, c


@pytest.mark.parametrize("aligned", [True, False])
def test_false_positive_rate_under_frame_common_errors_at_most_5_percent(aligned):
    """True null under frame-common errors (12 frames), 200 seeded draws: with the stated per-point covariance covering the
    error (σ² of the common and random parts; the scale part as measured: RMS at the tip) the margin-2u test
    calls a ranking in ≤ 5 % of the draws; without a margin (0) the same paired test calls it in > 20 %
    (aligned) — the failure the margin removes."""
    rng = np.random.default_rng(11)
    sc, sr = 0.02, 0.01
    fp, fp0 = [], []
    for k in range(200):
        ea, eb, c = _null_draw(rng, sc, sr, aligned)
        s_tip = np.sqrt(sc**2 + sr**2 + np.mean(np.sum((c - c.mean(0)) ** 2, 1)) / 3)
        cov = np.broadcast_to(np.eye(3) * s_tip**2, (ea.size, 2, 3, 3))
        u, _ = tip_uncertainty(cov)
        t = sign_flip_test("a", "b", ea, eb, 200, seed=k, margin=2 * u)
        fp.append(t.significant)
        fp0.append(replace(t, margin=0.0).significant)
    assert np.mean(fp) <= 0.05, np.mean(fp)
    if aligned:
        assert np.mean(fp0) > 0.2, np.mean(fp0)


def test_a_real_gap_beyond_the_margin_is_found():
    """Power: model b 4u worse at every frame (a 0.25 mm offset, u = 0.06 mm), random noise 0.02 mm: found in
    ≥ 90 % of 100 draws."""
    rng = np.random.default_rng(12)
    u = 0.06
    hits = []
    for k in range(100):
        x = _trajectory(rng)
        m = x + rng.normal(0, 0.02, x.shape)
        ea = np.linalg.norm(x - m, axis=1)
        eb = np.linalg.norm(x + np.array([0.25, 0, 0]) + rng.normal(0, 0.02, x.shape) - m, axis=1)
        t = sign_flip_test("a", "b", ea, eb, 200, seed=k, margin=2 * u)
        hits.append(t.significant and t.mean_diff < 0)
    assert np.mean(hits) >= 0.9, np.mean(hits)


def test_exact_model_interval_contains_its_true_error_zero():
    """The exact model (its shapes the truth) measured with 3-D noise of σ per axis: its per-frame errors are |n_t|
    > 0, so the bootstrap interval of the measured mean never contains 0; the error interval (widened by
    u = 2.80 σ, clipped at 0) contains 0 in ≥ 95 % of 300 draws, and excludes it for a model 5u off. A covariance
    whose 95 % radius is below reconstruct's tip-error floor gives the floor."""
    rng = np.random.default_rng(13)
    sigma = 0.03
    u, src = tip_uncertainty(np.broadcast_to(np.eye(3) * sigma**2, (16, 5, 3, 3)))
    assert u == pytest.approx(CHI3_95 * sigma) and "covariance" in src
    u_small, src_small = tip_uncertainty(np.broadcast_to(np.eye(3) * 0.01**2, (16, 5, 3, 3)))  # 2.80 σ < the floor
    assert u_small == DEFAULT_TIP_UNCERTAINTY_MM and "floor" in src_small
    inside, far = [], []
    for k in range(300):
        e = np.linalg.norm(rng.normal(0, sigma, (16, 3)), axis=1)
        lo, hi = error_interval(e, u, 500, seed=k)
        inside.append(lo <= 0.0 <= hi)
        lo, hi = error_interval(np.linalg.norm(rng.normal(0, sigma, (16, 3)) + [5 * u, 0, 0], axis=1), u, 500, seed=k)
        far.append(lo > 0)
    assert np.mean(inside) >= 0.95 and np.mean(far) >= 0.95, (np.mean(inside), np.mean(far))


def _compare_result(measured_mm, models: dict, cov=None):
    from mricath_cli.artifacts import ShapeSet
    from mricath_cli.stages.compare import CompareResult, ModelComparison, shape_errors

    T, S, _ = measured_mm.shape
    s = np.linspace(0, 100, S)
    q = np.tile([1.0, 0, 0, 0], (T, S, 1))
    I = np.zeros((T, 3))
    meas = ShapeSet(s, measured_mm, q, I, ["a", "b", "c"], "measured", position_cov_mm2=cov)
    out = []
    for label, X in models.items():
        sh = ShapeSet(s, X, q, I, ["a", "b", "c"], label)
        tip, rms, ang = shape_errors(sh, meas)
        out.append(ModelComparison(label, "k", sh, tip, rms, ang, 0.0))
    return CompareResult(meas, out)


def test_rod_against_the_same_rod_with_e_times_1_0001_is_not_significant():
    """The rod and the rod with E × 1.0001 under the 16 sample frames differ by ~0.001 mm at the tip; measured as the
    stiffer rod (1e-5 mm noise), the stiffer one is closer in every frame: the sign-flip test alone calls it
    significant; with the default margin (2 × 0.06 mm) it is not."""
    from _identify_data import nominal, sample_currents
    from mricath_cli.physics.rod import RodParams, solve_rod

    cat = nominal()
    I = sample_currents()
    s = np.linspace(0, cat.length_mm, 21)
    a = solve_rod(cat, I, None, s, RodParams()).positions_mm
    stiff = replace(cat, tube=replace(cat.tube, youngs_modulus_mpa=cat.tube.youngs_modulus_mpa * 1.0001))
    b = solve_rod(stiff, I, None, s, RodParams()).positions_mm
    gap = np.linalg.norm(a[:, -1] - b[:, -1], axis=1)
    assert 1e-4 < gap.max() < 0.01
    m = b + np.random.default_rng(14).normal(0, 1e-5, b.shape)
    res = _compare_result(m, {"rod": a, "rod E×1.0001": b})
    res.add_uncertainty(1000, 0, 0.95)
    p = res.pairs[0]
    assert not p.significant and p.margin == pytest.approx(0.12)
    assert sign_flip_test("rod", "stiff", res.frame_errors(res.models[0]), res.frame_errors(res.models[1])).p_value < 0.05
    assert "max_tip_error_mm" not in res.intervals  # no interval for a maximum
    assert any("margin 0.12 mm" in line for line in res.ranking_lines())
    assert not res.warnings


def test_small_samples_warn():
    """4 frames: the bootstrap is unreliable and the sign-flip test cannot reach p < 0.05 (smallest p = 2/16)."""
    w = small_sample_warnings(4, "compare")
    assert len(w) == 2 and "4 frames" in w[0] and "0.125" in w[1]
    assert small_sample_warnings(16, "compare") == []
    rng = np.random.default_rng(15)
    X = rng.normal(size=(4, 5, 3))
    res = _compare_result(X, {"a": X + 0.5, "b": X + 0.1})
    res.add_uncertainty(500, 0, 0.95)
    assert len(res.warnings) == 2 and not res.pairs[0].significant


@pytest.mark.skipif(__import__("os").environ.get("MRICATH_SLOW") != "1", reason="slow: make compare-coverage")
def test_pipeline_rankings_under_a_true_null_and_the_exact_models_interval():
    """The full pipeline (tests/_identify_pipeline.py: synth → reconstruct, seeds with the sensor noise varied):
    the truth's rod with E × 1.001 against E × 0.999 (equally far from the truth: a true null for the ranking)
    and the truth's rod itself. Over the seeds: the share of rankings called significant (default margin, and
    with none) and the share of exact-model mean-error intervals containing 0."""
    import os
    from pathlib import Path

    import yaml

    from _identify_pipeline import pipeline_case
    from conftest import CONFIGS
    from mricath_cli.config import CompareConfig, parse_config
    from mricath_cli.stages.compare import run_compare

    n = int(os.environ.get("MRICATH_COVERAGE_SEEDS", "16"))
    root = Path(os.environ.get("MRICATH_COVERAGE_DIR", "build/identify-coverage"))
    sig, sig0, zero = [], [], []
    for k in range(n):
        shapes, syn = pipeline_case(k, root)
        rod = yaml.safe_load(syn.read_text())["truth"]["model"]["rod"]
        models = [{"label": lab, "model": {"type": "rod", "rod": rod | {"youngs_scale": rod["youngs_scale"] * f}}}
                  for lab, f in (("E+", 1.001), ("E-", 0.999), ("truth", 1.0))]
        cfg = parse_config(CompareConfig, {"catheter": str(CONFIGS / "catheter.yaml"), "measured": str(shapes),
                                           "models": models, "figures": {"enabled": False}}, "coverage")
        res = run_compare(cfg)
        p = res.pairs[0]
        sig.append(p.significant)
        sig0.append(p.p_value < 0.05 and (p.ci[0] > 0 or p.ci[1] < 0))
        zero.append(res.intervals["mean_tip_error_mm"][2, 0] == 0.0)
    print(f"\ncompare over {n} pipeline seeds: E×1.001 vs E×0.999 significant {sum(sig)}/{n} (margin "
          f"{res.margin_mm:.3g} mm), {sum(sig0)}/{n} without a margin; the truth's mean-error interval contains 0 "
          f"in {sum(zero)}/{n}")
    assert np.mean(sig) <= 0.05 and np.mean(zero) >= 0.9
