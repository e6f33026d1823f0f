"""The PRB parameter-optimization problem of paper Sec. IV-A, eq. (9), batched.

Two pieces:

* :class:`ParamSpace` maps the unit search cube [0, 1]^D to PRB parameters. The
  n+1 link lengths come from normalized proportions, so the length constraint
  (9b) Σ r = r_total holds exactly (to the last bit) for every particle, and every
  link is at least ``min_link_mm``. Stiffnesses are mapped (by default
  logarithmically) between their bounds.
* :class:`Objective` evaluates eq. (9a) for a whole swarm at once: all particles ×
  all load cases are solved in **one** call of the batched equilibrium solver
  (per-case PRB parameters), then compared with the reference at the reference
  points. A particle/load pair whose equilibrium does not converge gets a finite,
  large penalty instead of a silent value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics._so3 import quat_angle
from ..physics.catheter import Catheter
from ..physics.equilibrium import SolverOptions, solve_equilibrium
from ..physics.loads import WrenchArrays, pack_loads
from ..physics.prb import PRBModel, frame_quaternions


@dataclass(frozen=True)
class ParamSpace:
    """The unit search cube of an nR PRB model.

    Dimensions, in order: n+1 length proportions w_0..w_n, then the bending
    stiffness per joint (one per joint, or x and y per joint when
    ``separate_bend_xy``), then the twist stiffness per joint.

    Lengths (eq. 9b): r = m + (r_total − (n+1) m) · w / Σw with m = ``min_link_mm``;
    the rounding remainder of the sum goes to the longest link, so Σ r = r_total.
    """

    n: int
    total_length_mm: float
    min_link_mm: float
    bend_bounds: tuple[float, float]
    twist_bounds: tuple[float, float]
    separate_bend_xy: bool = False
    log_scale: bool = True
    rigid_spans: tuple[tuple[float, float], ...] = ()
    """Rigid sections [a, b] (mm): the proportions then share the *flexible* length, and the joints
    are mapped to arc length around the rigid sections (no joint inside one; docs/calibration.md)."""

    @property
    def flexible_length_mm(self) -> float:
        return self.total_length_mm - sum(b - a for a, b in self.rigid_spans)

    def __post_init__(self):
        if (self.n + 1) * self.min_link_mm >= self.flexible_length_mm:
            raise ValueError(f"(n+1)·min_link_mm = {(self.n + 1) * self.min_link_mm:g} mm leaves no length to distribute "
                             f"(r_total = {self.total_length_mm:g} mm)")

    @property
    def n_bend(self) -> int:
        return self.n * (2 if self.separate_bend_xy else 1)

    @property
    def dim(self) -> int:
        return (self.n + 1) + self.n_bend + self.n

    @property
    def names(self) -> list[str]:
        w = [f"w{i}" for i in range(self.n + 1)]
        if self.separate_bend_xy:
            b = [f"k_b{a}{i + 1}" for i in range(self.n) for a in "xy"]
        else:
            b = [f"k_b{i + 1}" for i in range(self.n)]
        return w + b + [f"k_t{i + 1}" for i in range(self.n)]

    # ---- unit cube → parameters -----------------------------------------------------
    def lengths(self, w: np.ndarray) -> np.ndarray:
        """Link lengths (P, n+1) from proportions ``w`` (P, n+1) in [0, 1] (eq. 9b exact)."""
        w = np.clip(np.asarray(w, float), 0.0, None)
        P = w.shape[0]
        tot = w.sum(axis=1, keepdims=True)
        prop = np.where(tot > 0, w / np.where(tot > 0, tot, 1.0), 1.0 / (self.n + 1))
        total = self.flexible_length_mm
        free = total - (self.n + 1) * self.min_link_mm
        r = self.min_link_mm + free * prop
        i = r.argmax(axis=1)
        r[np.arange(P), i] += total - r.sum(axis=1)
        if self.rigid_spans:  # joints at flexible positions, mapped around the rigid sections
            from ..physics.prb import flex_to_arc

            z = flex_to_arc(np.cumsum(r, axis=1)[:, :-1], list(self.rigid_spans))
            r = np.diff(np.concatenate([np.zeros((P, 1)), z, np.full((P, 1), self.total_length_mm)], axis=1), axis=1)
        return r

    def _k(self, t: np.ndarray, bounds) -> np.ndarray:
        lo, hi = bounds
        t = np.clip(t, 0.0, 1.0)
        if self.log_scale:
            return lo * (hi / lo) ** t
        return lo + (hi - lo) * t

    def _t(self, k: np.ndarray, bounds) -> np.ndarray:
        lo, hi = bounds
        t = np.log(k / lo) / np.log(hi / lo) if self.log_scale else (k - lo) / (hi - lo)
        return t

    def decode(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit-cube particles X (P, D) → lengths (P, n+1) in mm, stiffness (P, n, 3) in N·mm/rad."""
        X = np.atleast_2d(np.asarray(X, float))
        n = self.n
        r = self.lengths(X[:, : n + 1])
        kb = self._k(X[:, n + 1: n + 1 + self.n_bend], self.bend_bounds)
        kt = self._k(X[:, n + 1 + self.n_bend:], self.twist_bounds)
        k = np.empty((X.shape[0], n, 3))
        if self.separate_bend_xy:
            k[:, :, 0], k[:, :, 1] = kb[:, 0::2], kb[:, 1::2]
        else:
            k[:, :, 0] = k[:, :, 1] = kb
        k[:, :, 2] = kt
        return r, k

    def encode(self, lengths_mm, stiffness_nmm_per_rad) -> tuple[np.ndarray, bool]:
        """A point of the cube (D,) for given parameters, and whether they lie inside the bounds.

        Outside values are clipped to the cube. With tied bending the geometric mean of
        k_bx and k_by is used.
        """
        r = np.asarray(lengths_mm, float).reshape(-1)
        k = np.asarray(stiffness_nmm_per_rad, float).reshape(-1, 3)
        if r.size != self.n + 1 or k.shape[0] != self.n:
            raise ValueError(f"parameters of a {r.size - 1}R model do not fit a {self.n}R search space")
        inside = abs(r.sum() - self.total_length_mm) <= 1e-9 * self.total_length_mm
        if self.rigid_spans:
            from ..physics.prb import arc_to_flex

            zf = arc_to_flex(np.cumsum(r)[:-1], list(self.rigid_spans))
            r = np.diff(np.concatenate([[0.0], zf, [self.flexible_length_mm]]))
        free = self.flexible_length_mm - (self.n + 1) * self.min_link_mm
        w = (r - self.min_link_mm) / free
        inside = bool(np.all(w >= -1e-12) and inside)
        w = np.clip(w, 0.0, None)
        w = w / w.max() if w.max() > 0 else np.ones_like(w)
        kb = k[:, :2].reshape(-1) if self.separate_bend_xy else np.sqrt(k[:, 0] * k[:, 1])
        tb, tt = self._t(kb, self.bend_bounds), self._t(k[:, 2], self.twist_bounds)
        t = np.concatenate([tb, tt])
        inside = inside and bool(np.all((t >= -1e-12) & (t <= 1 + 1e-12)))
        return np.concatenate([w, np.clip(t, 0.0, 1.0)]), inside


