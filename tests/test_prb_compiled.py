"""The compiled PRB Newton (issue 13): the same solves as the numpy batched path, case by case; per-case
conservative flags; results independent of the thread count; the currents-only load packing; the
stability test from the final Cholesky with min_eig read on demand."""

from __future__ import annotations

import numpy as np
import pytest

from mricath_cli.physics import loads as loads_mod
from mricath_cli.physics.prb.equilibrium import SolverOptions, evaluate, solve_cases, solve_equilibrium
from mricath_cli.physics.loads import LoadSet, PointWrench, pack_loads, stack_load_sets
from mricath_cli.physics.prb import PRBModel

COMPILED, NUMPY = SolverOptions(backend="compiled"), SolverOptions(backend="numpy")


def _currents_batch(catheter, n, B, rng, amp=0.3):
    m = PRBModel.uniform(catheter.tube, n).broadcast(B)
    cur = rng.uniform(-amp, amp, (B, catheter.n_coils))
    cur[0] = (0.0, 0.0, -0.2)  # anti-parallel side moment: straight is a saddle, escaped
    return m, pack_loads(catheter, B, cur, None, link_lengths_mm=m.lengths_mm)


def _mixed_batch(catheter, B, rng):
    """Coil currents plus, on some cases, tip forces and (non-conservative) world-fixed torques."""
    m = PRBModel.uniform(catheter.tube, 3).broadcast(B)
    cases = []
    for b in range(B):
        f = tuple(rng.normal(size=3) * 0.01) if b % 2 else (0.0, 0.0, 0.0)
        t = tuple(rng.normal(size=3) * 0.3) if b % 3 == 0 else (0.0, 0.0, 0.0)
        cases.append(LoadSet((PointWrench(catheter.length_mm, f, t),)))
    cur = rng.uniform(-0.1, 0.1, (B, catheter.n_coils))
    return m, pack_loads(catheter, B, cur, stack_load_sets(cases), link_lengths_mm=m.lengths_mm)


@pytest.mark.parametrize("n", [3, 9])
def test_compiled_matches_numpy_on_conservative_batches(catheter, rng, n):
    """Same iterations, θ to round-off: the compiled loop takes the numpy path's steps."""
    m, L = _currents_batch(catheter, n, 40, rng)
    a, b = solve_equilibrium(m, L, options=COMPILED), solve_equilibrium(m, L, options=NUMPY)
    assert a.converged.all() and b.converged.all()
    assert np.array_equal(a.iterations, b.iterations) and np.array_equal(a.restarts, b.restarts)
    for name in ("theta", "energy", "residual", "min_eig"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-11), name
    assert np.array_equal(a.stable, b.stable) and a.stable.all()


def test_compiled_matches_numpy_case_by_case_on_mixed_batches(catheter, rng):
    """World-fixed torques make only their own case non-conservative: each case solves as it would alone."""
    m, L = _mixed_batch(catheter, 12, rng)
    cons = L.conservative_cases
    assert cons.any() and not cons.all() and not L.conservative
    a = solve_equilibrium(m, L, options=COMPILED)
    for b in range(12):
        mb = PRBModel(m.lengths_mm[b:b + 1], m.stiffness_nmm_per_rad[b:b + 1])
        alone = solve_equilibrium(mb, L.take([b]), options=COMPILED)
        ref = solve_equilibrium(mb, L.take([b]), options=NUMPY)
        assert np.array_equal(alone.theta[0], a.theta[b])  # independent of the rest of the batch
        assert alone.iterations[0] == ref.iterations[0] and alone.converged[0] == ref.converged[0]
        assert np.abs(alone.theta - ref.theta).max() <= 1e-9
    # the numpy path splits the batch by the flags: its conservative cases match the compiled ones
    c = solve_equilibrium(m, L, options=NUMPY)
    assert np.array_equal(c.iterations[cons], a.iterations[cons])
    assert np.abs(c.theta[cons] - a.theta[cons]).max() <= 1e-9


def test_conservative_cases_flags(catheter):
    ws = stack_load_sets([LoadSet((PointWrench(50.0, (0.01, 0, 0)),)), LoadSet((PointWrench(50.0, torque_nmm=(0, 0.1, 0)),)),
                          LoadSet((PointWrench(50.0, (0.01, 0, 0), frame="body"),)), LoadSet(())])
    L = pack_loads(catheter, 4, None, ws, link_lengths_mm=np.full((4, 4), catheter.length_mm / 4))
    assert list(L.conservative_cases) == [True, False, False, True]


def test_batches_do_not_depend_on_the_thread_count(catheter, rng):
    numba = pytest.importorskip("numba")
    from mricath_cli.physics.prb.equilibrium import SERIAL_MAX_BATCH

    assert min(300, 150) > SERIAL_MAX_BATCH  # both batches take the parallel driver
    m, L = _currents_batch(catheter, 3, 300, rng, amp=0.1)  # > SERIAL_MAX_BATCH: chunks in parallel
    Lm = _mixed_batch(catheter, 150, rng)
    assert numba.config.NUMBA_NUM_THREADS >= 2  # conftest.py: two threads at least, also in an xdist worker
    before = numba.get_num_threads()
    try:
        out = []
        for t in (1, 2):
            numba.set_num_threads(t)
            out.append((solve_equilibrium(m, L, options=COMPILED), solve_equilibrium(*Lm, options=COMPILED)))
    finally:
        numba.set_num_threads(before)
    for r1, r2 in zip(*out):
        for name in ("theta", "iterations", "energy", "residual", "converged", "stable", "min_eig"):
            assert np.array_equal(getattr(r1, name), getattr(r2, name), equal_nan=name in ("min_eig", "energy")), name


