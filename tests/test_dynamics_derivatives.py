"""Dynamic PRB (issue 25): the kernels against independent derivations — the Newton matrix against finite
differences of the residual, the recursive (Kirchhoff) inertial forces against Lagrange's equations of the
mass matrix, the kinetic energy against ½ θ̇ᵀ M θ̇, the base kinematics and the inputs."""

import numpy as np
import pytest

from mricath_cli.physics.prb._kernel import workspace
from mricath_cli.physics.dynamics import (BaseSine, CurrentsSine, CurrentsStep, CurrentsTable, DynamicPRB,
                                          Hydrodynamics, linearize)
from mricath_cli.physics.dynamics import _kernel as K
from mricath_cli.physics.dynamics.inputs import base_at_rest
from mricath_cli.physics._so3 import exp_so3, hat
from mricath_cli.physics.prb import layout

from _dynamics_cases import random_catheter, random_currents


def _system(seed, hydro, n=None):
    rng = np.random.default_rng(seed)
    cat = random_catheter(rng, coils=True, gravity=True)
    n = n or int(rng.integers(2, 6))
    return DynamicPRB(layout(cat, n, "centered"), cat, hydro), rng, n


def _args(sy, base, I):
    li = sy.inertia
    mub = sy.mu_body(I[None])[0]
    return (sy.lengths, sy.stiff, sy.kvc, base, li.mt, li.ma, li.ir, li.ip, li.drag_zeta_mm, li.drag_quad,
            li.drag_lin, sy.s, sy.fw, sy.fb, sy.tw, sy.tb, mub, sy.bf, sy.cp)


def _moving_base(rng):
    b = BaseSine(rng.normal(size=3) * 2, rng.normal(size=3) * 0.2, 1.3, 0.4)
    return b.states(np.array([0.37]))[0]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_newton_matrix_matches_finite_differences_of_the_residual(seed):
    sy, rng, n = _system(seed, Hydrodynamics(1.0, 1.2, 3e-8, 2e-3))
    base = _moving_base(rng)
    args = _args(sy, base, random_currents(rng, sy.catheter, 0.05))
    th_hat, v_hat = rng.normal(size=(n, 3)) * 0.3, rng.normal(size=(n, 3)) * 3
    A = rng.normal(size=(n, 3)) * 300
    alpha = 7e-4
    ws, dws = workspace(n), K.dyn_workspace(n)

    def R(a):
        res = np.empty(3 * n)
        K.residual(a, th_hat, v_hat, alpha, *args, np.empty(K.CS), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                   res, ws, dws)
        return res

    J = np.empty((3 * n, 3 * n))
    K.newton_matrix(A, th_hat, v_hat, alpha, *args, True, J, ws, dws)
    Jfd = np.empty_like(J)
    for k in range(3 * n):
        e = np.zeros(3 * n)
        e[k] = 1e-2
        Jfd[:, k] = (R(A + e.reshape(n, 3)) - R(A - e.reshape(n, 3))) / 2e-2
    assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(J).max()
    Js = np.empty_like(J)  # the simplified matrix differs by the left-out terms only: small at this step
    K.newton_matrix(A, th_hat, v_hat, alpha, *args, False, Js, ws, dws)
    assert 0 < np.abs(Js - J).max() < 0.1 * np.abs(J).max()


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_inertial_forces_satisfy_lagranges_equations_of_the_mass_matrix(seed):
    """With T = ½ θ̇ᵀ M(θ) θ̇ (M from the kernel at rest), Lagrange gives M θ̈ + Ṁ θ̇ − ½ ∂(θ̇ᵀ M θ̇)/∂θ; the
    recursive Newton–Euler/Kirchhoff forces (fixed base, no drag) must equal it — the Coriolis, centrifugal and
    added-mass (Munk) terms included."""
    ca = np.random.default_rng(100 + seed).uniform(0.0, 1.5)  # anisotropic added mass: Munk terms
    sy, rng, n = _system(seed, Hydrodynamics(float(ca), 0.0, 0.0, 0.0))
    I = np.zeros(sy.catheter.n_coils)
    th, v, a = rng.normal(size=(n, 3)) * 0.4, rng.normal(size=(n, 3)) * 2, rng.normal(size=(n, 3)) * 50
    Mf = lambda t: linearize(sy, t, I)[0]  # noqa: E731
    N = 3 * n
    h = 1e-6
    dM = np.empty((N, N, N))
    for k in range(N):
        e = np.zeros(N)
        e[k] = h
        dM[k] = (Mf(th + e.reshape(n, 3)) - Mf(th - e.reshape(n, 3))) / (2 * h)
    vv = v.ravel()
    lag = Mf(th) @ a.ravel() + np.einsum("kij,k,j->i", dM, vv, vv) - 0.5 * np.einsum("kij,i,j->k", dM, vv, vv)
    li = sy.inertia
    gen = np.empty((n, 3))
    z = np.zeros_like(li.drag_quad)
    ke = K.inertial_forces(sy.lengths, th, v, a, base_at_rest(1)[0], li.mt, li.ma, li.ir, li.ip, li.drag_zeta_mm, z, z,
                           gen, K.dyn_workspace(n))
    assert np.abs(gen.ravel() - lag).max() <= 1e-6 * np.abs(lag).max()
    assert np.isclose(ke, 0.5 * vv @ Mf(th) @ vv, rtol=1e-12)
    M = Mf(th)
    assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max()) and np.linalg.eigvalsh(M).min() > 0


