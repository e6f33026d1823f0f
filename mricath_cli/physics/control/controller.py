"""The controller of a closed-loop simulation (issue 26): resolved-rate / damped least squares on the tip error.

At each measurement the controller solves its model at the currents it commands (warm-started), takes the
analytic dx/du there (:mod:`.models`) and steps the currents by

    Δu = K · J⁺_λ · E (r − y),      J⁺_λ = Σ_i σ_i / (σ_i² + λ²) v_i u_iᵀ   (SVD of E J),

with E the matched components (the whole position, or a plane's basis), λ² = damping · σ_max² and singular
values below ``rank_rtol`` · σ_max dropped (the coil set makes no torque about B0: dx/du has rank 2 on a
straight-ish catheter). The correction is integrated, added to the optional feed-forward currents u_ff(t)
(the open-loop inverse of the model along the path), clipped to ±max_current_a (the integrator is held back to
the clipped value: no wind-up); the slew limit acts on the currents applied (:mod:`.loop`).

Optional Broyden correction: J = J_model + D, and after each measurement whose currents moved
(‖Δu‖ ≥ broyden_min_step_a), D ← D + β (Δy − J Δu) Δuᵀ / ΔuᵀΔu (good Broyden, a rank-one secant update), with
‖D‖_F capped at broyden_max_ratio · ‖J_model‖_F.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .models import TipModel


@dataclass(frozen=True)
class ControllerOptions:
    gain: float = 0.5
    """K: the fraction of the (model-predicted) error removed per measurement."""
    damping: float = 1e-4
    """λ² relative to the largest squared singular value of E dx/du."""
    rank_rtol: float = 1e-6
    max_current_a: float = 0.3
    broyden: bool = False
    broyden_weight: float = 0.5
    broyden_min_step_a: float = 0.01
    broyden_max_ratio: float = 0.5
    """‖D‖_F is capped at this × ‖J_model‖_F (a secant from noisy, disturbed measurements must not swamp the model)."""


def damped_pinv(J: np.ndarray, damping: float, rank_rtol: float) -> tuple[np.ndarray, float, int]:
    """J⁺_λ = Σ_i σ_i/(σ_i² + λ²) v_i u_iᵀ (n, m) of J (m, n), λ² = damping · σ_max², σ_i < rank_rtol · σ_max dropped;
    (matrix, smallest kept σ, rank)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    if s.size == 0 or not s[0] > 0:
        return np.zeros((J.shape[1], J.shape[0])), 0.0, 0
    keep = s > rank_rtol * s[0]
    g = np.where(keep, s / (s * s + damping * s[0] ** 2), 0.0)
    return (Vt.T * g) @ U.T, float(s[keep][-1]), int(keep.sum())


@dataclass
class ControllerUpdate:
    """One controller update (recorded as the controller state)."""

    u_cmd_a: np.ndarray  # (n_coils,) commanded currents after the update
    u_ff_a: np.ndarray  # (n_coils,) the feed-forward part
    error_mm: np.ndarray  # (m,) matched error E (r − y) used
    model_tip_mm: np.ndarray  # (3,) the model's tip at the commanded currents (before the step)
    sigma_min: float  # smallest kept singular value of E J, mm/A
    rank: int
    broyden_norm: float  # ‖D‖_F, mm/A
    model_ok: bool
    saturated: bool
    gain_matrix: np.ndarray | None = None  # (n_coils, m) G: Δu = K G e (the damped pseudo-inverse used)


