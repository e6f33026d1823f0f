"""Force regulation at tip contact (issue 26): convergence on generated contact cases, the scalar-gain decay, the
delay boundary, closed against open loop under mismatch, and the flags (lost contact, unstable state, force limit)."""

from __future__ import annotations

import numpy as np
import pytest

from mricath_cli.bench._inverse_cases import contact_case
from mricath_cli.models.control_contact import (PRBContactModel, contact_feedforward, contact_reading,
                                                lateral_stiffness_n_per_mm, prb_contact_map)
from mricath_cli.physics.contact import tangent_basis
from mricath_cli.physics.control import ControllerOptions, Disturbances, Sine, Timing, delay_gain_limit
from mricath_cli.physics.control.force import (ContactPlant, ContactReading, ForceController, ForceTarget,
                                               LinearContactModel, simulate_force_loop)
from mricath_cli.physics.control.force_metrics import (LOST_CONTACT, OVER_FORCE, SETTLED, UNSTABLE, UNSTABLE_CONTACT,
                                                       force_metrics)
from mricath_cli.physics.control.truth import true_catheter
from mricath_cli.physics.prb import layout


def _case(seed, true=None):
    """A generated contact case (targets reached by forward contact solves) and its plant / model parts."""
    c = contact_case(seed, n_points=2)
    nu = c.surface.normal_at(c.points_mm[-1])
    return c, tangent_basis(nu)[0], 1.0 / lateral_stiffness_n_per_mm(c.catheter)


@pytest.mark.parametrize("seed,match_tangent", [(0, True), (1, False), (2, True), (3, False)])
def test_force_loop_converges_to_a_reachable_target_force(seed, match_tangent):
    """Perfect model, no noise or latency, quasi-static contact plant: the true force converges to a force reached by a
    forward contact solve (and the tip to its position along a tangent), in a stable active contact."""
    c, tg, w = _case(seed)
    plant = ContactPlant(prb_contact_map(c.model, c.catheter, c.surface), c.catheter.n_coils, "plant")
    ctl = ForceController(PRBContactModel(c.model, c.catheter, c.surface),
                          ControllerOptions(gain=0.6, damping=1e-8, max_current_a=c.max_current_a), w,
                          tg if match_tangent else None)
    F, p = float(c.force_n[-1]), c.points_mm[-1]
    res = simulate_force_loop(plant, ForceTarget(np.array([F]), p[None], np.array([5.0])), Timing(1.5, 0.05, 20.0),
                              controller=ctl)
    assert abs(res.force_n[0] - F) > 1e-3 * F  # it had to move
    assert abs(res.force_n[-1] - F) <= 1e-7 * F, f"{res.force_n[-1]} N against {F} N"
    if match_tangent:
        assert abs(tg @ (res.true_tip_mm[-1] - p)) < 1e-6
    m = force_metrics(res, 1.0, 1e-3 * F, 10 * F, tg if match_tangent else None)
    assert res.active[-5:].all() and res.stable[-5:].all()
    assert m.status == SETTLED, m.reason


def _surface_variant(c, kind):
    """The generated case's plane made compliant (0.05 N/mm) or replaced by a sphere touching it at the same point
    (radius 40 mm, the catheter outside); the target is the forward contact solve along the construction's ramp."""
    from dataclasses import replace

    from mricath_cli.physics.contact import Surface

    q, nu = np.asarray(c.surface.point_mm, float), np.asarray(c.surface.normal, float)
    surf = (replace(c.surface, stiffness_n_per_mm=0.05) if kind == "compliant" else
            Surface("sphere", tuple(q - 40.0 * nu), radius_mm=40.0, inside=False))
    th, m = None, c.model.broadcast(1)
    for f in np.linspace(0, 1, 13)[1:]:
        rd, th = contact_reading(m, c.catheter, surf, f * c.truth_currents_a[-1], np.zeros(3), th, None)
    assert rd.ok and rd.active and rd.stable and not rd.body_contact
    return surf, rd


