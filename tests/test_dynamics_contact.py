"""Dynamic PRB with tip contact (issue 25; docs/dynamics.md, "Contact"): the penalty / Hunt–Crossley / regularized
Coulomb force against finite differences, the static limit against the static contact solve, the normal force
against the static load it balances, the rigid surface's penalty against the rigid contact, the energy through
contact, stick and slip against the friction cone and the creep law, and ``mricath simulate`` with contact."""

import numpy as np
import pytest

from mricath_cli.physics.contact import Surface, solve_contact, solve_friction
from mricath_cli.physics.dynamics import (CurrentsStep, DynamicPRB, Hydrodynamics, TipContact, contact_frequency_hz,
                                          contact_generalized, modal_analysis, simulate)
from mricath_cli.physics.dynamics import _contact_kernel as CK
from mricath_cli.physics.dynamics import mass_per_length
from mricath_cli.physics.dynamics.inertia import KG_TO_NS2_PER_MM
from mricath_cli.physics.dynamics.inputs import base_at_rest
from mricath_cli.physics.loads import WrenchArrays, pack_loads
from mricath_cli.physics.prb import evaluate, forward_kinematics, layout, solve_cases

from _dynamics_cases import random_catheter, random_currents

REST = base_at_rest(1)[0]


def _tip(m, theta):
    L = float(m.total_length_mm)
    return forward_kinematics(m, np.asarray(theta)[None], np.array([[L]]))[0][0, 0]


def _wall_case(seed, k=None, coils=True):
    """A random catheter under random currents (and gravity; scaled to a free tip deflection ≤ 20 % L) whose free
    tip would cross a random plane: the plane through 40–70 % of the tip's deflection, its normal tilted from the
    deflection up to 30°, the base mount on its free side."""
    rng = np.random.default_rng(seed)
    cat = random_catheter(rng, coils=coils, gravity=True)
    n = int(rng.integers(3, 6))
    m = layout(cat, n, "centered")
    I = random_currents(rng, cat, 0.08)
    L = cat.length_mm
    for _ in range(3):  # moderate deflections (≤ 20 % L): one equilibrium, reached from straight
        d = _tip(m, solve_cases(m, cat, currents_a=I[None]).theta[0]) - np.array([0.0, 0.0, L])
        I = I * min(1.0, 0.2 * L / np.linalg.norm(d))
    u = d / np.linalg.norm(d)
    r = 0.5 * cat.tube.outer_diameter_mm
    k = float(rng.uniform(0.05, 1.0)) if k is None else k
    for _ in range(100):  # the base mount on the free side, clear of the surface (as simulate requires)
        w = rng.normal(size=3)
        w -= (w @ u) * u
        nu = -(u + np.tan(np.radians(rng.uniform(0, 30))) * w / np.linalg.norm(w))
        nu /= np.linalg.norm(nu)
        p = np.array([0.0, 0.0, L]) + rng.uniform(0.4, 0.7) * d
        surf = Surface("plane", tuple(p), tuple(nu), stiffness_n_per_mm=k, tube_radius_mm=r)
        if surf.gap(np.zeros(3)) > r:
            return rng, cat, m, I, surf
    raise AssertionError("no plane with the base on its free side")


