"""The tip maps a controller can use as its model (issue 26): a PRB (3R, 3R*, nR) with the compiled analytic
dx/du, the Cosserat rod (dx/du by forward differences, :class:`..inverse.RodForward`) and a linear map.

Each is a :class:`TipModel`: ``solve(u, state) -> (tip (3,), dx/du (3, n_coils), state, ok)``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .._arrays import kernel_array
from ..catheter import Catheter
from ..inverse.forward import coil_moment_columns
from ..loads import pack_loads
from ..prb.equilibrium import SolverOptions
from ..prb.kinematics import PRBModel


class TipModel(Protocol):
    n_coils: int
    name: str

    def solve(self, currents_a: np.ndarray, state) -> tuple[np.ndarray, np.ndarray, object, bool]: ...


class LinearTipModel:
    """x = x0 + A u: the plant and model of the analytic tests (the (1 − K)^k decay, the delay boundary)."""

    def __init__(self, A: np.ndarray, x0_mm=(0.0, 0.0, 0.0), name: str = "linear"):
        self.A = np.asarray(A, float)
        self.x0 = np.asarray(x0_mm, float)
        self.n_coils = self.A.shape[1]
        self.name = name

    def solve(self, currents_a, state):
        return self.x0 + self.A @ np.asarray(currents_a, float), self.A.copy(), None, True


class PackedPRB:
    """One PRB model on one catheter packed once for single-case solves of eq. (8) under currents and a world tip
    force: the load points' μ_body and f_world are linear in the currents and the force, so each solve fills them
    from per-unit bases and calls the compiled Newton (:func:`..prb._newton.solve_range`) directly. A case that
    does not converge there is solved by :func:`..prb.equilibrium.solve_cases` (continuation, restarts)."""

    def __init__(self, model: PRBModel, catheter: Catheter, options: SolverOptions | None = None):
        from ..loads import WrenchArrays
        from ..prb._kernel import workspace

        self.model = model.broadcast(1)
        self.catheter = catheter
        self.options = options or SolverOptions()
        self.n_coils = nc = catheter.n_coils
        self.n = self.model.n_joints
        lm = self.model.lengths_mm
        s_tip = np.array([float(catheter.length_mm)])

        def packed(u, f):
            w = WrenchArrays(s_tip, np.array([True]), np.asarray(f, float).reshape(1, 1, 3), np.zeros((1, 1, 3)))
            return pack_loads(catheter, 1, np.asarray(u, float)[None], w, link_lengths_mm=lm)

        zero = packed(np.zeros(nc), np.zeros(3))
        f64 = kernel_array
        self._mu_basis = f64(np.stack([packed(np.eye(nc)[k], np.zeros(3)).mu_body[0] for k in range(nc)]))
        self._f0 = f64(zero.f_world[0])
        self._f_basis = f64(np.stack([packed(np.zeros(nc), np.eye(3)[a]).f_world[0] - self._f0 for a in range(3)]))
        self._fixed = (f64(zero.s_mm), f64(zero.f_body), f64(zero.tau_world), f64(zero.tau_body), f64(zero.b_field))
        self._L, self._K = f64(lm), f64(self.model.stiffness_nmm_per_rad)
        self._ws = workspace(self.n)
        self._s_tip = float(catheter.length_mm)
        o = self.options
        self._kopts = (float(o.tol_residual_nmm), int(o.max_iter), float(o.max_step_rad), int(o.saddle_escapes))

    def loads(self, u, f):
        """(f_world (1, L, 3), μ_body (1, L, 3)) of currents ``u`` and a world tip force ``f``."""
        sh = self._f0.shape
        mub = (np.asarray(u, float) @ self._mu_basis.reshape(self.n_coils, -1)).reshape((1,) + sh)
        fw = (self._f0.reshape(-1) + np.asarray(f, float) @ self._f_basis.reshape(3, -1)).reshape((1,) + sh)
        return fw, mub

    def equilibrium(self, u, f, theta0) -> tuple[np.ndarray, bool]:
        """θ (n, 3) of eq. (8) from ``theta0`` (or straight) and whether it converged."""
        from ..loads import PackedLoads
        from ..prb._newton import solve_range

        n = self.n
        th0 = np.zeros((1, n, 3)) if theta0 is None else np.ascontiguousarray(np.reshape(theta0, (1, n, 3)), dtype=np.float64)
        fw, mub = self.loads(u, f)
        s, fb, tw, tb, bf = self._fixed
        out = (np.empty((1, n, 3)), np.empty(1, np.bool_), np.empty(1, np.int64), np.empty(1), np.empty(1),
               np.empty(1), np.empty(1, np.bool_), np.empty(1, np.bool_))
        solve_range(0, 1, self._L, self._K, th0, s, fw, fb, tw, tb, mub, bf, *self._kopts, *out)
        if out[1][0]:
            return out[0][0], True
        from ..prb.equilibrium import solve_equilibrium

        res = solve_equilibrium(self.model, PackedLoads(s, fw, fb, tw, tb, mub, bf), th0, self.options)
        return res.theta[0], bool(res.converged[0])

    def tip(self, theta) -> np.ndarray:
        from ._kernel import tip_position

        x = np.empty(3)
        tip_position(self._L[0], np.ascontiguousarray(theta, dtype=np.float64), self._s_tip, self._ws, x)
        return x


class PRBTipModel:
    """A PRB model's equilibrium tip (eq. 8, warm-started compiled Newton) and its analytic dx/du.

    dx/du is the implicit derivative of :func:`..inverse.forward.prb_sensitivity` in one compiled call
    (:func:`._kernel.tip_dxdu`); ``tests/test_control.py`` checks it against that function. No external
    wrench: a controller's model does not know the disturbances.
    """

    def __init__(self, model: PRBModel, catheter: Catheter, options: SolverOptions | None = None):
        self.packed = PackedPRB(model, catheter, options)
        self.n_coils = catheter.n_coils
        self.name = model.name
        s_c, m_c, k_c = coil_moment_columns(catheter)
        self._cols = (np.ascontiguousarray(s_c), np.ascontiguousarray(m_c), np.ascontiguousarray(k_c, dtype=np.int64))
        self._zero_f = np.zeros(3)

    def solve(self, currents_a, state):
        from ._kernel import tip_dxdu

        p = self.packed
        u = np.asarray(currents_a, float)
        th, ok = p.equilibrium(u, self._zero_f, state)
        if not ok:
            return np.full(3, np.nan), np.full((3, self.n_coils), np.nan), state, False
        fw, mub = p.loads(u, self._zero_f)
        s, fb, tw, tb, bf = p._fixed
        x, J = np.empty(3), np.empty((3, self.n_coils))
        ok = tip_dxdu(p._L[0], p._K[0], th, s[0], fw[0], fb[0], tw[0], tb[0], mub[0], bf[0], *self._cols, self.n_coils,
                      p._s_tip, p._ws, x, J)
        return x, J, th, bool(ok)


class RodTipModel:
    """The Cosserat rod as the controller's model: tip by :class:`..inverse.RodForward` (cold solves, the branch
    from the straight rod) and dx/du by forward differences warm-started from it."""

    def __init__(self, catheter: Catheter, params, step_a: float = 1e-6):
        from ..inverse.forward import RodForward

        self._fwd = RodForward(catheter, params, step_a=step_a)
        self.n_coils = catheter.n_coils
        self.name = "rod"

    def solve(self, currents_a, state):
        p = self._fwd.solve(np.asarray(currents_a, float), state, True)
        ok = bool(p.ok and p.jac is not None and np.all(np.isfinite(p.jac)))
        return p.tip_mm, p.jac, p.state, ok
