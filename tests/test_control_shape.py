"""The measured shape of the closed loop through reconstruct's error model (issue 26): the drawn errors have the stated
covariance (parametric and from a shape set's per-point covariances), the loop draws them, control.h5 keeps them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mricath_cli.physics.control.shape_noise import ShapeNoise, ViewError, block_covariance, parametric_covariance


def _stated(s, iid, smooth, ell, views):
    """The parametric model's Σ written entry by entry (independently of parametric_covariance's Kronecker form)."""
    S = len(s)
    out = np.zeros((3 * S, 3 * S))
    for j in range(S):
        for k in range(S):
            for a in range(3):
                for b in range(3):
                    v = smooth ** 2 * math.exp(-0.5 * ((s[j] - s[k]) / ell) ** 2) * (a == b)
                    if j == k:
                        v += iid ** 2 * (a == b)
                        for d, sig in views:
                            d = np.asarray(d, float) / np.linalg.norm(d)
                            v += sig ** 2 * ((a == b) - d[a] * d[b])
                    out[3 * j + a, 3 * k + b] = v
    return out


def _sample_cov(noise: ShapeNoise, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    E = np.stack([noise.draw(rng).reshape(-1) for _ in range(n)])
    return E.T @ E / n  # zero mean by construction: the estimator about 0


def _within(est, cov, n, k=5.0):
    """Every entry within k standard errors of the sample covariance about a known zero mean."""
    se = np.sqrt((np.outer(np.diag(cov), np.diag(cov)) + cov ** 2) / n)
    z = np.abs(est - cov) / np.maximum(se, 1e-300)
    return float(z.max())


@pytest.mark.parametrize("seed", range(3))
def test_parametric_shape_errors_have_the_stated_covariance(seed):
    """Random parameters: the sample covariance of 20 000 seeded draws matches Σ entry by entry (≤ 5 standard errors),
    and Σ itself is the stated model, written independently."""
    rng = np.random.default_rng(seed)
    S = int(rng.integers(3, 7))
    s = np.sort(rng.uniform(0, 100, S))
    iid, smooth, ell = rng.uniform(0.02, 0.3), rng.uniform(0.05, 0.5), rng.uniform(5, 60)
    views = [(tuple(rng.normal(size=3)), rng.uniform(0.05, 0.4)) for _ in range(int(rng.integers(0, 3)))]
    cov = parametric_covariance(s, iid, smooth, ell, tuple(ViewError(d, v) for d, v in views))
    np.testing.assert_allclose(cov, _stated(s, iid, smooth, ell, views), rtol=1e-12, atol=1e-15)
    noise = ShapeNoise(s, cov)
    n = 20000
    assert _within(_sample_cov(noise, n, seed), cov, n) < 5.0
    # and not any covariance: the same draws miss a model without the smooth part
    assert _within(_sample_cov(noise, n, seed), parametric_covariance(s, iid, 0.0, ell, ()), n) > 10.0


def test_a_view_has_no_error_along_its_viewing_direction():
    """One view only: the drawn errors are orthogonal to its direction (to round-off) and isotropic across it."""
    d = np.array([1.0, 2.0, 2.0]) / 3.0
    noise = ShapeNoise(np.array([0.0, 50.0]), parametric_covariance([0.0, 50.0], views=(ViewError(tuple(d), 0.3),)))
    rng = np.random.default_rng(1)
    E = np.stack([noise.draw(rng) for _ in range(4000)]).reshape(-1, 3)
    assert np.abs(E @ d).max() < 1e-12
    across = E - np.outer(E @ d, d)
    assert np.mean(np.sum(across ** 2, axis=1)) == pytest.approx(2 * 0.3 ** 2, rel=0.05)


def _write_shape_set(path, cov_t, s, valid):
    from mricath_cli.artifacts import Provenance, ShapeSet, write_shape_set

    T, S = cov_t.shape[:2]
    q = np.zeros((T, S, 4))
    q[..., 0] = 1.0
    pos = np.zeros((T, S, 3))
    pos[..., 2] = s
    sh = ShapeSet(s, pos, q, np.zeros((T, 3)), ["a", "b", "c"], "measured", valid=valid, position_cov_mm2=cov_t)
    write_shape_set(path, sh, Provenance.for_inputs("reconstruct", "test: 1", path, []))


def test_shape_set_errors_have_its_per_point_covariance(tmp_path):
    """A shape set with random per-point covariances over frames (one frame invalid, with a wild covariance that must
    not count): the model is the valid frames' mean, points independent; the draws have it (≤ 5 standard errors)."""
    from mricath_cli.config import ControlConfig, load_config
    from mricath_cli.stages.control import build_catheter, shape_noise

    rng = np.random.default_rng(7)
    T, S = 4, 5
    A = rng.normal(size=(T, S, 3, 3)) * 0.1
    cov_t = A @ np.swapaxes(A, 2, 3) + 1e-3 * np.eye(3)
    cov_t[2] *= 100.0
    valid = np.array([True, True, False, True])
    _write_shape_set(tmp_path / "shapes.h5", cov_t, np.linspace(0, 80.0, S), valid)
    cfg, _ = load_config(ControlConfig, "configs/control_prototype.yaml",
                         [f"measurement.shape={{shape_set: {tmp_path / 'shapes.h5'}}}", "measurement.noise_mm=0"])
    nominal = build_catheter(cfg.catheter)[0]
    noise, path = shape_noise(cfg, nominal, "test")
    assert path == tmp_path / "shapes.h5"
    mean = cov_t[valid].mean(axis=0)
    np.testing.assert_allclose(noise.cov, block_covariance(mean), rtol=1e-12)
    true_L = nominal.length_mm * cfg.plant.errors.length_scale
    np.testing.assert_allclose(noise.s_mm, np.linspace(0, true_L, S))
    n = 20000
    assert _within(_sample_cov(noise, n, 3), noise.cov, n) < 5.0


