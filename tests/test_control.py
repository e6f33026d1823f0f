"""Closed-loop control (issue 26): the controller's Jacobian, convergence, the analytic loops, mismatch, seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mricath_cli.bench._inverse_cases import random_catheter
from mricath_cli.physics.control import (ControllerOptions, DLSController, LinearTipModel, PRBTipModel,
                                         QuasiStaticPlant, Timing, delay_gain_limit, linear_tip_map, prb_tip_map,
                                         simulate_loop)
from mricath_cli.physics.inverse import prb_sensitivity
from mricath_cli.physics.prb import forward_kinematics, layout, solve_cases


_FRESH_INVERSE: list = []  # non-empty: every feed-forward inverse computed afresh (see below)


@pytest.fixture
def fresh_inverse():
    """Within the test, every feed-forward inverse is computed, none shared."""
    _FRESH_INVERSE.append(True)
    yield
    _FRESH_INVERSE.clear()


@pytest.fixture(scope="module", autouse=True)
def _one_feedforward_inverse_per_input():
    """The stage's feed-forward inverse (``solve_tip_path`` of the controller's PRB model at the knots) computed once
    per exact input in this module: most runs here invert the same prototype circle with the same model. Keyed by
    the forward model's numbers, the catheter, the knots, the basis and the options (pickled); a copy is returned.
    What the tests check of the inverse (the actuate comparison, reached knots) sees the same numbers; the seed test
    turns it off (``_FRESH_INVERSE``): there each run must invert again, so that it would see an inverse that is not
    reproducible."""
    import copy
    import pickle

    import mricath_cli.stages.control as stage
    from mricath_cli.physics.inverse import PRBForward

    real, memo = stage.solve_tip_path, {}

    def solve_tip_path(fwd, knots, basis=None, **kw):
        if type(fwd) is not PRBForward or _FRESH_INVERSE:
            return real(fwd, knots, basis, **kw)
        key = pickle.dumps((fwd.model.lengths_mm, fwd.model.stiffness_nmm_per_rad, fwd.model.name, fwd.catheter,
                            fwd.wrenches, fwd.options, np.asarray(knots), None if basis is None else np.asarray(basis),
                            sorted(kw.items())))
        if key not in memo:
            memo[key] = real(fwd, knots, basis, **kw)
        return copy.deepcopy(memo[key])

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stage, "solve_tip_path", solve_tip_path)
        yield


def _reachable_target(rng, cath, model, umax=0.15):
    """A tip reached by construction: currents ramped from zero to a random u (warm-started equilibria)."""
    u = rng.uniform(-umax, umax, cath.n_coils)
    res = solve_cases(model, cath, np.linspace(0, 1, 11)[1:, None] * u, warm_start=True)
    assert res.converged.all()
    x, _ = forward_kinematics(model, res.theta[-1:], [cath.length_mm])
    return x[0, 0], u, res.theta[-1]


@pytest.mark.parametrize("seed", range(6))
def test_compiled_dxdu_matches_the_implicit_derivative(seed):
    """The controller's compiled dx/du = the numpy implicit derivative (physics/inverse) on random catheters."""
    rng = np.random.default_rng(100 + seed)
    cath = random_catheter(rng)
    model = layout(cath, int(rng.integers(2, 7)), ["uniform", "centered"][seed % 2])
    _, u, _ = _reachable_target(rng, cath, model)
    x, J, th, ok = PRBTipModel(model, cath).solve(u, None)
    assert ok
    ref = prb_sensitivity(model, cath, th[None], u[None])
    np.testing.assert_allclose(x, ref.tip_mm[0], atol=1e-10)
    np.testing.assert_allclose(J, ref.dtip_du[0], atol=1e-9 * np.abs(ref.dtip_du).max())


