"""The compiled multiple-shooting kernels (physics/rod/_kernel.py) against the numpy reference.

The numpy ``rod._residual`` / ``rod._residual_and_jacobian`` assemble the dense shooting system;
the compiled kernels never form it. They must give the same residual, the same Jacobian blocks,
a Newton step that solves the dense system, and a determinant sign that tracks the dense one.
"""

from __future__ import annotations

import numpy as np
import pytest

from mricath_cli.physics.rod import shooting as R
from mricath_cli.physics._threads import run_ranges
from mricath_cli.physics.rod._kernel import condensed_step, jacobian_blocks, jacobian_sign_range
from mricath_cli.physics._so3 import exp_so3
from mricath_cli.physics.loads import LoadSet, PointWrench, stack_load_sets


def _problem(catheter, seed, segments=6, shearable=False, curved=False):
    rng = np.random.default_rng(seed)
    p = R.RodParams(segments=segments, shearable=shearable,
                    intrinsic_curvature_per_mm=(0.002, -0.001, 0.0005) if curved else (0.0, 0.0, 0.0))
    L = catheter.length_mm
    wr = stack_load_sets([LoadSet((PointWrench(0.6 * L, (0.01, -0.02, 0.005), (0.1, 0.0, -0.05), "body"),
                                   PointWrench(L, (0.003, 0.004, -0.002), (0.0, 0.05, 0.02), "world")))])
    rod, ld = R._setup(catheter, rng.normal(scale=0.1, size=(1, catheter.n_coils)), wr, p, 1)
    ld = ld.with_lam([rng.uniform(0.3, 1.0)])
    Y = R._unloaded(rod, 1)
    Y[0, :, 0:3] += rng.normal(scale=0.02, size=(rod.M, 3))
    Y[0, :, 3:12] = (Y[0, :, 3:12].reshape(rod.M, 3, 3) @ exp_so3(rng.normal(scale=0.3, size=(rod.M, 3)))).reshape(rod.M, 9)
    Y[0, :, 12:18] = rng.normal(scale=2.0, size=(rod.M, 6))
    return rod, ld, Y, p


def _blocks(rod, ld, Y, p):
    M = rod.M
    N = 12 * (M - 1) + 6
    A, r = np.zeros((M, 12, 12)), np.zeros(N)
    args = R._kernel_args(rod, ld)
    jacobian_blocks(Y[0], args[0][0], *args[1:4], *(a[0] for a in args[4:11]), *args[11:], p.fd_step, A, r)
    return A, r


def _dense(A):
    """Assemble the dense shooting Jacobian from the blocks (columns: base wrench, Y_1 … Y_{M−1})."""
    M = A.shape[0]
    N = 12 * (M - 1) + 6
    J = np.zeros((N, N))
    for k in range(M):
        c0, cs = (0, slice(6, 12)) if k == 0 else (6 + 12 * (k - 1), slice(0, 12))
        nc = 6 if k == 0 else 12
        if k < M - 1:
            J[12 * k:12 * k + 12, c0:c0 + nc] = A[k][:, cs]
            J[12 * k + np.arange(12), 6 + 12 * k + np.arange(12)] = -1.0
        else:
            J[12 * k:12 * k + 6, c0:c0 + nc] = A[k][6:12, cs]
    return J


@pytest.mark.parametrize("seed, shearable, curved", [(0, False, False), (1, True, False), (2, False, True)])
def test_compiled_jacobian_matches_numpy_reference(catheter, seed, shearable, curved):
    rod, ld, Y, p = _problem(catheter, seed, shearable=shearable, curved=curved)
    A, r = _blocks(rod, ld, Y, p)
    r_ref, J_ref = R._residual_and_jacobian(Y, rod, ld, p.fd_step)
    assert np.allclose(r, r_ref[0], rtol=1e-12, atol=1e-12)
    assert np.allclose(r, R._residual(Y, rod, ld)[0], rtol=1e-12, atol=1e-12)
    assert np.allclose(_dense(A), J_ref[0], rtol=1e-6, atol=1e-6 * np.abs(J_ref).max())


def test_jacobian_blocks_against_central_differences(catheter):
    """The forward-difference blocks agree with central differences of the residual (O(ε²), independent)."""
    rod, ld, Y, p = _problem(catheter, 3)
    A, _ = _blocks(rod, ld, Y, p)
    J = _dense(A)
    M = rod.M
    h = 1e-6
    for col in (0, 4, 7, 6 + 12 * (M - 2) + 2, 6 + 12 * (M - 2) + 10):  # base n, base m, θ and m of later segments
        e = np.zeros(J.shape[1])
        e[col] = h
        dp, dm = R._unflat(e[None], M), R._unflat(-e[None], M)
        fc = (R._residual(R._retract(Y, dp), rod, ld) - R._residual(R._retract(Y, dm), rod, ld))[0] / (2 * h)
        assert np.allclose(J[:, col], fc, atol=2e-5 * max(1.0, np.abs(fc).max())), col