@dataclass
class Targets:
    """Reference poses at the reference points, for the C usable load cases."""

    s_mm: np.ndarray  # (P,)
    point_names: list[str]
    positions_mm: np.ndarray  # (C, P, 3)
    quaternions_wxyz: np.ndarray  # (C, P, 4)
    case_names: list[str]
    case_groups: list[str]


@dataclass
class Breakdown:
    """Eq. (9a) for a batch of M models: terms per model, case and point."""

    cost: np.ndarray  # (M,) total objective (penalties included)
    position_term: np.ndarray  # (M, C, P) w_c α_i ‖x − x̄‖ / r_total (0 where penalized)
    orientation_term: np.ndarray  # (M, C, P) w_c β_i acos(|q·q̄|) / π (0 where penalized)
    penalty: np.ndarray  # (M, C) penalty of non-converged cases (0 elsewhere)
    converged: np.ndarray  # (M, C)
    position_error_mm: np.ndarray  # (M, C, P)
    angle_error_rad: np.ndarray  # (M, C, P) rotation angle between q and q̄ (= 2 acos|q·q̄|)

    @property
    def per_case(self) -> np.ndarray:
        """(M, C) objective per load case."""
        return self.position_term.sum(-1) + self.orientation_term.sum(-1) + self.penalty

    @property
    def per_point(self) -> np.ndarray:
        """(M, P) objective per reference point (penalties spread evenly over the points)."""
        P = self.position_term.shape[-1]
        return (self.position_term + self.orientation_term).sum(1) + self.penalty.sum(1)[:, None] / P

    def per_group(self, groups: list[str], case_groups: list[str]) -> np.ndarray:
        """(M, G) objective per load group."""
        pc = self.per_case
        cg = np.asarray(case_groups, dtype=object)
        return np.stack([pc[:, cg == g].sum(1) for g in groups], axis=1)