def test_stability_from_cholesky_and_min_eig_on_demand(catheter, rng):
    """``stable`` comes from the final Cholesky; ``min_eig`` read later is the smallest eigenvalue of the
    symmetric tangent stiffness at θ (computed here independently)."""
    m, L = _currents_batch(catheter, 3, 20, rng)
    r = solve_equilibrium(m, L, options=COMPILED)
    J = evaluate(m.lengths_mm, m.stiffness_nmm_per_rad, r.theta, L).jacobian
    w = np.linalg.eigvalsh(0.5 * (J + np.swapaxes(J, 1, 2)))[:, 0]
    assert np.array_equal(r.min_eig, w) and np.array_equal(r.stable, w > 0)
    import pickle

    r2 = solve_equilibrium(m, L, options=COMPILED)
    assert np.array_equal(pickle.loads(pickle.dumps(r2)).min_eig, w)  # resolved before pickling


def test_unconverged_cases_are_reported(catheter):
    m, L = _currents_batch(catheter, 3, 10, np.random.default_rng(3))
    r = solve_equilibrium(m, L, options=SolverOptions(backend="compiled", max_iter=1, restarts=0))
    assert not r.converged.all() and np.all(np.isfinite(r.residual[~r.converged]))
    with pytest.raises(ValueError, match="backend"):
        solve_equilibrium(m, L, options=SolverOptions(backend="fast"))


@pytest.mark.parametrize("spread", [False, True, "two sets"])
@pytest.mark.parametrize("gravity", [True, False])
def test_currents_only_packing_is_the_general_packing(catheter, rng, spread, gravity):
    import dataclasses

    cath = catheter
    if spread == "two sets":
        cs = catheter.coil_sets[0]
        cath = dataclasses.replace(catheter, coil_sets=(cs, dataclasses.replace(cs, name="second", s_mm=cs.s_mm - 20.0)))
    elif spread:
        cs = [dataclasses.replace(c, spread=True, length_mm=max(c.length_mm, 5.0)) for c in catheter.coil_sets]
        cath = dataclasses.replace(catheter, coil_sets=tuple(cs))
    lengths = rng.uniform(10, 30, (5, 4))
    for cur in (rng.uniform(-0.1, 0.1, (5, cath.n_coils)), rng.uniform(-0.1, 0.1, cath.n_coils)):
        for _ in range(2):  # a cache miss, then a hit
            a = pack_loads(cath, 5, cur, None, link_lengths_mm=lengths, gravity=gravity)
            b = loads_mod._pack(cath, 5, cur, None, lengths, gravity)
            for f in ("s_mm", "f_world", "f_body", "tau_world", "tau_body", "mu_body", "b_field"):
                assert np.array_equal(getattr(a, f), getattr(b, f)), f
            assert (a.follower, a.conservative) == (b.follower, b.conservative)
    a.mu_body[:] = 1.0  # packed arrays are the caller's own
    assert not np.array_equal(pack_loads(cath, 5, cur, None, link_lengths_mm=lengths, gravity=gravity).mu_body, a.mu_body)


def test_public_api_single_solve_equals_batched(catheter, rng):
    model = PRBModel.uniform(catheter.tube, 3)
    cur = rng.uniform(-0.1, 0.1, (6, catheter.n_coils))
    batch = solve_cases(model, catheter, cur)
    for b in range(6):
        one = solve_cases(model, catheter, cur[b:b + 1])
        assert np.array_equal(one.theta[0], batch.theta[b]) and one.iterations[0] == batch.iterations[b]


def test_compiled_frame_quaternions_match_forward_kinematics(catheter, rng):
    from mricath_cli.physics._so3 import matrix_to_quat
    from mricath_cli.physics.prb import forward_kinematics, frame_quaternions

    for n in (1, 3, 9):
        model = PRBModel(rng.uniform(5, 20, (50, n + 1)), rng.uniform(0.1, 5, (50, n, 3)))
        th = rng.normal(size=(50, n, 3)) * rng.choice([1e-3, 0.3, 2.0], size=(50, 1, 1))  # series and closed form
        s = np.array([0.0, 7.5, 30.0, model.lengths_mm.sum(1).max()])
        x, R = forward_kinematics(model, th, s)
        x2, q2 = frame_quaternions(model, th, s)
        assert np.abs(x2 - x).max() <= 1e-12 and np.abs(q2 - matrix_to_quat(R)).max() <= 1e-12


def test_compiled_sum_is_numpys_pairwise_sum_bit_for_bit():
    """The line search's sums (``_newton._np_sum``) in numpy's order, so that its decisions match the numpy
    path's: every length from 0 to 700 and long ones (several levels of the pairwise tree), entries over 16
    orders of magnitude (where a sequential sum differs in the last bits on most lengths)."""
    from mricath_cli.physics.prb._newton import _np_sum

    rng = np.random.default_rng(7)
    for n in [*range(701), 1023, 1024, 1031, 4097, 100003]:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
        assert _np_sum(a) == a.sum(), n