@pytest.mark.parametrize("seed,kind", [(1, "compliant"), (3, "sphere"), (4, "compliant"), (5, "sphere")])
def test_force_loop_converges_on_compliant_and_curved_surfaces(seed, kind):
    """The same convergence on a compliant plane and on a sphere (its normal and tangent change along the surface),
    the tip matched along the tangent at the target."""
    c, _, w = _case(seed)
    surf, rd = _surface_variant(c, kind)
    F, p = rd.force_n, rd.tip_mm
    tg = tangent_basis(surf.normal_at(p))[1]
    plant = ContactPlant(prb_contact_map(c.model, c.catheter, surf), c.catheter.n_coils, "plant")
    ctl = ForceController(PRBContactModel(c.model, c.catheter, surf),
                          ControllerOptions(gain=0.6, damping=1e-8, max_current_a=c.max_current_a), w, tg)
    res = simulate_force_loop(plant, ForceTarget(np.array([F]), p[None], np.array([5.0])), Timing(3.0, 0.05, 20.0),
                              controller=ctl)  # from zero currents: some cases first reach the surface after ~1 s
    assert abs(res.force_n[-1] - F) <= 1e-6 * F, f"{res.force_n[-1]} N against {F} N"
    assert abs(tg @ (res.true_tip_mm[-1] - p)) < 1e-6
    assert res.active[-5:].all() and res.stable[-5:].all()


@pytest.mark.parametrize("K", [0.3, 0.8, 1.4])
def test_linear_contact_force_error_decays_as_one_minus_k_to_the_k(K):
    """λ = λ0 + a·u for plant and model, no delay: the force error is (1 − K)^k e_0 at every frame."""
    rng = np.random.default_rng(int(10 * K))
    a = rng.normal(size=4) * 0.05
    lin = LinearContactModel(a, 0.02)
    plant = ContactPlant(lin.contact_map(), 4, "linear")
    ctl = ForceController(lin, ControllerOptions(gain=K, damping=0.0, max_current_a=10.0), 7.0)
    res = simulate_force_loop(plant, ForceTarget(np.array([0.05]), np.zeros((1, 3)), np.array([9.0])),
                              Timing(1.0, 0.05, 20.0), controller=ctl)
    e = 0.05 - res.force_n
    k = np.arange(e.size)
    np.testing.assert_allclose(e, e[0] * (1 - K) ** k, atol=1e-15, rtol=1e-9)


@pytest.mark.parametrize("d", [1, 2])
def test_force_loop_stability_boundary_against_latency(d):
    """d frames of latency: the linear force loop is stable just below K = 2 sin(π/(2(2d+1))) and unstable above."""
    lin = LinearContactModel([0.03, -0.02], 100.0)  # far from opening: the loop stays linear
    out = []
    for K in (0.95 * delay_gain_limit(d), 1.05 * delay_gain_limit(d)):
        plant = ContactPlant(lin.contact_map(), 2, "linear")
        ctl = ForceController(lin, ControllerOptions(gain=K, damping=0.0, max_current_a=1e6), 1.0)
        res = simulate_force_loop(plant, ForceTarget(np.array([100.05]), np.zeros((1, 3)), np.array([99.0])),
                                  Timing(60.0, 0.1, 10.0, latency_s=0.1 * d), controller=ctl)
        e = np.abs(100.05 - res.force_n)
        out.append(e[-50:].max() / e[:50].max())
    assert out[0] < 0.5 and out[1] > 2.0, out