@pytest.mark.parametrize("seed", range(8))
def test_perfect_model_converges_to_every_reachable_target(seed):
    """Perfect model, no noise, no latency, quasi-static plant: the true tip converges to a reachable target."""
    rng = np.random.default_rng(seed)
    cath = random_catheter(rng)
    model = layout(cath, int(rng.integers(2, 6)), "uniform")
    target, _, _ = _reachable_target(rng, cath, model)
    plant = QuasiStaticPlant(prb_tip_map(model, cath), cath.n_coils, model.name)
    ctl = DLSController(PRBTipModel(model, cath), ControllerOptions(gain=0.5, damping=1e-6, max_current_a=0.5))
    res = simulate_loop(plant, lambda t: target, Timing(20.0, 0.1, 10.0), controller=ctl)
    err = np.linalg.norm(res.true_tip_mm - target, axis=1)
    assert err[0] > 1e-3  # it had to move
    assert err[-1] < 1e-6, f"not converged: {err[0]:.3g} → {err[-1]:.3g} mm"


@pytest.mark.parametrize("seed", range(5))
def test_linear_plant_error_decays_as_one_minus_k_to_the_k(seed):
    """x = x0 + A u, the same A as the model, no latency: e_k = (1 − K)^k e_0 at every frame."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) * 20 + np.eye(3) * 60
    K = float(rng.uniform(0.05, 1.9))
    x0, target = rng.normal(size=3), rng.normal(size=3) * 5
    plant = QuasiStaticPlant(linear_tip_map(A, x0), 3, "linear")
    ctl = DLSController(LinearTipModel(A, x0), ControllerOptions(gain=K, damping=0.0, max_current_a=1e9))
    res = simulate_loop(plant, lambda t: target, Timing(0.3, 0.01, 100.0), controller=ctl)
    e = target - res.measured_mm
    k = np.arange(len(e))
    np.testing.assert_allclose(e, (1 - K) ** k[:, None] * e[0], atol=1e-9 * np.abs(e[0]).max())


def _grows(K, d, c, frames=300):
    """True when the loop with gain K, latency d frames and plant/model gain ratio c diverges."""
    A = np.eye(3) * 40.0
    plant = QuasiStaticPlant(linear_tip_map(c * A), 3, "linear")
    ctl = DLSController(LinearTipModel(A), ControllerOptions(gain=K, damping=0.0, max_current_a=1e12))
    res = simulate_loop(plant, lambda t: np.array([1.0, 0.0, 0.0]), Timing(frames * 0.01, 0.01, 100.0, d * 0.01),
                        controller=ctl, linearize=False)
    e = np.abs(1.0 - res.measured_mm[:, 0])
    return e[-30:].max() > e[:30].max()


@pytest.mark.parametrize("d", [0, 1, 2, 3, 5])
def test_stability_boundary_vs_latency_matches_the_closed_form(d):
    """The gain where the simulated loop starts to diverge, found by bisection, is 2 sin(π/(2(2d+1))) / c, and
    the closed form agrees with the roots of z^{d+1} − z^d + K."""
    c = float(np.random.default_rng(d).uniform(0.6, 1.6))  # the plant's gain over the model's
    lo, hi = 0.01, 2.5 / c
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _grows(mid, d, c) else (mid, hi)
    k_sim = 0.5 * (lo + hi) * c
    assert k_sim == pytest.approx(delay_gain_limit(d), rel=0.02)
    for k, stable in ((0.98 * delay_gain_limit(d), True), (1.02 * delay_gain_limit(d), False)):
        poly = np.zeros(d + 2)
        poly[0], poly[1] = 1.0, -1.0
        poly[-1] += k
        assert (np.abs(np.roots(poly)).max() < 1.0) == stable
        # the loop's own linearization (plant dx/du by differences, the controller's gain matrix) says the same
        A = np.eye(3) * 40.0
        plant = QuasiStaticPlant(linear_tip_map(c * A), 3, "linear")
        ctl = DLSController(LinearTipModel(A), ControllerOptions(gain=k / c, damping=0.0, max_current_a=1e12))
        res = simulate_loop(plant, lambda t: np.ones(3), Timing(0.05, 0.01, 100.0, d * 0.01), controller=ctl)
        assert np.all((res.spectral_radius < 1.0) == stable)


def test_linearized_radius_with_a_lag_matches_the_simulated_decay():
    """With a first-order lag on the plant, the simulated error's decay rate per frame equals the spectral radius of
    (z − 1)(z − a) z^d + K(1 − a) z (the lag exactly discretized over the frame: a = e^{−T/τ})."""
    from mricath_cli.physics.control import spectral_radius

    A = np.eye(3) * 30.0
    for K, d, tau in ((0.2, 0, 0.05), (0.15, 1, 0.08), (0.3, 2, 0.02), (0.9, 0, 0.1)):
        plant = QuasiStaticPlant(linear_tip_map(A), 3, "linear", tau_s=tau)
        ctl = DLSController(LinearTipModel(A), ControllerOptions(gain=K, damping=0.0, max_current_a=1e12))
        res = simulate_loop(plant, lambda t: np.array([1.0, 0.0, 0.0]), Timing(4.0, 0.001, 10.0, d * 0.1),
                            controller=ctl, linearize=False)
        e = np.abs(1.0 - res.measured_mm[:, 0])
        k0, k1 = 6, 6 + int(np.flatnonzero(e[6:] > 1e-11 * e.max()).max()) - 8  # the envelope, above round-off
        rate = (e[k1:k1 + 8].max() / e[k0:k0 + 8].max()) ** (1.0 / (k1 - k0))
        rho = spectral_radius(np.array([1.0]), K, d, float(np.exp(-0.1 / tau)))
        assert rate == pytest.approx(rho, rel=0.03), (K, d, tau)


def _prototype(tmp_path, *sets):
    from mricath_cli.config import ControlConfig, load_config

    from pathlib import Path

    cfg, _ = load_config(ControlConfig, Path("configs/control_prototype.yaml"), list(sets))
    return cfg


def test_closed_loop_beats_open_loop_on_the_prototype_circle(tmp_path):
    """Model mismatch (3R controller, 10R true catheter with E, G, geometry, coil-tilt and B0 errors), 10 Hz imaging,
    100 ms latency, noise: the closed loop's RMS tracking error on the circle is well below the open loop's (the
    feed-forward currents alone) on the same plant; with the heartbeat and breathing on the base too it still wins."""
    from mricath_cli.stages.control import run_control

    res = run_control(_prototype(tmp_path, "timing.duration_s=10", "plant.base_motion=[]"))
    c, o = res.closed.metrics, res.open.metrics
    assert c.status == "tracking" and c.spectral_radius_max < 1
    assert res.improvement > 2.0, f"closed {c.rms_error_mm:.3g} mm vs open {o.rms_error_mm:.3g} mm"
    beat = run_control(_prototype(tmp_path, "timing.duration_s=10"))
    assert beat.improvement > 1.0, f"closed {beat.closed.metrics.rms_error_mm:.3g} vs open {beat.open.metrics.rms_error_mm:.3g}"


def test_closed_loop_without_heartbeat_removes_the_model_error(tmp_path):
    """Without base motion or noise, the closed loop's error on a held target falls well below the open loop's:
    what is left of the open loop's error is the model mismatch itself."""
    from mricath_cli.stages.control import run_control

    cfg = _prototype(tmp_path, "plant.base_motion=[]", "measurement.noise_mm=0", "timing.duration_s=6",
                     "target.circle.period_s=1000", "metrics.from_s=4")
    res = run_control(cfg)
    assert res.open.metrics.rms_error_mm > 1.0
    assert res.closed.metrics.rms_error_mm < 0.1 * res.open.metrics.rms_error_mm


