"""Fill numba's on-disk cache (the kernels use ``cache=True``) before the xdist workers start, so that they load
the compiled kernels instead of each compiling the same ones at once (conftest.py: pytest_configure).

``python tests/_warm_numba.py prb`` compiles the PRB kernels (serial and parallel drivers, currents alone and
with tip wrenches); ``rod`` the Cosserat rod's; ``dynamics`` the dynamic PRB's; ``elastica`` PyElastica's (the
dynamics' independent reference). They run side by side: on two cores they end together, at about half the sum of
their compile times (no one of them is longer than that half).
Nothing here is a test: a kernel left out is compiled by the first test that needs it, as before.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_CACHED = "prb: shared kernels cached"  # what the prb part prints once the kernels it shares are cached


def _catheter():
    from mricath_cli.config import CatheterConfig, load_config

    return load_config(CatheterConfig, ROOT / "configs" / "catheter.yaml")[0].to_physics()


def warm_prb() -> None:
    from mricath_cli.physics.prb import SERIAL_MAX_BATCH, SolverOptions, solve_equilibrium
    from mricath_cli.physics.loads import LoadSet, PointWrench, pack_loads, stack_load_sets
    from mricath_cli.physics.prb import PRBModel

    cat, rng, opts = _catheter(), np.random.default_rng(0), SolverOptions(backend="compiled")
    # first the case kernel the dynamic PRB shares (eval_case, reached through evaluate): conftest starts the
    # dynamics part once this line says it is in the cache, so that it loads it instead of compiling it again
    from mricath_cli.physics.prb.equilibrium import evaluate

    m = PRBModel.uniform(cat.tube, 3).broadcast(2)
    evaluate(m.lengths_mm, m.stiffness_nmm_per_rad, np.zeros((2, 3, 3)),
             pack_loads(cat, 2, np.zeros((2, cat.n_coils)), None, link_lengths_mm=m.lengths_mm))
    print(SHARED_CACHED, flush=True)
    for n in (3, 9):
        for B in (2, SERIAL_MAX_BATCH + 4):
            m = PRBModel.uniform(cat.tube, n).broadcast(B)
            cur = rng.uniform(-0.1, 0.1, (B, cat.n_coils))
            wr = stack_load_sets([LoadSet((PointWrench(cat.length_mm, (0.004, -0.002, 0.0), (0.0, 0.0, 0.1)),))] * B)
            for w in (None, wr):
                solve_equilibrium(m, pack_loads(cat, B, cur, w, link_lengths_mm=m.lengths_mm), options=opts)
    # also what the stages call (as mricath_cli.bench.prb's compile probe): a shared model, single and warm-started
    # trajectories, per-case models, the stability eigenvalue on demand, the frames
    from mricath_cli.physics.prb import frame_quaternions, solve_cases

    m = PRBModel.uniform(cat.tube, 3)
    cur = np.full((2, cat.n_coils), 0.05)
    solve_cases(m, cat, cur[:1]).min_eig
    solve_cases(m, cat, cur, warm_start=True).min_eig
    r = solve_cases(m.broadcast(2), cat, cur)
    frame_quaternions(m, r.theta, np.linspace(0.0, cat.length_mm, 5))
    from mricath_cli.physics.inverse import prb_sensitivity  # actuate's implicit derivative, with a tip wrench

    w1 = stack_load_sets([LoadSet((PointWrench(cat.length_mm, (0.004, -0.002, 0.0)),))])
    r1 = solve_cases(m, cat, cur[:1], w1)
    prb_sensitivity(m, cat, r1.theta, cur[:1], w1)
    warm_inverse_and_control(cat, m)
    for B in (2, SERIAL_MAX_BATCH + 4):  # numpy backend, conservative loads: the compiled Cholesky step
        mb = PRBModel.uniform(cat.tube, 3).broadcast(B)
        solve_equilibrium(mb, pack_loads(cat, B, rng.uniform(-0.1, 0.1, (B, cat.n_coils)), None,
                                         link_lengths_mm=mb.lengths_mm), options=SolverOptions(backend="numpy"))
    from mricath_cli.vision.centerline import track  # and the reconstruction's centreline tracker

    img = np.full((64, 64), 0.2, np.float32)
    img[30:34, 4:60] = 1.0
    track(img, (6.0, 32.0), (1.0, 0.0), 2.0, 1.0)


def warm_inverse_and_control(cat, m) -> None:
    """actuate's tip-path inverse (the PRB forward model) and the controller's compiled tip map dx/du."""
    from mricath_cli.physics.control.models import PRBTipModel
    from mricath_cli.physics.inverse import InverseOptions, PRBForward, solve_tip_path
    from mricath_cli.physics.prb import forward_kinematics, solve_cases

    u = np.array([[0.04, 0.02, -0.03], [0.05, 0.01, -0.02]])
    res = solve_cases(m, cat, u, warm_start=True)
    targets = forward_kinematics(m.broadcast(2), res.theta, [cat.length_mm])[0][:, 0]
    solve_tip_path(PRBForward(m, cat), targets, options=InverseOptions(max_current_a=0.3))
    PRBTipModel(m, cat).solve(u[0], None)
    from mricath_cli.physics.control import prb_tip_map  # the quasi-static plant's tip (control's compiled FK)

    prb_tip_map(m, cat)(u[0], np.zeros(3), None)


def warm_rod() -> None:
    from mricath_cli.physics.rod import solve_rod

    cat = _catheter()
    U = np.random.default_rng(4).uniform(-0.1, 0.1, size=(6, cat.n_coils))
    s = np.linspace(0, cat.length_mm, 11)
    solve_rod(cat, U, None, s)
    solve_rod(cat, U[:1], None, s)
    warm_vision()


def warm_vision() -> None:
    """The reconstruction's small kernels that most vision tests reach (fold test, B-spline design); both xdist
    workers would otherwise compile them."""
    from mricath_cli.vision.frame import fold_mask
    from mricath_cli.vision.stereo import _design, _knots

    t = np.linspace(0.0, 1.0, 40)
    fold_mask(np.stack([100 * t, 20 * np.sin(6 * t)], axis=1), 3.0)
    _design(t, _knots(8), 8)


def warm_dynamics() -> None:
    """The dynamic PRB's kernels (issue 25): both integrators, the Newton matrix and the linearization."""
    from mricath_cli.physics.dynamics import CurrentsStep, DynamicPRB, Hydrodynamics, modal_analysis, simulate
    from mricath_cli.physics.prb import layout

    cat = _catheter()
    sy = DynamicPRB(layout(cat, 3, "centered"), cat, Hydrodynamics(1.0, 1.2, 1e-8, 1e-3))
    step = CurrentsStep(0.0, np.zeros(3), np.array([0.05, 0.0, 0.0]))
    for method in ("midpoint", "sdirk2"):
        simulate(sy, step, 0.004, 0.002, method, exact_newton=method == "sdirk2")
    modal_analysis(sy, np.zeros((3, 3)), np.zeros(3))
    from mricath_cli.physics.contact import Surface  # the tip contact's state (the modal analysis in contact)
    from mricath_cli.physics.dynamics import TipContact

    tc = TipContact(Surface("plane", (0.0, 0.0, -1.0), (0.0, 0.0, 1.0)), 1.0, 0.0)
    modal_analysis(DynamicPRB(sy.model, cat, sy.hydro, contact=tc), np.zeros((3, 3)), np.zeros(3))


def warm_elastica() -> None:
    """PyElastica's own kernels (cached in its site-packages on first use; a fresh venv compiles them, ~20 s): the
    step of tests/test_dynamics_elastica.py for a few time steps, when pyelastica is installed."""
    try:
        import elastica  # noqa: F401
    except ImportError:
        return
    from mricath_cli.bench._elastica_ref import run_step, validation_case

    rc = validation_case(_catheter(), 0.03)[3]
    run_step(rc, 2e-4, 12, 5e-5, 2)


if __name__ == "__main__":
    {"prb": warm_prb, "rod": warm_rod, "dynamics": warm_dynamics, "elastica": warm_elastica}[sys.argv[1]]()