def test_drag_damps_the_transverse_motion_only_and_dissipates():
    sy, rng, n = _system(7, Hydrodynamics(1.0, 1.2, 4e-8, 0.0))
    li = sy.inertia
    th, v = rng.normal(size=(n, 3)) * 0.3, rng.normal(size=(n, 3)) * 3
    g = np.empty((n, 3))
    K.inertial_forces(sy.lengths, th, v, np.zeros((n, 3)), base_at_rest(1)[0], li.mt, li.ma, li.ir, li.ip,
                      li.drag_zeta_mm, li.drag_quad, li.drag_lin, g, K.dyn_workspace(n))
    g0 = np.empty((n, 3))
    z = np.zeros_like(li.drag_quad)
    K.inertial_forces(sy.lengths, th, v, np.zeros((n, 3)), base_at_rest(1)[0], li.mt, li.ma, li.ir, li.ip,
                      li.drag_zeta_mm, z, z, g0, K.dyn_workspace(n))
    power = -((g - g0) * v).sum()  # the drag's power −Q_drag·θ̇ is ≤ 0: g − g0 = −Q_drag
    assert power < 0
    v_twist = np.zeros((n, 3))
    v_twist[:, 2] = 1.0  # pure twist of a straight catheter: no normal velocity, no drag
    K.inertial_forces(sy.lengths, np.zeros((n, 3)), v_twist, np.zeros((n, 3)), base_at_rest(1)[0], li.mt, li.ma, li.ir,
                      li.ip, li.drag_zeta_mm, li.drag_quad, li.drag_lin, g, K.dyn_workspace(n))
    K.inertial_forces(sy.lengths, np.zeros((n, 3)), v_twist, np.zeros((n, 3)), base_at_rest(1)[0], li.mt, li.ma, li.ir,
                      li.ip, li.drag_zeta_mm, z, z, g0, K.dyn_workspace(n))
    assert np.abs(g - g0).max() == 0.0


def test_base_states_are_the_derivatives_of_the_pose():
    rng = np.random.default_rng(8)
    b = BaseSine(rng.normal(size=3) * 3, rng.normal(size=3) * 0.5, 2.1, 0.3)
    t, h = 0.23, 1e-5
    s, sp, sm = (b.states(np.array([x]))[0] for x in (t, t + h, t - h))
    R, Rp, Rm = (x[9:18].reshape(3, 3) for x in (s, sp, sm))
    assert np.allclose(s[3:6], (sp[:3] - sm[:3]) / (2 * h), rtol=1e-7)
    assert np.allclose(s[6:9], (sp[3:6] - sm[3:6]) / (2 * h), rtol=1e-6)
    assert np.allclose(hat(s[18:21]), (Rp - Rm) / (2 * h) @ R.T, atol=1e-7 * np.abs(s[18:21]).max())
    assert np.allclose(s[21:24], (sp[18:21] - sm[18:21]) / (2 * h), rtol=1e-6, atol=1e-9)
    assert np.allclose(R, exp_so3(b.rotation_amplitude_rad * np.sin(2 * np.pi * 2.1 * t + 0.3)))


def test_currents_inputs():
    tab = CurrentsTable(np.array([0.0, 0.1, 0.3]), np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 2.0]]))
    assert np.allclose(tab.at([0.0, 0.05, 0.1, 0.2, 0.3]), [[0, 1], [0.5, 0.5], [1, 0], [1, 1], [1, 2]])
    with pytest.raises(ValueError, match="covers"):
        tab.at([0.31])
    with pytest.raises(ValueError):
        CurrentsTable(np.array([0.0, 0.0]), np.zeros((2, 1)))
    st = CurrentsStep(0.1, np.array([0.0]), np.array([2.0]))
    assert np.allclose(st.at([0.0, 0.0999, 0.1, 1.0]).ravel(), [0, 0, 2, 2])
    sn = CurrentsSine(np.array([0.1]), np.array([0.2]), np.array([5.0]), np.array([0.0]))
    assert np.allclose(sn.at([0.05]).ravel(), 0.1 + 0.2 * np.sin(2 * np.pi * 0.25))