def test_same_seed_same_result(tmp_path, fresh_inverse):
    from mricath_cli.stages.control import run_control

    sets = ("timing.duration_s=2", "output.open_loop=false", "metrics.from_s=1")
    a = run_control(_prototype(tmp_path, *sets))
    b = run_control(_prototype(tmp_path, *sets))
    c = run_control(_prototype(tmp_path, *sets, "measurement.seed=2"))
    for k in ("true_tip_mm", "measured_mm", "currents_a", "command_a"):
        np.testing.assert_array_equal(getattr(a.closed.loop, k), getattr(b.closed.loop, k))
    assert not np.array_equal(a.closed.loop.measured_mm, c.closed.loop.measured_mm)


# --- the command ----------------------------------------------------------------------------------------------
_CLI_GROUP = pytest.mark.xdist_group("control_cli")  # the command's runs below, each made once for its readers


@pytest.fixture(scope="module")
def command_run(tmp_path_factory):
    """``mricath control`` on configs/control_prototype.yaml (3 s, 12 feed-forward points), with the open loop and
    the figures: (artifact path, the completed command). Read-only for its tests."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("control_cli") / "control.h5"
    return out, run_cli("control", "configs/control_prototype.yaml", "-o", out, "--set", "timing.duration_s=3",
                        "--json", "--set", "target.feedforward_points=12")


@_CLI_GROUP
def test_control_command_writes_a_checked_artifact_and_figures(command_run):
    from mricath_cli.artifacts import check_artifact, read_control

    out, p = command_run
    assert p.returncode == 0, p.stderr
    assert check_artifact(out)[0] == "control"
    d = read_control(out)
    assert set(d["metrics"]) == {"closed", "open"}
    assert d["closed"]["true_tip_mm"].shape == (301, 3) and d["closed"]["frames/measured_mm"].shape == (31, 3)
    import json

    js = json.loads(p.stdout)["summary"]
    assert js["closed_rms_error_mm"] == pytest.approx(d["metrics"]["closed"]["rms_error_mm"])
    for f in ("tracking", "error", "currents"):
        assert (out.parent / f"control_{f}.png").stat().st_size > 1000


def test_control_refuses_a_latency_off_the_clock_and_flags_an_unstable_loop(tmp_path):
    from conftest import run_cli

    p = run_cli("control", "configs/control_prototype.yaml", "-o", tmp_path / "w.h5", "--set", "timing.duration_s=2")
    assert p.returncode == 2 and "from_s" in p.stderr and not (tmp_path / "w.h5").exists()  # no evaluation window
    p = run_cli("control", "configs/control_prototype.yaml", "-o", tmp_path / "a.h5", "--set", "measurement.latency_s=0.105")
    assert p.returncode == 2 and "latency_s" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "a.h5").exists()
    p = run_cli("control", "configs/control_prototype.yaml", "-o", tmp_path / "b.h5", "--strict", "--set",
                "controller.gain=2.5", "--set", "timing.duration_s=4", "--set", "output.figures=false",
                "--set", "output.open_loop=false", "--set", "metrics.from_s=1", "--set", "target.feedforward_points=12")
    assert p.returncode == 3, p.stdout + p.stderr
    assert "unstable" in p.stdout + p.stderr


def test_gain_limit_by_bisection_matches_the_closed_forms():
    from mricath_cli.physics.control import gain_limit

    for d in range(5):
        assert gain_limit(d) == pytest.approx(delay_gain_limit(d), rel=1e-9)
        assert gain_limit(d, 0.0, 2.0) == pytest.approx(delay_gain_limit(d) / 2.0, rel=1e-9)
    for a in (0.1, 0.5, 0.8):  # d = 0 with the lag: z² − (1 + a − K(1 − a)) z + a, a real root leaves through −1
        assert gain_limit(0, a) == pytest.approx(2 * (1 + a) / (1 - a), rel=1e-9)


@pytest.mark.parametrize("K", [0.3, 1.0, 1.5, 1.8])
def test_overshoot_and_settling_time_of_the_linear_loop(K):
    """e_k = (1 − K)^k e_0: the overshoot is max(0, K − 1) (the first swing past the target) and the error stays
    below tol from the first frame with |1 − K|^k |e_0| ≤ tol."""
    from mricath_cli.physics.control import loop_metrics

    A = np.diag([50.0, 40.0, 30.0])
    target = np.array([2.0, -1.0, 0.5])
    plant = QuasiStaticPlant(linear_tip_map(A), 3, "linear")
    ctl = DLSController(LinearTipModel(A), ControllerOptions(gain=K, damping=0.0, max_current_a=1e9))
    res = simulate_loop(plant, lambda t: target, Timing(2.0, 0.01, 100.0), controller=ctl)
    tol = 1e-3
    m = loop_metrics(res, np.eye(3), 0.0, tol, static=True)
    assert m.overshoot_pct == pytest.approx(100 * max(0.0, K - 1.0), abs=1e-6)
    e0 = float(np.linalg.norm(target))
    k = 1 if K == 1.0 else int(np.ceil(np.log(tol / e0) / np.log(abs(1 - K))))
    assert m.settling_time_s == pytest.approx(0.01 * k, abs=1e-9)
    assert m.status == "settled"


def test_rod_plant_carries_the_true_catheters_intrinsic_curvature(tmp_path):
    """The rod plant bends with the intrinsic curvature of the true catheter (zero currents: κ_x L²/2 sideways to first
    order) and the loop on it runs and reports its status."""
    from mricath_cli.stages.control import build_plant, run_control
    from mricath_cli.models.inputs import build_catheter

    k = 2e-4
    cfg = _prototype(tmp_path, "plant.model={type: rod}", f"plant.errors.intrinsic_curvature_per_mm=[{k}, 0, 0]",
                     "plant.base_motion=[]", "plant.tip_force.force_n=[0, 0, 0]", "plant.errors.coil_tilt_rad=0",
                     "timing.duration_s=1", "timing.dt_s=0.05", "output.figures=false", "output.open_loop=false",
                     "metrics.from_s=0.5")
    nominal = build_catheter(cfg.catheter)[0]
    straight = build_plant(cfg.model_copy(update={"plant": cfg.plant.model_copy(update={"errors": cfg.plant.errors.model_copy(
        update={"intrinsic_curvature_per_mm": (0.0, 0.0, 0.0)})})}), nominal, "t")[1].step(0.0, 0.05, np.zeros(3)).tip_mm
    bent = build_plant(cfg, nominal, "t")[1].step(0.0, 0.05, np.zeros(3)).tip_mm
    L = nominal.length_mm * cfg.plant.errors.length_scale
    assert abs(abs(bent[1] - straight[1]) - k * L * L / 2) < 0.15 * k * L * L / 2  # κ_x bends about x: the tip moves in y
    res = run_control(cfg)
    assert res.closed.metrics.status in ("tracking", "unstable") and res.plant_label == "rod"


@_CLI_GROUP
def test_report_shows_the_control_run_and_the_study(tmp_path, command_run):
    """The report of a control run (the command's run above, copied here with its figures) and a study table."""
    import shutil

    from conftest import run_cli
    from mricath_cli.studies.control_map import main as study

    out, p = command_run
    assert p.returncode == 0, p.stderr
    for f in [out] + sorted(out.parent.glob("control_*.png")):
        shutil.copy(f, tmp_path / f.name)
    import csv

    rows = [{"error_level": 0.0, "latency_s": "nan", "gain": "nan", "loop": "open", "rms_error_mm": 2.0, "status": "tracking"},
            {"error_level": 0.0, "latency_s": 0.1, "gain": 0.2, "loop": "closed", "rms_error_mm": 1.0, "status": "tracking"},
            {"error_level": 0.0, "latency_s": 0.1, "gain": 0.5, "loop": "closed", "rms_error_mm": 0.5, "status": "unstable"}]
    with open(tmp_path / "control_study.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (tmp_path / "r.yaml").write_text("title: t\ncontrol: control.h5\ncontrol_study: control_study.csv\n")
    p = run_cli("report", tmp_path / "r.yaml", "-o", tmp_path / "report.md")
    assert p.returncode == 0, p.stderr
    md = (tmp_path / "report.md").read_text()
    assert "Closed-loop control" in md and "control_error.png" in md
    assert "| ×0 | 100 | 0.2 | 1.000 | 2.000 |" in md  # the unstable gain 0.5 is not the best
    (tmp_path / "control_study.csv").write_text("a,b\n1,2\n")
    p = run_cli("report", tmp_path / "r.yaml", "-o", tmp_path / "report2.md")
    assert p.returncode == 2 and "control_study.csv" in p.stderr
    assert callable(study)


def test_control_runs_under_sweep(tmp_path):
    from conftest import run_cli

    (tmp_path / "s.yaml").write_text(
        f"stage: control\nbase: {Path('configs/control_prototype.yaml').resolve()}\n"
        "parameters:\n  - {path: controller.gain, values: [0.2, 2.5]}\ndesign: {kind: grid}\n"
        "fixed: ['output.figures=false', 'timing.duration_s=3', 'output.open_loop=false', 'metrics.from_s=1', "
        "'target.feedforward_points=12']\n"
        "collect:\n  - {name: rms, dataset: metrics/values, index: [0, 0]}\n")
    p = run_cli("sweep", tmp_path / "s.yaml", "-o", tmp_path / "sw", "--scheduler", "serial")
    out = (tmp_path / "sw" / "sweep.csv").read_text()
    assert "rms" in out and p.returncode in (0, 4), p.stdout + p.stderr
    assert "flagged" in out  # the gain 2.5 loop is unstable: a flagged point


def test_feedforward_from_actuate_is_the_same_inverse(tmp_path):
    """actuate.h5's currents for the same circle and model give the same feed-forward as the inverse done in control;
    an actuate.h5 of other targets is refused (exit 2 naming the field)."""
    from conftest import run_cli
    from mricath_cli.errors import InputError
    from mricath_cli.stages.control import run_control

    cfg = tmp_path / "act.yaml"
    cfg.write_text(f"catheter: {Path('configs/catheter.yaml').resolve()}\nmodel: {{type: prb, n: 3}}\n"
                   "path:\n  circle: {center_mm: [0.0, 25.0, 97.4], radius_mm: 6.0, normal: [0, 0, 1], n_points: 12}\n"
                   "  match: in_plane\nsolver: {max_current_a: 0.3}\noutput: {currents_csv: false, figures: false, replay: false}\n")
    p = run_cli("actuate", cfg, "-o", tmp_path / "act.h5")
    assert p.returncode == 0, p.stderr
    sets = ["timing.duration_s=1", "target.feedforward_points=12", "output.open_loop=false", "metrics.from_s=0.5"]
    a = run_control(_prototype(tmp_path, *sets))
    b = run_control(_prototype(tmp_path, *sets, f"controller.feedforward_actuate={tmp_path / 'act.h5'}"))
    np.testing.assert_allclose(b.ff_knots_a, a.ff_knots_a, atol=1e-9)
    np.testing.assert_allclose(b.closed.loop.true_tip_mm, a.closed.loop.true_tip_mm, atol=1e-6)
    with pytest.raises(InputError, match="feedforward_actuate"):
        run_control(_prototype(tmp_path, "timing.duration_s=1", "metrics.from_s=0.5",
                               f"controller.feedforward_actuate={tmp_path / 'act.h5'}"))


@pytest.mark.parametrize("seed", range(3))
def test_broyden_learns_the_plants_jacobian_on_a_linear_plant(seed):
    """Noise-free measurements of a linear plant whose dx/du is the model's times (I + E): over a sequence of steps
    the Broyden-corrected Jacobian moves toward the plant's, and the settled error is the same (exact targets)."""
    rng = np.random.default_rng(seed)
    Jm = rng.normal(size=(3, 3)) * 10 + np.eye(3) * 40
    Jp = Jm @ (np.eye(3) + 0.25 * rng.normal(size=(3, 3)) / np.sqrt(3))
    X = rng.normal(size=(8, 3)) * 3
    plant = QuasiStaticPlant(linear_tip_map(Jp), 3, "linear")
    ctl = DLSController(LinearTipModel(Jm), ControllerOptions(gain=0.5, damping=0.0, max_current_a=1e9, broyden=True,
                                                              broyden_min_step_a=1e-3, broyden_max_ratio=2.0))
    res = simulate_loop(plant, lambda t: X[min(int(t / 0.5), 7)], Timing(4.0, 0.01, 100.0), controller=ctl)
    assert np.linalg.norm(Jm + ctl._D - Jp) < 0.5 * np.linalg.norm(Jm - Jp)
    assert np.linalg.norm(res.true_tip_mm[-1] - X[7]) < 1e-6


@pytest.mark.parametrize("seed", range(3))
def test_true_catheter_applies_each_error(seed):
    """E, G, length and diameter scales, the coil tilt and the B0 error land where they should (random catheters)."""
    from mricath_cli.physics.control.truth import true_catheter

    rng = np.random.default_rng(seed)
    cath = random_catheter(rng, segmented=False)
    sE, sG, sL, sD, tilt, sB, tB = rng.uniform(0.8, 1.2, 5).tolist() + [float(rng.uniform(0.02, 0.2)),
                                                                         float(rng.uniform(-0.2, 0.2))]
    axis = rng.normal(size=3)
    t = true_catheter(cath, sE, sG, sL, sD, tilt, axis, sB, tB, (0.0, 0.0, 1.0))
    assert t.tube.bending_rigidity_nmm2 == pytest.approx(cath.tube.bending_rigidity_nmm2 * sE * sD ** 4, rel=1e-12)
    assert t.tube.torsional_rigidity_nmm2 == pytest.approx(cath.tube.torsional_rigidity_nmm2 * sG * sD ** 4, rel=1e-12)
    assert t.length_mm == pytest.approx(cath.length_mm * sL)
    assert t.coil_sets[-1].s_mm == pytest.approx(cath.coil_sets[-1].s_mm * sL)
    for c0, c1 in zip(cath.coil_sets[0].coils, t.coil_sets[0].coils):
        a0, a1 = np.asarray(c0.axis_body) / np.linalg.norm(c0.axis_body), np.asarray(c1.axis_body)
        n = axis / np.linalg.norm(axis)
        p0, p1 = a0 - n * (a0 @ n), a1 - n * (a1 @ n)  # the components ⟂ the tilt axis turn by the tilt
        if np.linalg.norm(p0) > 1e-3:
            ang = np.arctan2(np.cross(p0, p1) @ n, p0 @ p1)
            assert ang == pytest.approx(tilt, abs=1e-9)
    assert np.linalg.norm(t.b0) == pytest.approx(np.linalg.norm(cath.b0) * sB)
    b0, b1 = cath.b0[:2], t.b0[:2]
    assert np.arctan2(b0[0] * b1[1] - b0[1] * b1[0], b0 @ b1) == pytest.approx(tB, abs=1e-9)
    assert t.b0[2] == pytest.approx(cath.b0[2] * sB)


def test_dynamic_plant_settles_on_the_quasi_static_equilibrium(tmp_path):
    """The dynamic PRB plant (issue 25) under held currents, no base motion: its tip settles on the quasi-static plant's
    equilibrium (the static limit: within 1 % of the deflection after 12 s of ringing down), and a closed loop on it
    runs."""
    from mricath_cli.models.inputs import build_catheter
    from mricath_cli.stages.control import build_plant, run_control

    cfg = _prototype(tmp_path, "plant.base_motion=[]", "plant.tip_force.force_n=[0, 0, 0]")
    dyn = load_dynamic(tmp_path, "plant.base_motion=[]", "plant.tip_force.force_n=[0, 0, 0]")
    nominal = build_catheter(cfg.catheter)[0]
    qs = build_plant(cfg.model_copy(update={"plant": cfg.plant.model_copy(update={"lag_tau_s": 0.0})}), nominal, "t")[1]
    dp = build_plant(dyn, nominal, "t")[1]
    u = np.array([0.04, -0.03, 0.05])
    x_qs = qs.step(0.0, 0.05, u).tip_mm
    for k in range(1, 241):  # 12 s: the first mode (≈ 0.5 Hz in water) rings down
        x_dyn = dp.step(0.05 * k, 0.05, u).tip_mm
    assert np.linalg.norm(x_dyn - x_qs) < 0.01 * np.linalg.norm(x_qs - qs.step(0.0, 0.05, 0 * u).tip_mm)
    res = run_control(load_dynamic(tmp_path, "timing.duration_s=2", "output.open_loop=false",
                                   "target.feedforward_points=12", "metrics.from_s=1"))
    assert res.closed.metrics.status in ("tracking", "unstable") and res.closed.loop.plant_ok.all()


def load_dynamic(tmp_path, *sets):
    from mricath_cli.config import ControlConfig, load_config

    return load_config(ControlConfig, Path("configs/control_prototype_dynamic.yaml"), list(sets))[0]


@pytest.fixture(scope="module")
def heating_run(tmp_path_factory):
    """The prototype control config with a thermal section (2 s, no figures, no open loop) and its command's run:
    (config dict, artifact path, the completed command), the same for both limits below. Read-only."""
    import yaml

    from conftest import run_cli

    base = yaml.safe_load(Path("configs/control_prototype.yaml").read_text())
    base["catheter"] = str(Path("configs/catheter.yaml").resolve())
    base["thermal"] = {"environment": "still_water", "ambient_c": 20.0, "wire_gauge_awg": 38}
    base["timing"]["duration_s"] = 2.0
    base["metrics"]["from_s"] = 1.0
    base["output"] = {**base.get("output", {}), "figures": False, "open_loop": False}
    base["target"]["feedforward_points"] = 12
    d = tmp_path_factory.mktemp("heating")
    (d / "c.yaml").write_text(yaml.safe_dump(base))
    return base, d / "a.h5", run_cli("control", d / "c.yaml", "-o", d / "a.h5", "--json")


@pytest.mark.xdist_group("control_heating")
@pytest.mark.parametrize("limit_frac", [None, 0.5])
def test_control_reports_the_heating_of_its_currents_and_flags_steps_over_a_power_limit(tmp_path, limit_frac,
                                                                                        heating_run):
    """Issue 27 in control: thermal/ holds I²R of the closed loop's currents at every step (checked against
    Σ R_k I_k² from the artifact's own resistances and currents), and with max_power_w below the peak the steps
    over it, exactly those, are flagged (--strict exits 3)."""
    import copy
    import json
    import shutil

    import yaml

    from conftest import run_cli
    from mricath_cli.artifacts import check_artifact, open_artifact

    base, shared, p = heating_run
    base = copy.deepcopy(base)
    cfg = tmp_path / "c.yaml"
    out = tmp_path / "a.h5"
    assert p.returncode == 0, p.stderr
    shutil.copy(shared, out)
    check_artifact(out)
    with open_artifact(out, "control") as art:
        P, R, U = art.read("thermal/power_w"), art.read("thermal/resistance_ohm"), art.read("closed/currents_a")
        tr = art.read("thermal/transient_rise_k")
    assert P.shape == (U.shape[0], 1) and np.allclose(P[:, 0], (U ** 2 * R).sum(1), rtol=1e-12)
    assert np.all(np.diff(tr[:, 0])[np.diff(P[:, 0]) > 0][:5] >= -1e-12)  # the transient rises while the power does
    js = json.loads(p.stdout)["summary"]["thermal"]
    assert js["max_power_w"][0] == pytest.approx(P.max())
    (tmp_path / "r.yaml").write_text("title: t\ncontrol: a.h5\n")
    rp = run_cli("report", tmp_path / "r.yaml", "-o", tmp_path / "report.md")
    assert rp.returncode == 0, rp.stderr
    assert f"Coil heating of the closed loop: max I²R {P.max():.3g} W" in (tmp_path / "report.md").read_text()
    if limit_frac is None:
        return
    lim = float(limit_frac * P.max())
    base["thermal"]["max_power_w"] = lim
    cfg.write_text(yaml.safe_dump(base))
    p = run_cli("control", cfg, "-o", tmp_path / "b.h5", "--json", "--strict")
    assert p.returncode == 3, p.stderr
    with open_artifact(tmp_path / "b.h5", "control") as art:
        flagged, Pb = art.read("thermal/flagged"), art.read("thermal/power_w")[:, 0]
    assert np.array_equal(flagged, Pb > lim) and flagged.any()
    assert "over a thermal limit" in p.stderr
