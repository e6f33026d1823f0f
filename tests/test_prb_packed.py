"""The single compiled entry point of ``solve_cases`` (issue 24: packed arguments, one numba call): the same
results as the existing compiled path (``equilibrium._solve_compiled``) on generated catheters, models, currents
and starts; the fallbacks (wrenches, per-case models, unconverged cases) take the existing path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mricath_cli.physics.prb import equilibrium as eq
from mricath_cli.physics.prb.equilibrium import SolverOptions, solve_cases
from mricath_cli.physics.loads import LoadSet, PointWrench, stack_load_sets
from mricath_cli.physics.prb import PRBModel

FIELDS = ("converged", "iterations", "restarts", "stable")


def _random_catheter(base, rng):
    """The test catheter with one coil set, two sets, or spread sets, and a random B0 direction and gravity."""
    kind = rng.integers(3)
    cs = base.coil_sets[0]
    if kind == 1:
        sets = (cs, dataclasses.replace(cs, name="second", s_mm=cs.s_mm - rng.uniform(5.0, 30.0)))
    elif kind == 2:
        sets = tuple(dataclasses.replace(c, spread=True, length_mm=max(c.length_mm, 5.0)) for c in base.coil_sets)
    else:
        sets = base.coil_sets
    return dataclasses.replace(base, coil_sets=sets)


def _random_model(cath, rng):
    n = int(rng.integers(1, 10))
    model = PRBModel.uniform(cath.tube, n)
    if rng.random() < 0.5:  # a non-uniform layout with its own stiffness
        L = model.lengths_mm * rng.uniform(0.7, 1.3, model.lengths_mm.shape)
        L *= model.lengths_mm.sum() / L.sum()
        model = PRBModel(L, model.stiffness_nmm_per_rad * rng.uniform(0.5, 2.0, model.stiffness_nmm_per_rad.shape))
    return model


def _same(a, b, tol=1e-14):
    """The same solve: θ to round-off (identical here; the existing path's coil moments come from a BLAS matmul,
    which may fuse multiply-adds where the kernel's loop does not), the same iterations and flags."""
    assert np.abs(a.theta - b.theta).max() <= tol
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for f in ("residual", "energy", "min_eig"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-15, equal_nan=True), f


def _existing(model, cath, cur, theta0=None, opts=None):
    opts = opts or SolverOptions()
    return eq._solve_compiled(model, cath, cur, None, theta0, opts, np.shape(cur)[0], 0.0)


@pytest.mark.parametrize("seed", range(12))
def test_packed_path_equals_the_compiled_path_on_generated_cases(catheter, seed):
    rng = np.random.default_rng(1000 + seed)
    cath = _random_catheter(catheter, rng)
    model = _random_model(cath, rng)
    B = int(rng.choice([1, 1, 3, 17]))
    cur = rng.uniform(-1, 1, (B, cath.n_coils)) * rng.choice([0.02, 0.1, 0.3])
    theta0 = None if rng.random() < 0.6 else rng.normal(scale=0.05, size=(model.n_joints, 3))
    plan = eq._fast_plan(model, cath, cur, None, theta0)
    assert plan is not None
    fast = eq._solve_packed(plan, cath, cur, theta0, SolverOptions(), B, 0.0)
    ref = _existing(model, cath, cur, theta0)
    pub = solve_cases(model, cath, cur, theta0=theta0)
    _same(pub, ref)
    if fast is None:  # an unconverged case: the public call took the path with the restarts
        assert not _existing(model, cath, cur, theta0, SolverOptions(restarts=0)).converged.all()
    else:
        _same(fast, ref)


def test_unconverged_case_falls_back_to_the_restarts(catheter, rng):
    model = PRBModel.uniform(catheter.tube, 3)
    cur = rng.uniform(-0.3, 0.3, (4, catheter.n_coils))
    opts = SolverOptions(max_iter=2, restarts=1)
    plan = eq._fast_plan(model, catheter, cur, None, None)
    assert eq._solve_packed(plan, catheter, cur, None, opts, 4, 0.0) is None  # two Newton steps do not converge
    r = solve_cases(model, catheter, cur, options=opts)
    _same(r, _existing(model, catheter, cur, None, opts))
    assert r.restarts.max() == 1


def test_ineligible_calls_take_the_existing_path(catheter, rng):
    model = PRBModel.uniform(catheter.tube, 3)
    cur = rng.uniform(-0.1, 0.1, (3, catheter.n_coils))
    ws = stack_load_sets([LoadSet((PointWrench(catheter.length_mm, (0.001, 0.0, 0.0)),))] * 3)
    assert eq._fast_plan(model, catheter, cur, ws, None) is None
    assert eq._fast_plan(model.broadcast(3), catheter, cur, None, None) is None  # per-case parameters
    assert eq._fast_plan(model, catheter, None, None, None) is None
    a = solve_cases(model.broadcast(3), catheter, cur)
    _same(a, _existing(model, catheter, cur))


@pytest.mark.parametrize("seed", range(6))
def test_packed_trajectory_equals_the_existing_trajectory(catheter, seed):
    """Warm-started trajectories (compare, actuate's evaluations): each case from the previous equilibrium, the
    same as the per-case ``solve_equilibrium`` loop, including the cases that need restarts."""
    rng = np.random.default_rng(2000 + seed)
    cath = _random_catheter(catheter, rng)
    model = _random_model(cath, rng)
    T = int(rng.integers(2, 12))
    cur = np.cumsum(rng.uniform(-1, 1, (T, cath.n_coils)), axis=0) * rng.choice([0.02, 0.1])
    opts = SolverOptions(max_iter=int(rng.choice([3, 60])), restarts=2)  # three steps: some cases need restarts
    a = solve_cases(model, cath, cur, options=opts, warm_start=True)
    b = eq._solve_cases_numpy(model, cath, cur, None, opts, True, None, T)
    _same(a, b)
    assert a.case_time_s.shape == (T,) and np.all(a.case_time_s >= 0)


def test_wrong_current_columns_raise_as_before(catheter, rng):
    model = PRBModel.uniform(catheter.tube, 3)
    bad = rng.uniform(-0.1, 0.1, (2, catheter.n_coils + 1))
    with pytest.raises(ValueError):
        _existing(model, catheter, bad)
    with pytest.raises(ValueError):
        solve_cases(model, catheter, bad)
    with pytest.raises(ValueError):
        solve_cases(model, catheter, bad, warm_start=True)


def test_packed_result_holds_the_state_of_the_dataclass_constructor(catheter, rng):
    """The fast path builds its EquilibriumResult without the dataclass __init__: the attributes that the
    constructor and defer_min_eig set, every field readable, min_eig filled on demand, and it pickles."""
    import pickle

    model = PRBModel.uniform(catheter.tube, int(rng.integers(1, 6)))
    cur = rng.uniform(-0.1, 0.1, (3, catheter.n_coils))
    fast = solve_cases(model, catheter, cur)
    keys = set(fast.__dict__)
    assert "_min_eig_fill" in keys  # min_eig not computed yet
    built = eq.EquilibriumResult(**{f.name: getattr(fast, f.name) for f in dataclasses.fields(eq.EquilibriumResult)})
    assert set(built.__dict__) | {"_min_eig_fill"} == keys
    _same(fast, _existing(model, catheter, cur))
    assert np.array_equal(pickle.loads(pickle.dumps(fast)).min_eig, fast.min_eig, equal_nan=True)