@pytest.mark.parametrize("segments", [1, 2, 6, 24])
def test_condensed_step_solves_the_dense_system(catheter, segments):
    rod, ld, Y, p = _problem(catheter, 10 + segments, segments=segments)
    A, r = _blocks(rod, ld, Y, p)
    J = _dense(A)
    delta = np.zeros(r.size)
    ok, sign = condensed_step(A, r, delta)
    assert ok
    ref = np.linalg.solve(J, -r)
    assert np.abs(delta - ref).max() <= 1e-9 * max(1.0, np.abs(ref).max())
    assert np.abs(J @ delta + r).max() <= 1e-9 * max(1.0, np.abs(r).max())


def test_condensed_determinant_sign_tracks_the_dense_one(catheter):
    """det J = c_M det S with c_M fixed by the number of segments: the sign ratio is constant."""
    for segments in (3, 8):
        ratios = set()
        for seed in range(8):
            rod, ld, Y, p = _problem(catheter, 100 + seed, segments=segments)
            A, r = _blocks(rod, ld, Y, p)
            s_dense = np.linalg.slogdet(_dense(A))[0]
            out, par = np.zeros(1), np.zeros(1)
            jacobian_sign_range(0, 1, Y, *R._kernel_args(rod, ld), p.fd_step, out)  # on this thread, and on the pool
            run_ranges(jacobian_sign_range, 1, (Y, *R._kernel_args(rod, ld), p.fd_step, par), serial_max=0, min_size=1,
                       tasks_per_thread=1)
            assert out[0] in (-1.0, 1.0) and par[0] == out[0]
            ratios.add(s_dense * out[0])
        assert len(ratios) == 1, segments


def test_singular_system_is_reported_not_solved():
    A = np.zeros((3, 12, 12))
    delta = np.zeros(12 * 2 + 6)
    ok, _ = condensed_step(A, np.ones(delta.size), delta)
    assert not ok


def test_compiled_sampling_matches_numpy_rk4_and_svd_projection(catheter):
    """Shapes at arbitrary arc lengths: the compiled sampler against numpy RK4 + the SVD polar factor."""
    rod, ld, Y, p = _problem(catheter, 5, segments=5, curved=True)
    ld.mud = np.random.default_rng(1).normal(size=ld.fd.shape)  # a spread coil couple too
    s_mm = np.concatenate([[0.0], np.sort(np.random.default_rng(0).uniform(0, rod.L, 17)), [rod.L]])
    x, Rm = R._sample(Y, rod, ld, s_mm)
    s = s_mm / rod.L
    k = np.clip(np.searchsorted(rod.nodes, s, side="right") - 1, 0, rod.M - 1)
    lam = ld.lam[:, None, None]
    y = R._rk4_numpy(Y[:, k], (s - rod.nodes[k])[None, :, None], lam * ld.fd[:, k], lam * ld.mud[:, k], rod, rod.steps)
    U, _, Vt = np.linalg.svd(y[..., 3:12].reshape(1, s.size, 3, 3))
    assert np.allclose(x, y[..., 0:3] * rod.L, rtol=0, atol=1e-12 * rod.L)
    assert np.allclose(Rm, U @ Vt, rtol=0, atol=1e-12)
    assert np.allclose(Rm @ np.swapaxes(Rm, -1, -2), np.eye(3), atol=1e-14)


def test_batched_rod_solves_do_not_depend_on_the_thread_count(catheter):
    """Cases run in ranges on a pool of numba's thread count (_threads.run_ranges); each is solved by the same
    serial steps, so the result is bit-identical with one thread or all of them."""
    import numba

    from mricath_cli.physics.rod import solve_rod

    U = np.random.default_rng(4).uniform(-0.1, 0.1, size=(6, catheter.n_coils))
    s = np.linspace(0, catheter.length_mm, 11)
    assert numba.config.NUMBA_NUM_THREADS >= 2  # conftest.py: two threads at least, also in an xdist worker
    n0 = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = solve_rod(catheter, U, None, s)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = solve_rod(catheter, U, None, s)
    finally:
        numba.set_num_threads(n0)
    assert one.converged.all()
    single = solve_rod(catheter, U[2:3], None, s)  # one case: on the calling thread, no pool
    for a in ("positions_mm", "rotations", "state", "iterations", "stable", "residual"):
        assert np.array_equal(getattr(one, a), getattr(many, a)), a
        assert np.array_equal(getattr(single, a)[0], getattr(many, a)[2]), a