# ---- the force and its derivatives -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_contact_force_derivatives_match_finite_differences(seed):
    """∂f/∂x, ∂f/∂v of the kernel (penalty, Hunt–Crossley, regularized friction) on planes and spheres (outside,
    inside) against central differences, at random indented states; U_c and P_c against their definitions."""
    rng = np.random.default_rng(seed)
    kind = [CK.PLANE, CK.SPHERE_OUT, CK.SPHERE_IN][seed % 3]
    cp = np.zeros(CK.CP)
    cp[0] = kind
    cp[1:4] = rng.normal(size=3)
    nu = rng.normal(size=3)
    cp[4:7] = nu / np.linalg.norm(nu)
    cp[7], cp[8] = rng.uniform(5, 20), rng.uniform(0.5, 2)
    cp[9:13] = rng.uniform(0.1, 2), rng.uniform(0.01, 0.1), rng.uniform(0.1, 0.8), rng.uniform(0.1, 2)
    g_target = -rng.uniform(0.01, 0.2)  # indented
    x = cp[1:4] + rng.normal(size=3)
    if kind == CK.PLANE:
        x += (g_target + cp[8] - cp[4:7] @ (x - cp[1:4])) * cp[4:7]
    else:
        e = (x - cp[1:4]) / np.linalg.norm(x - cp[1:4])
        dist = cp[7] + g_target + cp[8] if kind == CK.SPHERE_OUT else cp[7] - g_target - cp[8]
        x = cp[1:4] + dist * e
    v = rng.normal(size=3) * 0.5

    def F(x, v):
        f, a, b, cst = np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty(CK.CS)
        CK.contact_force(x, v, cp, f, a, b, True, cst)
        return f, a, b, cst

    f, dfdx, dfdv, cst = F(x, v)
    assert cst[4] == pytest.approx(g_target, abs=1e-12) and cst[0] > 0
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        assert np.allclose((F(x + e, v)[0] - F(x - e, v)[0]) / (2 * h), dfdx[:, j], rtol=1e-5, atol=1e-7 * np.abs(dfdx).max())
        assert np.allclose((F(x, v + e)[0] - F(x, v - e)[0]) / (2 * h), dfdv[:, j], rtol=1e-5, atol=1e-7 * np.abs(dfdv).max())
    k, d, mu, eps = cp[9:13]
    de, dd = -cst[4], cst[7]
    assert cst[5] == pytest.approx(0.5 * k * de**2)
    # P_c = −f·v − dU_c/dt, dU_c/dt = k δ δ̇
    assert cst[6] == pytest.approx(-(f @ v) - k * de * dd, rel=1e-10, abs=1e-14)
    assert cst[6] >= 0
    assert np.linalg.norm(cst[1:4]) < mu * cst[0]  # inside the cone, always


# ---- the static limit -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_static_limit_is_the_static_contact_solve_and_the_normal_force_balances_the_load(seed):
    """A compliant wall (stiffness k): started at :func:`solve_contact`'s equilibrium at rest the dynamics stay
    there; started straight they settle on it (tip and normal force); at rest the static load of eq. (8) without
    the contact, Kθ − Q, equals λ J_pᵀ ν exactly (frictionless: the normal force balances it; J_p by differences of
    the forward kinematics)."""
    rng, cat, m, I, surf = _wall_case(seed)
    pk = pack_loads(cat, 1, currents_a=I[None], link_lengths_mm=m.lengths_mm[None])
    sc = solve_contact(m.broadcast(1), pk, surf)
    assert sc.equilibrium.converged[0] and sc.contact.active[0]
    th, lam = sc.equilibrium.theta[0], float(sc.contact.normal_force_n[0])
    tc = TipContact(surf, surf.stiffness_n_per_mm, float(rng.uniform(0, 0.05)))
    # a linear drag of decay rate σ = c/(2λ) ≈ 0.8 ω₁ (the first mode in contact): settled after 16/σ
    w1 = 2 * np.pi * modal_analysis(DynamicPRB(m, cat, Hydrodynamics(1.0, 0, 0, 0), contact=tc), th, I).undamped_hz[0]
    lam_t = mass_per_length(cat, Hydrodynamics(1.0, 0, 0, 0)) * KG_TO_NS2_PER_MM
    sy = DynamicPRB(m, cat, Hydrodynamics(1.0, 1.2, 2 * lam_t * 0.8 * w1, 2e-3), contact=tc)
    cur = CurrentsStep(0.0, I, I)
    r = simulate(sy, cur, 0.05, 1e-3, "sdirk2", theta0=th, rtol=1e-12)
    assert r.converged and np.abs(r.theta - th).max() <= 1e-9
    assert np.allclose(r.contact[:, 0], lam, rtol=1e-8)
    r = simulate(sy, cur, max(1.0, 16 / (0.8 * w1)), 2e-3, "sdirk2", rtol=1e-11)
    assert r.converged, r.message
    L = cat.length_mm
    assert np.abs(r.theta_dot[-1]).max() < 1e-4  # at rest
    assert np.linalg.norm(_tip(m, r.theta[-1]) - _tip(m, th)) <= 1e-5 * L
    assert r.contact[-1, 0] == pytest.approx(lam, rel=1e-4)
    # at rest: Kθ − Q(θ) = λ J_pᵀ ν
    th_end = r.theta[-1]
    ev = evaluate(m.lengths_mm[None], m.stiffness_nmm_per_rad[None], th_end[None], pk)
    N = th_end.size
    Jp = np.empty((3, N))
    for j in range(N):
        e = np.zeros(N)
        e[j] = 1e-6
        Jp[:, j] = (_tip(m, (th_end.ravel() + e).reshape(-1, 3)) - _tip(m, (th_end.ravel() - e).reshape(-1, 3))) / 2e-6
    b = Jp.T @ surf.normal_at(_tip(m, th_end))
    res = ev.residual[0]
    assert np.abs(res - r.contact[-1, 0] * b).max() <= 1e-4 * np.abs(res).max()
    assert r.contact[-1, 0] == pytest.approx((res @ b) / (b @ b), rel=1e-4)