def test_the_loop_measures_the_shape_with_those_errors(tmp_path):
    """Control with measurement.shape (parametric, no tip noise), open loop at held currents: the measured tip minus
    the true tip over 400 frames has the tip point's covariance, and control.h5 keeps the shapes (checked)."""
    from mricath_cli.artifacts import Provenance, check_artifact, read_control, write_control
    from mricath_cli.config import ControlConfig, load_config
    from mricath_cli.stages.control import run_control

    shape = "{points: 6, iid_mm: 0.2, smooth_mm: 0.4, smooth_length_mm: 30, views: [{direction: [0, 1, 0], lateral_mm: 0.3}]}"
    cfg, _ = load_config(ControlConfig, "configs/control_prototype.yaml",
                         [f"measurement.shape={shape}", "measurement.noise_mm=0", "plant.base_motion=[]",
                          "plant.model.n=4", "timing.duration_s=40", "timing.dt_s=0.1", "plant.lag_tau_s=0",
                          "measurement.latency_s=0", "target.circle.period_s=1000000", "target.feedforward_points=4",
                          "output.open_loop=false", "thermal=null"])
    res = run_control(cfg)
    L = res.closed.loop
    assert L.measured_shape_mm.shape == (401, 6, 3)
    np.testing.assert_array_equal(L.measured_mm, L.measured_shape_mm[:, -1])
    err = L.measured_mm - L.true_tip_mm  # one frame per step here
    from mricath_cli.stages.control import build_catheter, shape_noise

    noise, _ = shape_noise(cfg, build_catheter(cfg.catheter)[0], "test")
    C, n = noise.point_cov(-1), err.shape[0]
    est = err.T @ err / n
    assert _within(est, C, n) < 5.0
    out = tmp_path / "control.h5"
    write_control(out, res, Provenance.for_inputs("control", "x: 1", out, []))
    assert check_artifact(out)[0] == "control"
    np.testing.assert_array_equal(read_control(out)["closed"]["frames/measured_shape_mm"], L.measured_shape_mm)


def test_control_refuses_shape_measurements_it_cannot_draw(tmp_path):
    """A shape set without covariances, a rod plant, a zero parametric error: exit 2, one line naming the field."""
    from conftest import run_cli

    s = np.linspace(0, 80.0, 4)
    _write_shape_set(tmp_path / "nocov.h5", np.full((2, 4, 3, 3), np.nan), s, np.array([True, True]))
    cases = ((f"measurement.shape={{shape_set: {tmp_path / 'nocov.h5'}}}", "position_cov_mm2"),
             ("measurement.shape={points: 5, iid_mm: 0.1}", "rod"),
             ("measurement.shape={points: 5}", "zero"))
    for shape, word in cases:
        extra = ["--set", "plant.model={type: rod}"] if word == "rod" else []
        p = run_cli("control", "configs/control_prototype.yaml", "-o", tmp_path / "x.h5", "--set", shape, *extra)
        assert p.returncode == 2 and word in p.stderr and "Traceback" not in p.stderr, (shape, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.h5").exists()