def _mismatch_case(seed):
    """The true catheter (E × 1.25, coils tilted 0.08 rad, |B0| × 0.95) presses under the generator's currents: its
    force and tip are the target (reachable on the plant by construction); the model is the nominal catheter."""
    c, tg, w = _case(seed)
    n = c.model.n_joints
    true = true_catheter(c.catheter, youngs_scale=1.25, coil_tilt_rad=0.08, b0_scale=0.95)
    m_true, m_nom = layout(true, n, "uniform"), layout(c.catheter, n, "uniform")
    th = None
    for s in np.linspace(0, 1, 13)[1:]:  # the same ramp as the construction, on the plant
        rd, th = contact_reading(m_true, true, c.surface, s * c.truth_currents_a[-1], np.zeros(3), th, None)
    assert rd.ok and rd.active and rd.stable
    return c, tg, w, true, m_true, m_nom, rd


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_force_closed_loop_beats_open_loop_under_mismatch(seed):
    """Model mismatch (E, coil tilt, B0), 1 frame of latency, sensor noise: the closed loop's true force error RMS is a
    fraction of the open loop's (the nominal model's contact inverse, actuate's, applied alone). Seeds 0, 1, 5 of the
    generator give no open loop to compare with (the nominal inverse finds only an unstable state, or none)."""
    c, tg, w, true, m_true, m_nom, rd = _mismatch_case(seed)
    F, p = rd.force_n, rd.tip_mm
    inv = contact_feedforward(m_nom, c.catheter, c.surface, p[None], [F], tg, c.max_current_a, restarts=1)
    assert inv.converged[0], inv.reason
    ff = lambda t: inv.currents_a[0]  # noqa: E731
    tim = Timing(3.0, 0.05, 20.0, latency_s=0.05)
    tgt = ForceTarget(np.array([F]), p[None], np.array([9.0]))
    runs = {}
    for kind in ("open", "closed"):
        plant = ContactPlant(prb_contact_map(m_true, true, c.surface), true.n_coils, "true", tau_s=0.05)
        ctl = ForceController(PRBContactModel(m_nom, c.catheter, c.surface),
                              ControllerOptions(gain=0.4, max_current_a=c.max_current_a), w, tg, ff)
        kw = {"controller": ctl} if kind == "closed" else {"open_loop": ff}
        res = simulate_force_loop(plant, tgt, tim, force_noise_n=0.002 * F, seed=3, **kw)
        runs[kind] = force_metrics(res, 1.5, 0.02 * F, 10 * F, tg)
    o, cl = runs["open"].rms_force_error_n, runs["closed"].rms_force_error_n
    assert o > 0.02 * F, "the mismatch must matter in open loop"
    assert cl < o / 5, f"closed {cl:.3g} N vs open {o:.3g} N (×{o / cl:.2f})"
    assert runs["closed"].status in ("settled", "tracking"), runs["closed"].reason


def test_force_loop_flags_lost_contact_and_the_force_limit():
    """The loop starts off the surface (no force at zero currents): lost contact is flagged in a window that holds that
    step, not after; a limit below the force reached is flagged with its steps."""
    lin = LinearContactModel([0.01, 0.01], 0.0)
    plant = ContactPlant(lin.contact_map(), 2, "linear")
    ctl = ForceController(lin, ControllerOptions(gain=0.5, max_current_a=1.0), 1.0)
    res = simulate_force_loop(plant, ForceTarget(np.array([0.015]), np.zeros((1, 3)), np.array([9.0])),
                              Timing(2.0, 0.05, 20.0), controller=ctl)
    m = force_metrics(res, 0.0, 1e-3, 0.01)
    assert OVER_FORCE in m.flags and m.over_limit_steps == int(np.sum(res.force_n > 0.01)) > 0
    assert LOST_CONTACT in m.flags  # the first step: no force yet at zero currents
    assert m.status in (LOST_CONTACT, OVER_FORCE)
    m = force_metrics(res, 1.0, 1e-3, 1.0)
    assert m.flags == [] and m.status == SETTLED


def test_force_loop_flags_an_unstable_contact_state_and_a_saturated_loop():
    """A contact map whose states above 0.03 N fail the stability check: flagged; a target out of current reach: the
    currents saturate, flagged unstable (saturated loop)."""
    lin = LinearContactModel([0.1], 0.0)

    def cmap(u, b, f, s):
        r = lin.reading(np.asarray(u, float))
        return ContactReading(r.force_n, r.tip_mm, r.active, r.force_n <= 0.03, True, False, -1.0), None

    ctl = ForceController(lin, ControllerOptions(gain=0.5, max_current_a=1.0), 1.0)
    res = simulate_force_loop(ContactPlant(cmap, 1, "x"), ForceTarget(np.array([0.04]), np.zeros((1, 3)),
                              np.array([9.0])), Timing(2.0, 0.05, 20.0), controller=ctl)
    m = force_metrics(res, 0.5, 1e-3, 1.0)
    assert m.status == UNSTABLE_CONTACT and m.unstable_contact_fraction > 0.5
    lin = LinearContactModel([0.02], 0.0)
    ctl = ForceController(lin, ControllerOptions(gain=0.5, max_current_a=1.0), 1.0)
    res = simulate_force_loop(ContactPlant(lin.contact_map(), 1, "x"), ForceTarget(np.array([0.05]), np.zeros((1, 3)),
                              np.array([9.0])), Timing(2.0, 0.05, 20.0), controller=ctl)
    m = force_metrics(res, 0.5, 1e-3, 1.0)
    assert m.status == UNSTABLE and "limit" in m.reason and res.saturated[-5:].all()