def test_a_rigid_surface_is_a_penalty_whose_rest_state_converges_to_the_rigid_contact():
    """The rest state of a rigid surface's penalty k is the compliant contact of stiffness k: its normal force tends
    to the rigid contact's as 1/k (the error halves when k doubles) and its tip indents by λ/k."""
    _, cat, m, I, surf = _wall_case(5, k=1.0)
    pk = pack_loads(cat, 1, currents_a=I[None], link_lengths_mm=m.lengths_mm[None])
    rigid = Surface(surf.kind, surf.point_mm, surf.normal, tube_radius_mm=surf.tube_radius_mm)
    lam_r = float(solve_contact(m.broadcast(1), pk, rigid).contact.normal_force_n[0])
    errs = []
    for k in (2.0, 4.0, 8.0):
        tc = TipContact(rigid, k, 0.0)
        c = solve_contact(m.broadcast(1), pk, tc.static_surface()).contact
        errs.append(abs(c.normal_force_n[0] - lam_r))
        assert c.gap_mm[0] == pytest.approx(-c.normal_force_n[0] / k, rel=1e-8)
    assert 1.7 < errs[0] / errs[1] < 2.3 and 1.7 < errs[1] / errs[2] < 2.3


# ---- energy -----------------------------------------------------------------------------------------------------
def _impact(seed, damping, mu, eps=0.5):
    """A random tube (no loads) swinging in its first mode into a plane at half its amplitude, no drag, no KV."""
    rng = np.random.default_rng(seed)
    cat = random_catheter(rng, coils=False, gravity=False)
    n = 4
    m = layout(cat, n, "centered")
    L, r = cat.length_mm, 0.5 * cat.tube.outer_diameter_mm
    hyd = Hydrodynamics(1.0, 0.0, 0.0, 0.0)
    md = modal_analysis(DynamicPRB(m, cat, hyd), np.zeros((n, 3)), np.zeros(0))
    probe = DynamicPRB(m, cat, hyd, contact=TipContact(Surface("plane", (0, 0, -1), (0, 0, 1)), 1.0, 0.0))
    phi = md.shapes[0]
    Jp = contact_generalized(probe, np.zeros((n, 3)), np.zeros((n, 3)), REST)[1]
    u = Jp @ phi
    amp = 0.1 * L
    v0 = (phi * amp * 2 * np.pi * md.undamped_hz[0] / np.linalg.norm(u)).reshape(n, 3)
    u /= np.linalg.norm(u)
    surf = Surface("plane", tuple(np.array([0, 0, L]) + (0.5 * amp + r) * u), tuple(-u), tube_radius_mm=r)
    sy = DynamicPRB(m, cat, hyd, contact=TipContact(surf, float(rng.uniform(0.05, 0.5)), damping, mu, eps if mu else 0.0))
    fc = contact_frequency_hz(sy, np.zeros((n, 3)), np.zeros(0))
    return sy, v0, fc, 0.5 / md.undamped_hz[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_elastic_frictionless_contact_conserves_energy_to_the_integrators_order(seed):
    """Midpoint rule, no damping anywhere: T + U + U_c through an impact is conserved to O(h^p), p > 4/3 over three
    halvings of the step (≈ 2 on average; not monotone per halving: the error depends on where in a step the
    penalty's kink at the touch falls), and the contact dissipates nothing."""
    sy, v0, fc, t_end = _impact(seed, 0.0, 0.0)
    cur = CurrentsStep(0.0, np.zeros(0), np.zeros(0))
    errs = []
    for steps in (20, 160):
        r = simulate(sy, cur, t_end, 1 / (steps * fc), "midpoint", theta_dot0=v0, rtol=1e-12)
        assert r.converged and r.contact[:, 0].max() > 0  # it hit
        E = r.energy_nmm
        errs.append(np.abs(E - E[0]).max() / E[0])
        assert r.contact_dissipated_nmm[-1] == 0.0
    assert errs[0] < 5e-3 and errs[0] / errs[1] > 8 ** (4 / 3), errs


@pytest.mark.parametrize("damping, mu", [(0.05, 0.0), (0.0, 0.5), (0.03, 0.3)])
def test_contact_damping_and_friction_only_dissipate(damping, mu):
    """With Hunt–Crossley damping and/or friction and no actuation: the energy never rises (beyond the integrator's
    fluctuation), the contact dissipates W > 0, and E + W is conserved to O(h^p), p > 1 over three halvings of the
    step (W: the trapezoidal integral of the dissipation P_c)."""
    sy, v0, fc, t_end = _impact(3, damping, mu)
    cur = CurrentsStep(0.0, np.zeros(0), np.zeros(0))
    bal = []
    for steps in (20, 160):
        r = simulate(sy, cur, t_end, 1 / (steps * fc), "midpoint", theta_dot0=v0, rtol=1e-12)
        assert r.converged
        E, W = r.energy_nmm, r.contact_dissipated_nmm
        assert W[-1] > 0.01 * E[0] and E[-1] < E[0] - 0.5 * W[-1]
        assert (E - E[0]).max() <= 2e-3 * E[0]
        bal.append(np.abs(E + W - E[0]).max() / E[0])
    assert bal[0] < 0.05 and bal[0] / bal[1] > 8, bal


# ---- friction ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_stick_and_slip_against_the_friction_cone(seed):
    """A tube pressed on a plane by a tip force, then loaded along the plane by r_req · λ (r_req from the static
    stick solve, :func:`solve_friction`): with μ = 2 r_req the tip sticks — its friction force is the static stick
    reaction and it creeps at the regularization's closed form ε ρ / √(1 − ρ²), ρ = |f_t|/(μλ); with
    μ = r_req / 2 it slips — it slides far, its friction on the cone μλ while |v_t| ≫ ε; never outside the cone."""
    rng = np.random.default_rng(seed)
    cat = random_catheter(rng, coils=False, gravity=False)
    m = layout(cat, 4, "centered")
    L, r = cat.length_mm, 0.5 * cat.tube.outer_diameter_mm
    t = cat.tube
    ei = t.youngs_modulus_mpa * np.pi / 64 * (t.outer_diameter_mm**4 - t.inner_diameter_mm**4)
    nu, tt = np.array([-1.0, 0, 0]), np.array([0, 1.0, 0])
    k = float(rng.uniform(0.1, 1.0))
    surf = Surface("plane", (0.05 * L + r, 0, L), tuple(nu), stiffness_n_per_mm=k, tube_radius_mm=r)
    wr = lambda F: WrenchArrays(np.array([L]), np.array([True]), F[None, None], np.zeros((1, 1, 3)))  # noqa: E731
    Fn = 0.3 * ei / L**2 * -nu  # a 10 % L free deflection
    s0 = solve_contact(m.broadcast(1), pack_loads(cat, 1, wrenches=wr(Fn), link_lengths_mm=m.lengths_mm[None]), surf)
    th0, lam0 = s0.equilibrium.theta[0], float(s0.contact.normal_force_n[0])
    x0 = _tip(m, th0)
    w1 = wr(Fn + float(rng.uniform(0.2, 0.4)) * lam0 * tt)
    pk1 = pack_loads(cat, 1, wrenches=w1, link_lengths_mm=m.lengths_mm[None])
    st = solve_friction(m, pk1, Surface("plane", tuple(x0 - r * nu), tuple(nu), tube_radius_mm=r), 10.0, x0, th0)
    assert st.state == "stick"
    r_req = np.linalg.norm(st.tangential_force_n) / st.normal_force_n
    eps, cur, out = 0.02, CurrentsStep(0.0, np.zeros(0), np.zeros(0)), {}
    for name, mu in (("stick", 2 * r_req), ("slip", 0.5 * r_req)):
        sy = DynamicPRB(m, cat, Hydrodynamics(1.0, 0.0, 2e-6, 2e-3), wrenches=w1, contact=TipContact(surf, k, 0.02, mu, eps))
        res = simulate(sy, cur, 0.3, 5e-4, "sdirk2", theta0=th0, rtol=1e-10)
        assert res.converged, res.message
        c = res.contact
        ft, lam = np.linalg.norm(c[:, 1:4], axis=1), c[:, 0]
        assert np.all(ft <= mu * lam * (1 + 1e-12))
        tips = forward_kinematics(m, res.theta, np.full((res.theta.shape[0], 1), L))[0][:, 0]
        vt = [np.linalg.norm(contact_generalized(sy, res.theta[i], res.theta_dot[i], REST)[3] @ tt) for i in range(len(tips))]
        out[name] = (tips[-1] - x0) @ tt, ft, lam, np.array(vt), c, mu
    dx, ft, lam, vt, c, mu = out["stick"]
    assert np.allclose(c[-1, 1:4], st.tangential_force_n, rtol=0, atol=0.06 * np.linalg.norm(st.tangential_force_n))
    rho = ft[-1] / (mu * lam[-1])
    assert vt[-1] == pytest.approx(eps * rho / np.sqrt(1 - rho**2), rel=0.03)
    dx_slip, ft, lam, vt, c, mu = out["slip"]
    sliding = vt > 10 * eps
    assert sliding.sum() > 20
    assert np.all(ft[sliding] >= 0.99 * mu * lam[sliding])
    assert abs(dx_slip) > 10 * abs(dx)


# ---- mricath simulate with dynamics: and contact: -------------------------------------------------------------------
def _stage_config(**contact_dyn):
    from conftest import CONFIGS

    dc = {"damping_s_per_mm": 0.05, "friction_velocity_mm_per_s": 0.5}
    dc.update(contact_dyn)
    return {"catheter": str(CONFIGS / "catheter.yaml"), "model": {"type": "prb", "n": 4, "layout": "coil_aware"},
            "output": {"n_samples": 11},
            "contact": {"surface": {"type": "plane", "point_mm": [0, 20, 0], "normal": [0, -1, 0], "stiffness_n_per_mm": 0.1},
                        "friction_coefficient": 0.3},
            "dynamics": {"t_end_s": 0.3, "dt_s": 2.5e-4, "method": "sdirk2", "start_at_equilibrium": True,
                         "fluid": {"added_mass_coefficient": 1.0, "drag_coefficient": 1.2, "linear_drag_ns_per_mm2": 0.0,
                                   "kelvin_voigt_time_s": 0.002, "rotary_inertia": True},
                         "currents": {"step": {"time_s": 0.02, "before_a": [0, 0, 0], "after_a": [0.05, 0, 0]}},
                         "contact": dc}}


def test_cli_simulate_with_dynamics_and_contact_writes_the_series(tmp_path):
    """``mricath simulate`` with the shipped configs/dynamics/prototype_contact_water.yaml (shortened): exit 0 under
    --strict, the time series with the contact datasets (checked reader): the tip stopped by the wall, friction
    inside the cone, the dissipated work non-decreasing, the contact frequency resolved (no flag)."""
    import yaml

    from conftest import run_cli
    from mricath_cli.artifacts import open_artifact, read_dynamics

    from conftest import CONFIGS

    shipped = yaml.safe_load((CONFIGS / "dynamics" / "prototype_contact_water.yaml").read_text())
    mine = _stage_config()
    for key in ("contact",):
        assert shipped[key] == mine[key]  # the inline config of these tests is the shipped one, shortened
    assert shipped["dynamics"]["contact"] == mine["dynamics"]["contact"]
    out = tmp_path / "dc.h5"
    r = run_cli("simulate", CONFIGS / "dynamics" / "prototype_contact_water.yaml", "-o", out, "--strict", "--set",
                "dynamics.t_end_s=0.3", "--set", "model.n=4", "--set", "output.n_samples=11")
    assert r.returncode == 0, r.stderr
    assert "tip contact" in r.stdout and "steps per period" in r.stdout
    s = read_dynamics(out)
    with open_artifact(out, "shape_set") as art:
        lam, gap, act = art.read("contact/normal_force_n"), art.read("contact/gap_mm"), art.read("contact/active")
        ft, pen, fc = art.read("contact/tangential_force_n"), art.read("contact/penetration_mm"), art.read("contact/frequency_hz")
    T = s.time_s.size
    assert lam.shape == (T,) and ft.shape == (T, 3) and act[-1] and not act[0]
    assert np.all(lam[act] > 0) and np.all(lam[~act] == 0) and np.all(gap[act] < 0)
    assert np.all(np.linalg.norm(ft, axis=1) <= 0.3 * lam * (1 + 1e-12))
    assert np.allclose(pen, np.maximum(0, -gap))
    tip_y = s.shapes.positions_mm[:, -1, 1]
    assert tip_y.max() <= 20 - 0.5 * 3.18 + pen.max() + 1e-9 and tip_y[-1] > 15  # stopped by the wall
    W = s.data["dynamics/contact_dissipated_nmm"]
    assert np.all(np.diff(W) >= 0) and W[-1] > 0
    assert 1.0 / (fc * 2.5e-4) >= 10 and s.shapes.valid_mask().all()
    from mricath_cli import api  # the report's dynamics section states the contact from the same datasets

    api.report({"title": "t", "dynamics": str(out)}, tmp_path / "report.md", base_dir=tmp_path)
    text = (tmp_path / "report.md").read_text()
    assert f"in contact at {int(act.sum())} of {T} kept instants" in text
    assert f"max normal force {lam.max():.4g} N" in text and f"max indentation {pen.max():.3g} mm" in text


@pytest.mark.parametrize("change, dyn_change, expect", [
    ({"friction_coefficient": 0.0, "surface": {"stiffness_n_per_mm": "rigid"}}, {"penalty_stiffness_n_per_mm": 0.5,
                                                                                 "penetration_tolerance_mm": 0.01}, "indents"),
    ({}, {}, "steps per contact period"),
])
def test_contact_flags_penetration_and_an_unresolved_step(tmp_path, change, dyn_change, expect):
    """A rigid wall's penalty that indents beyond the tolerance, and a step too long for the contact's frequency:
    the steps are flagged invalid with the reason, the summary warns and --strict exits 3 (one run: strict raises
    after the artifact is written, so the flags are read back from it, checked)."""
    from mricath_cli import api
    from mricath_cli.artifacts import open_artifact, read_dynamics

    cfg = _stage_config(**dyn_change)
    surf = dict(cfg["contact"]["surface"], **change.pop("surface", {}))
    cfg["contact"].update(change, surface=surf)
    if expect.startswith("steps"):
        cfg["dynamics"]["dt_s"] = 2e-3
    with pytest.raises(api.FlaggedResults) as flagged:
        api.simulate(cfg, tmp_path / "x.h5", base_dir=tmp_path, strict=True)
    summary = flagged.value.summary
    sh = read_dynamics(tmp_path / "x.h5").shapes
    with open_artifact(tmp_path / "x.h5", "shape_set") as art:
        pen, act = art.read("contact/penetration_mm"), art.read("contact/active")
    bad = ~sh.valid_mask()
    should = pen > 0.01 if expect == "indents" else act
    assert should.any() and np.all(bad[should]) and np.all(bad <= act)
    assert all(expect in str(sh.flag_reason[t]) for t in np.flatnonzero(should))
    assert any(expect in w for w in summary.warnings) and summary.n_flagged == bad.sum()


@pytest.mark.parametrize("dyn, field", [
    (None, "dynamics.contact"),
    ({"damping_s_per_mm": 0.0}, "friction_velocity_mm_per_s"),
    ({"damping_s_per_mm": 0.0, "friction_velocity_mm_per_s": 1.0, "penalty_stiffness_n_per_mm": 1.0},
     "penalty_stiffness_n_per_mm"),
])
def test_bad_contact_configs_are_refused_naming_the_field(tmp_path, dyn, field):
    from mricath_cli import api
    from mricath_cli.errors import InputError

    cfg = _stage_config()
    cfg["dynamics"]["contact"] = dyn
    with pytest.raises(InputError, match=field):
        api.simulate(cfg, tmp_path / "x.h5", base_dir=tmp_path)
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_newton_matrix_with_contact_matches_finite_differences_of_the_residual(seed):
    """The stage Newton matrix with an indented, sliding tip (penalty, damping, friction) against central differences
    of the stage residual in A: equal up to the variation of J_p left out (≤ 1 % of the contact's own part, which
    is here a few per cent of the matrix, M dominating at this step)."""
    from mricath_cli.physics.dynamics import _kernel as K
    from mricath_cli.physics.prb._kernel import workspace

    rng, cat, m, I, surf = _wall_case(seed, k=0.5)
    pk = pack_loads(cat, 1, currents_a=I[None], link_lengths_mm=m.lengths_mm[None])
    th = solve_contact(m.broadcast(1), pk, surf).equilibrium.theta[0]
    n = th.shape[0]
    tc = TipContact(surf, 0.5, 0.05, 0.4, 0.5)
    sy = DynamicPRB(m, cat, Hydrodynamics(1.0, 1.2, 3e-8, 2e-3), contact=tc)
    li, mub = sy.inertia, sy.mu_body(I[None])[0]
    args = (sy.lengths, sy.stiff, sy.kvc, REST, li.mt, li.ma, li.ir, li.ip, li.drag_zeta_mm, li.drag_quad, li.drag_lin,
            sy.s, sy.fw, sy.fb, sy.tw, sy.tb, mub, sy.bf)
    alpha = 2e-4
    v_hat = rng.normal(size=(n, 3)) * 0.05  # the tip slides at ~ mm/s
    A = np.zeros((n, 3))
    th_hat = th - alpha**2 * A
    ws, dws = workspace(n), K.dyn_workspace(n)

    def R(a, cp):
        res = np.empty(3 * n)
        K.residual(a, th_hat, v_hat, alpha, *args, cp, np.empty(K.CS), np.empty((n, 3)), np.empty((n, 3)),
                   np.empty((n, 3)), res, ws, dws)
        return res

    assert R(A, sy.cp)[0] != R(A, np.zeros(CK.CP))[0]  # the contact acts
    J, J0 = np.empty((3 * n, 3 * n)), np.empty((3 * n, 3 * n))
    K.newton_matrix(A, th_hat, v_hat, alpha, *args, sy.cp, True, J, ws, dws)
    K.newton_matrix(A, th_hat, v_hat, alpha, *args, np.zeros(CK.CP), True, J0, ws, dws)
    Jfd = np.empty_like(J)
    for k in range(3 * n):
        e = np.zeros(3 * n)
        e[k] = 1e-3
        Jfd[:, k] = (R(A + e.reshape(n, 3), sy.cp) - R(A - e.reshape(n, 3), sy.cp)) / 2e-3
    part = np.abs(J - J0).max()
    assert part > 0.02 * np.abs(J).max()
    assert np.abs(J - Jfd).max() <= 1e-2 * part


def test_the_contact_kinematics_follow_the_base_motion():
    """The tip's lab position and velocity the contact uses (the kernel's forward recursion with a moving base)
    against the lab frames of :meth:`DynamicPRB.frames` and their time differences along a random base motion."""
    from mricath_cli.physics.dynamics import BaseSine

    rng = np.random.default_rng(7)
    cat = random_catheter(rng, coils=False)
    m = layout(cat, 3, "centered")
    sy = DynamicPRB(m, cat, Hydrodynamics(1.0, 0, 0, 0), contact=TipContact(Surface("plane", (0, 0, -5), (0, 0, 1)), 1.0, 0.0))
    b = BaseSine(rng.normal(size=3) * 3, rng.normal(size=3) * 0.2, 1.7, 0.3)
    th, thd = rng.normal(size=(3, 3)) * 0.3, rng.normal(size=(3, 3))
    t, h = 0.21, 1e-6
    x, xd = contact_generalized(sy, th, thd, b.states(np.array([t]))[0])[2:4]
    pos = lambda tt: sy.frames((th + (tt - t) * thd)[None], b.states(np.array([tt])), [cat.length_mm])[0][0, 0]  # noqa: E731
    assert np.allclose(x, pos(t), atol=1e-10 * cat.length_mm)
    assert np.allclose(xd, (pos(t + h) - pos(t - h)) / (2 * h), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("seed, kind", [(3, "plane"), (4, "sphere_out"), (6, "sphere_in"), (7, "sphere_in")])
def test_every_surface_kind_holds_its_static_contact_at_rest(seed, kind):
    """Planes and spheres (outside; inside: a chamber wall) through the same touch point with the same normal: started
    at rest at :func:`solve_contact`'s compliant equilibrium, the dynamics stay there with its normal force."""
    rng, cat, m, I, plane = _wall_case(seed)
    L = cat.length_mm
    p, nu = np.array(plane.point_mm), np.array(plane.normal)
    R = float(rng.uniform(2, 10)) * L
    k = plane.stiffness_n_per_mm
    surf = plane if kind == "plane" else Surface("sphere", tuple(p - R * nu if kind == "sphere_out" else p + R * nu),
                                                 radius_mm=R, inside=kind == "sphere_in", stiffness_n_per_mm=k,
                                                 tube_radius_mm=plane.tube_radius_mm)
    assert surf.gap(np.zeros(3)) > 0
    pk = pack_loads(cat, 1, currents_a=I[None], link_lengths_mm=m.lengths_mm[None])
    sc = solve_contact(m.broadcast(1), pk, surf)
    assert sc.equilibrium.converged[0] and sc.contact.active[0]
    sy = DynamicPRB(m, cat, Hydrodynamics(1.0, 1.2, 0.0, 2e-3), contact=TipContact(surf, k, 0.02, 0.3, 0.5))
    r = simulate(sy, CurrentsStep(0.0, I, I), 0.02, 1e-3, "sdirk2", theta0=sc.equilibrium.theta[0], rtol=1e-12)
    assert r.converged and np.abs(r.theta - sc.equilibrium.theta[0]).max() <= 1e-9
    assert np.allclose(r.contact[:, 0], sc.contact.normal_force_n[0], rtol=1e-8)
    assert np.allclose(r.contact[:, 4], sc.contact.gap_mm[0], rtol=1e-8)


def test_body_contact_under_base_motion_is_flagged(tmp_path):
    """A wall 3 mm beside the axis and a base swaying 3 mm toward it: the tube's body crosses the wall (only the tip
    is resisted): those steps are flagged with the reason, the summary warns; the tip never presses."""
    from mricath_cli import api

    cfg = _stage_config()
    cfg["contact"]["surface"]["point_mm"] = [0, 3, 0]
    cfg["dynamics"].update(t_end_s=0.12, currents={"step": {"time_s": 0.0, "before_a": [0, 0, 0], "after_a": [0, 0, 0]}},
                           base_motion={"sine": {"amplitude_mm": [0, 3, 0], "rotation_amplitude_rad": [0.05, 0, 0],
                                                 "frequency_hz": 2.0, "phase_rad": 0}})
    run = api.simulate(cfg, tmp_path / "x.h5", base_dir=tmp_path)
    sh = run.result[0] if isinstance(run.result, tuple) else run.result
    body = sh.extras["contact/body_contact"][0]
    assert body.any() and not body.all() and np.array_equal(~sh.valid_mask(), body)
    assert all("body contact" in sh.flag_reason[t] for t in np.flatnonzero(body))
    assert any("body contact" in w for w in run.summary.warnings)
    assert "never pressed" in run.summary.lines[-1] or any("never pressed" in x for x in run.summary.lines)