@dataclass
class DLSController:
    """Resolved-rate control with a model (:class:`.models.TipModel`); ``basis`` (m, 3): the matched components;
    ``feedforward(t) -> u_ff`` or None."""

    model: TipModel
    options: ControllerOptions
    basis: np.ndarray = field(default_factory=lambda: np.eye(3))
    feedforward: Callable[[float], np.ndarray] | None = None
    u_cmd: np.ndarray = field(init=False)
    _fb: np.ndarray = field(init=False)
    _state: object = field(init=False, default=None)
    _D: np.ndarray = field(init=False)
    _D_norm: float = field(init=False, default=0.0)  # ‖_D‖_F, computed where _D changes (not at every update)
    _last: tuple | None = field(init=False, default=None)
    _pinv: tuple | None = field(init=False, default=None)  # (key, the damped pseudo-inverse of the last Jacobian)

    def __post_init__(self):
        self.reset()

    def reset(self, t_s: float = 0.0) -> None:
        nc = self.model.n_coils
        self._fb = np.zeros(nc)
        self._D = np.zeros((3, nc))
        self._D_norm = 0.0
        self._state, self._last = None, None
        self.u_cmd = self._ff(t_s)

    def _ff(self, t_s: float) -> np.ndarray:
        if self.feedforward is None:
            return np.zeros(self.model.n_coils)
        return np.clip(np.asarray(self.feedforward(t_s), float), -self.options.max_current_a, self.options.max_current_a)

    def gain_matrix(self, J: np.ndarray) -> tuple[np.ndarray, float, int]:
        """J⁺_λ (n_coils, m) of the matched Jacobian J (m, n_coils); (matrix, smallest kept σ, rank). The last one is
        kept: a Jacobian equal bit for bit to the last (a linear model's, every frame) gets the same result, read-only,
        without its SVD."""
        J = np.asarray(J, float)
        key = (J.shape, J.tobytes(), self.options.damping, self.options.rank_rtol)
        if self._pinv is None or self._pinv[0] != key:
            G, smin, rank = damped_pinv(J, self.options.damping, self.options.rank_rtol)
            G.flags.writeable = False
            self._pinv = (key, (G, smin, rank))
        return self._pinv[1]

    def update(self, t_s: float, target_mm: np.ndarray, measured_mm: np.ndarray, u_at_frame_a: np.ndarray) -> ControllerUpdate:
        """The new commanded currents from the measurement ``measured_mm`` of the frame taken under ``u_at_frame_a``
        (the error against ``target_mm``, the target when the frame was taken)."""
        o = self.options
        x_m, J_m, state, ok = self.model.solve(self.u_cmd, self._state)
        if ok:
            self._state = state
        if o.broyden and ok:
            self._broyden(J_m, measured_mm, u_at_frame_a)
        e = self.basis @ (np.asarray(target_mm, float) - np.asarray(measured_mm, float))
        G = None
        if ok and np.all(np.isfinite(e)):
            G, smin, rank = self.gain_matrix(self.basis @ (J_m + self._D))
            self._fb = self._fb + o.gain * (G @ e)
        else:
            smin, rank = float("nan"), 0
        ff = self._ff(t_s)
        u = ff + self._fb
        clipped = np.clip(u, -o.max_current_a, o.max_current_a)
        sat = bool(np.any(clipped != u))
        self._fb = clipped - ff  # no wind-up: the integrator holds what is applied
        self.u_cmd = clipped
        return ControllerUpdate(clipped.copy(), ff, e, np.asarray(x_m, float), smin, rank,
                                self._D_norm, bool(ok), sat, G)

    def feedforward_only(self, t_s: float) -> np.ndarray:
        """Between measurements the feed-forward moves on: u = u_ff(t) + the integrated correction."""
        if self.feedforward is None:
            return self.u_cmd
        self.u_cmd = np.clip(self._ff(t_s) + self._fb, -self.options.max_current_a, self.options.max_current_a)
        return self.u_cmd

    def _broyden(self, J_m: np.ndarray, y: np.ndarray, u: np.ndarray) -> None:
        if self._last is not None:
            y0, u0 = self._last
            du = np.asarray(u, float) - u0
            n2 = float(du @ du)
            if n2 >= self.options.broyden_min_step_a ** 2:
                J = J_m + self._D
                D = self._D + self.options.broyden_weight * np.outer((y - y0) - J @ du, du) / n2
                cap = self.options.broyden_max_ratio * float(np.linalg.norm(J_m))
                nd = float(np.linalg.norm(D))
                self._D = D if nd <= cap else D * (cap / nd)
                self._D_norm = float(np.linalg.norm(self._D))
        self._last = (np.asarray(y, float).copy(), np.asarray(u, float).copy())