def test_force_loop_follows_a_moving_surface_with_heartbeat():
    """Base motion moves the surface relative to the catheter: the plant's force changes with it, the closed loop
    keeps the contact and holds the force closer than the open loop (prototype-like random case)."""
    c, tg, w = _case(0)
    F, p = float(c.force_n[-1]), c.points_mm[-1]
    nu = c.surface.normal_at(p)
    dist = Disturbances((Sine(0.5 * F * w, 1.0, tuple(nu)),))  # half the force at the cantilever's stiffness
    out = {}
    for kind in ("open", "closed"):
        plant = ContactPlant(prb_contact_map(c.model, c.catheter, c.surface), c.catheter.n_coils, "p", 0.0, dist)
        ctl = ForceController(PRBContactModel(c.model, c.catheter, c.surface),
                              ControllerOptions(gain=0.8, max_current_a=c.max_current_a), w, None,
                              lambda t: c.truth_currents_a[-1])
        kw = {"controller": ctl} if kind == "closed" else {"open_loop": lambda t: c.truth_currents_a[-1]}
        res = simulate_force_loop(plant, ForceTarget(np.array([F]), p[None], np.array([9.0])),
                                  Timing(2.0, 0.05, 20.0), **kw)
        out[kind] = force_metrics(res, 0.5, 0.05 * F, 10 * F)
    assert out["open"].rms_force_error_n > 0.05 * F
    assert out["closed"].rms_force_error_n < out["open"].rms_force_error_n


# --- the command --------------------------------------------------------------------------------------------------
_CLI_GROUP = pytest.mark.xdist_group("control_force_cli")  # the command's run below, made once for both its readers