class Objective:
    """Eq. (9a) over all particles × load cases, one batched equilibrium solve per call.

    Parameters
    ----------
    catheter : the catheter (coil sets, gravity, field).
    space : the search space (for :meth:`__call__`).
    currents_a : (C, n_coils) currents per case, or None (all zero).
    wrenches : :class:`WrenchArrays` with batch C, or None.
    targets : reference poses at the points.
    alpha, beta : (P,) position / orientation weights per point.
    case_weights : (C,) weight of each case (group weights).
    options : equilibrium-solver options.
    penalty : a non-converged case costs ``penalty × w_c × Σ_i (2 α_i + β_i / 2)``, i.e.
        ``penalty`` times the largest value its eq. (9a) term can take (‖x − x̄‖ ≤ 2 r_total,
        acos(|q·q̄|) ≤ π/2): finite, and worse than any converged answer.
    """

    def __init__(self, catheter: Catheter, space: ParamSpace | None, currents_a, wrenches: WrenchArrays | None,
                 targets: Targets, alpha, beta, case_weights, options: SolverOptions, penalty: float = 10.0):
        self.catheter = catheter
        self.space = space
        self.targets = targets
        C = targets.positions_mm.shape[0]
        self.n_cases = C
        self.currents_a = None if currents_a is None else np.asarray(currents_a, float).reshape(C, -1)
        self.wrenches = wrenches
        self.alpha = np.asarray(alpha, float)
        self.beta = np.asarray(beta, float)
        self.case_weights = np.asarray(case_weights, float)
        self.options = options
        self.penalty_per_case = penalty * self.case_weights * float(np.sum(2.0 * self.alpha + 0.5 * self.beta))
        self.r_total = catheter.length_mm
        self.n_calls = 0
        self.n_solves = 0

    # ---- one batched call -----------------------------------------------------------
    def evaluate_models(self, lengths_mm: np.ndarray, stiffness_nmm_per_rad: np.ndarray) -> Breakdown:
        """Eq. (9a) for M models (lengths (M, n+1), stiffness (M, n, 3)): all M × C cases in one solve."""
        lengths = np.atleast_2d(np.asarray(lengths_mm, float))
        k = np.asarray(stiffness_nmm_per_rad, float).reshape(lengths.shape[0], -1, 3)
        M, C = lengths.shape[0], self.n_cases
        B = M * C
        Lr = np.repeat(lengths, C, axis=0)
        Kr = np.repeat(k, C, axis=0)
        cur = None if self.currents_a is None else np.tile(self.currents_a, (M, 1))
        wr = None
        if self.wrenches is not None:
            w = self.wrenches
            wr = WrenchArrays(w.s_mm, w.world, np.tile(w.force_n, (M, 1, 1)), np.tile(w.torque_nmm, (M, 1, 1)))
        model = PRBModel(Lr, Kr, "calibrate")
        loads = pack_loads(self.catheter, B, cur, wr, link_lengths_mm=Lr)
        res = solve_equilibrium(model, loads, None, self.options)
        self.n_calls += 1
        self.n_solves += B
        x, q = frame_quaternions(model, res.theta, self.targets.s_mm)
        P = self.targets.s_mm.size
        x = x.reshape(M, C, P, 3)
        q = q.reshape(M, C, P, 4)
        self.last_poses = (x, q)  # the M models' poses at the points (calibrate_intervals: vector residuals)
        dx = np.linalg.norm(x - self.targets.positions_mm[None], axis=-1)
        ang = quat_angle(q, self.targets.quaternions_wxyz[None])  # acos(|q·q̄|) ∈ [0, π/2]
        conv = (res.converged & np.all(np.isfinite(res.theta), axis=(1, 2))).reshape(M, C)
        conv &= np.all(np.isfinite(dx), axis=-1) & np.all(np.isfinite(ang), axis=-1)
        wc = self.case_weights[None, :, None]
        pos = np.where(conv[..., None], wc * self.alpha * dx / self.r_total, 0.0)
        ori = np.where(conv[..., None], wc * self.beta * ang / np.pi, 0.0)
        pen = np.where(conv, 0.0, self.penalty_per_case[None, :])
        cost = pos.sum(axis=(1, 2)) + ori.sum(axis=(1, 2)) + pen.sum(axis=1)
        return Breakdown(cost, pos, ori, pen, conv, np.where(conv[..., None], dx, np.nan),
                         np.where(conv[..., None], 2.0 * ang, np.nan))

    def evaluate_model(self, model: PRBModel) -> Breakdown:
        m = model.broadcast(1)
        return self.evaluate_models(m.lengths_mm, m.stiffness_nmm_per_rad)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Cost (P,) of unit-cube particles X (P, D) — the function handed to pyswarms."""
        r, k = self.space.decode(X)
        return self.evaluate_models(r, k).cost