@pytest.fixture(scope="module")
def force_command_run(tmp_path_factory):
    """``mricath control`` on configs/control_contact.yaml in force mode (a 5R plant to keep it short), with the open
    loop and the figures: (artifact path, the completed command). Read-only for its tests."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("force_cli") / "control.h5"
    common = ["--set", "plant.model.n=5", "--set", "contact.feedforward_restarts=0", "--set", "timing.duration_s=0.6",
              "--set", "metrics.from_s=0.2"]
    return out, run_cli("control", "configs/control_contact.yaml", "-o", out, "--json", *common)


@_CLI_GROUP
def test_control_command_in_force_mode_writes_a_checked_artifact(force_command_run):
    """configs/control_contact.yaml (a 5R plant to keep it short): control.h5 in force mode reads back checked, the
    summary's numbers are the artifact's, the force figure is written."""
    import json

    from mricath_cli.artifacts import check_artifact, read_control

    out, p = force_command_run
    assert p.returncode == 0, p.stderr
    assert check_artifact(out)[0] == "control"
    d = read_control(out)
    assert d["mode"] == "force" and set(d["metrics"]) == {"closed", "open"}
    assert d["closed"]["force_n"].shape == (31,) and d["closed"]["frames/measured_force_n"].shape == (7,)
    js = json.loads(p.stdout)["summary"]
    assert js["closed_rms_force_error_n"] == pytest.approx(d["metrics"]["closed"]["rms_force_error_n"])
    assert (out.parent / "control_force.png").stat().st_size > 1000


def test_control_command_in_force_mode_flags_every_step_over_the_force_limit(tmp_path):
    """A limit between the target (4 mN) and the closed loop's first overshoot: --strict exits 3, and the artifact's
    flagged step count is the number of steps whose true force exceeds the limit."""
    from conftest import run_cli
    from mricath_cli.artifacts import read_control

    out = tmp_path / "b.h5"
    p = run_cli("control", "configs/control_contact.yaml", "-o", out, "--strict", "--set", "plant.model.n=5",
                "--set", "contact.feedforward_restarts=0", "--set", "timing.duration_s=0.6", "--set", "metrics.from_s=0.2",
                "--set", "output.open_loop=false", "--set", "output.figures=false",
                "--set", "contact.targets.1.force_n=0.004", "--set", "contact.max_force_n=0.0045")
    d = read_control(out)
    over = int(np.sum(d["closed"]["force_n"] > 0.0045))
    assert over > 0, "the overshoot this test relies on is gone"
    assert p.returncode == 3 and "force limit" in p.stdout + p.stderr, p.stdout + p.stderr
    assert d["metrics"]["closed"]["over_limit_steps"] == over


def test_control_refuses_force_mode_configs_it_cannot_run(tmp_path):
    """A target point off the surface, a target above the limit, a rod plant, a tangent along a sphere's normal at the
    target: exit 2 with one line naming the field."""
    from conftest import run_cli

    for sets, field in ((["contact.targets.0.point_mm=[0, 31, 94]"], "point_mm"),
                        (["contact.max_force_n=0.005"], "max_force_n"), (["plant.model.type=rod"], "contact"),
                        (["contact.surface={type: sphere, point_mm: [0, 40, 94], radius_mm: 10, inside: false, "
                          "stiffness_n_per_mm: rigid}", "contact.tangent=[0, 1, 0]"], "tangent")):
        args = [a for s in sets for a in ("--set", s)]
        p = run_cli("control", "configs/control_contact.yaml", "-o", tmp_path / "x.h5", *args)
        assert p.returncode == 2 and field in p.stderr and "Traceback" not in p.stderr, (sets, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.h5").exists()


@_CLI_GROUP
def test_report_shows_a_force_mode_control_run(tmp_path, force_command_run):
    """The report reads a force-mode control.h5 (the command's run above): its table has the artifact's metrics and
    the force figure."""
    from conftest import run_cli
    from mricath_cli.artifacts import read_control

    out, p = force_command_run
    assert p.returncode == 0, p.stderr
    (tmp_path / "r.yaml").write_text(f"control: {out}\n")
    p = run_cli("report", tmp_path / "r.yaml", "-o", tmp_path / "report.md")
    assert p.returncode == 0, p.stderr
    md = (tmp_path / "report.md").read_text()
    m = read_control(out)["metrics"]["closed"]
    assert "Force regulation at tip contact" in md and f"{m['rms_force_error_n']:.3g}" in md
    assert "control_force.png" in md or "data:image/png" in (tmp_path / "report.html").read_text()


def test_force_mode_runs_under_sweep(tmp_path):
    """Two points over the force target under mricath sweep: each collects its closed-loop force error from
    force_metrics/values, equal to the point's own artifact."""
    from pathlib import Path

    from conftest import run_cli
    from mricath_cli.artifacts import read_control

    (tmp_path / "s.yaml").write_text(
        f"stage: control\nbase: {Path('configs/control_contact.yaml').resolve()}\n"
        "parameters:\n  - {path: controller.gain, values: [0.15, 0.5]}\ndesign: {kind: grid}\n"
        "fixed: ['output.figures=false', 'timing.duration_s=0.4', 'output.open_loop=false', 'metrics.from_s=0.2', "
        "'plant.model.n=3', 'contact.feedforward_restarts=0']\n"
        "collect:\n  - {name: rms_force, dataset: force_metrics/values, index: [0, 0]}\n")
    p = run_cli("sweep", tmp_path / "s.yaml", "-o", tmp_path / "sw", "--scheduler", "serial")
    assert p.returncode in (0, 4), p.stdout + p.stderr
    import pandas as pd

    t = pd.read_csv(tmp_path / "sw" / "sweep.csv")
    assert len(t) == 2
    arts = sorted((tmp_path / "sw" / "points").glob("*/control.h5"))
    got = sorted(float(read_control(a)["metrics"]["closed"]["rms_force_error_n"]) for a in arts)
    np.testing.assert_allclose(sorted(t["rms_force"]), got, rtol=1e-7)  # the CSV rounds to 12 decimals


@pytest.mark.parametrize("seed", [0, 3])
def test_contact_models_force_sensitivity_matches_differences_of_the_contact_solve(seed):
    """dλ/du and dx/du of the controller's model = central differences of the contact equilibrium (warm-started
    solves at u ± h e_k) at a generated contact state."""
    c, _, _ = _case(seed)
    mdl = PRBContactModel(c.model, c.catheter, c.surface)
    th = None
    for s in np.linspace(0, 1, 13)[1:]:
        rd, dl, dx, th = mdl.solve(s * c.truth_currents_a[-1], th)
    assert rd.ok and rd.active and rd.stable
    u, h = c.truth_currents_a[-1], 1e-6
    m = c.model.broadcast(1)
    for k in range(u.size):
        e = np.eye(u.size)[k] * h
        p, m_ = (contact_reading(m, c.catheter, c.surface, u + sgn * e, np.zeros(3), th, None)[0] for sgn in (1, -1))
        assert p.active and m_.active
        assert (p.force_n - m_.force_n) / (2 * h) == pytest.approx(dl[k], rel=1e-5, abs=1e-7 * np.abs(dl).max())
        np.testing.assert_allclose((p.tip_mm - m_.tip_mm) / (2 * h), dx[:, k], rtol=1e-5, atol=1e-6 * np.abs(dx).max())


def test_force_error_decays_at_the_scalar_rate_near_a_contact_state():
    """The PRB contact plant with its own model, force only, no delay: near the target the measured error ratio per
    frame is 1 − K (the loop linearized: the model's dλ/du is the plant's)."""
    c, _, w = _case(0)
    K = 0.4
    plant = ContactPlant(prb_contact_map(c.model, c.catheter, c.surface), c.catheter.n_coils, "plant")
    ctl = ForceController(PRBContactModel(c.model, c.catheter, c.surface),
                          ControllerOptions(gain=K, damping=0.0, max_current_a=c.max_current_a), w, None,
                          lambda t: c.truth_currents_a[-1] * 0.98)  # start near the state, off the target
    F = float(c.force_n[-1])
    res = simulate_force_loop(plant, ForceTarget(np.array([F]), c.points_mm[-1:], np.array([9.0])),
                              Timing(0.6, 0.05, 20.0), controller=ctl)
    e = F - res.force_n
    assert abs(e[1]) > 1e-4 * F
    ratio = e[2:10] / e[1:9]
    np.testing.assert_allclose(ratio, 1 - K, atol=2e-3)


def test_force_mode_same_seed_same_result():
    """Force and tip noise from the seed: the same seed gives identical runs, another seed other measurements."""
    from mricath_cli.config import ControlConfig, load_config
    from mricath_cli.stages.control import run_control

    sets = ["timing.duration_s=0.4", "plant.model.n=3", "contact.feedforward_restarts=0", "output.open_loop=false",
            "metrics.from_s=0.2"]
    a, b = (run_control(load_config(ControlConfig, "configs/control_contact.yaml", sets)[0]) for _ in range(2))
    c = run_control(load_config(ControlConfig, "configs/control_contact.yaml", sets + ["measurement.seed=5"])[0])
    for k in ("force_n", "measured_force_n", "measured_mm", "currents_a", "command_a"):
        np.testing.assert_array_equal(getattr(a.closed.loop, k), getattr(b.closed.loop, k))
    assert not np.array_equal(a.closed.loop.measured_force_n, c.closed.loop.measured_force_n)


@pytest.mark.skipif(__import__("os").environ.get("MRICATH_SLOW") != "1", reason="slow (MRICATH_SLOW=1): a contact inverse")
def test_an_unstable_contact_state_of_the_physics_is_flagged():
    """Generated case 0 under mismatch: the nominal model's contact inverse meets the target only in an unstable state
    (its reduced Hessian indefinite). Fed to the nominal plant, those currents hold the tip in that state: the run is
    flagged unstable contact, at every step in the window, with the solver's eigenvalue."""
    c, tg, w, true, m_true, m_nom, rd = _mismatch_case(0)
    inv = contact_feedforward(m_nom, c.catheter, c.surface, rd.tip_mm[None], [rd.force_n], tg, c.max_current_a,
                              restarts=1)
    assert not inv.stable[0] and inv.min_eig[0] < 0, inv.reason
    u = inv.currents_a[0]
    plant = ContactPlant(prb_contact_map(m_nom, c.catheter, c.surface), c.catheter.n_coils, "nominal", tau_s=0.1)
    res = simulate_force_loop(plant, ForceTarget(np.array([rd.force_n]), rd.tip_mm[None], np.array([9.0])),
                              Timing(2.0, 0.05, 20.0), open_loop=lambda t: u)
    m = force_metrics(res, 1.5, 0.02 * rd.force_n, 10 * rd.force_n)
    assert m.status == UNSTABLE_CONTACT and m.unstable_contact_fraction == 1.0, m.reason
    assert res.min_eig[-1] == pytest.approx(inv.min_eig[0], rel=1e-6)
