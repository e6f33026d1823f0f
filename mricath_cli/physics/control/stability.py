"""Linearized stability of the sampled loop (issue 26; docs/control.md).

Per frame, near an operating point, the matched error of a mode of E J_plant G (G the controller's damped
pseudo-inverse of E J_model, μ an eigenvalue) obeys, with gain K, d frames of delay and the plant's first-order lag
a = e^{−T/τ} over a frame period T (a = 0: no lag),

    (z − 1)(z − a) z^d + K μ (1 − a) z = 0,

(without lag: z^{d+1} − z^d + K μ = 0). The loop is linearly stable when every root lies inside the unit circle
for every eigenvalue. Slew limits, saturation and the nonlinearity between operating points are not in it.
"""

from __future__ import annotations

import math

import numpy as np


def delay_gain_limit(d: int) -> float:
    """The largest stable gain of e_{k+1} = e_k − K e_{k−d} (d frames of delay): 2 sin(π / (2(2d + 1))).

    The roots of z^{d+1} − z^d + K cross the unit circle at z = e^{iω} with |e^{iω} − 1| = K and the phase
    condition ω(d + ½) = π/2, i.e. K = 2 sin(ω/2), ω = π/(2d + 1).
    """
    return 2.0 * math.sin(math.pi / (2.0 * (2 * d + 1)))


def characteristic(k_mu: complex, d: int, a: float = 0.0) -> np.ndarray:
    """Coefficients (highest power first) of (z − 1)(z − a) z^d + Kμ (1 − a) z."""
    p = np.zeros(3 + d, complex)  # (z − 1)(z − a) · z^d: np.polymul's [1, −a − 1, a] without its overhead
    p[0], p[1], p[2] = 1.0, -a - 1.0, 0.0 + a  # 0.0 + a: the convolution's sign of a zero
    p[-2] += k_mu * (1.0 - a)  # + Kμ(1 − a) z
    return p


def spectral_radius(mu: np.ndarray, gain: float, d: int, a: float = 0.0) -> float:
    """The largest root modulus of the characteristic polynomial over the eigenvalues ``mu`` of E J_plant G."""
    rho = 0.0
    for m in np.atleast_1d(mu):
        if not np.isfinite(m):
            return float("nan")
        p = characteristic(gain * complex(m), d, a)
        nz = np.flatnonzero(p)
        r = np.roots(p[:nz[-1] + 1])  # a = 0 leaves a factor z: drop the zero root (np.trim_zeros(p, "b"))
        rho = max(rho, float(np.abs(r).max()) if r.size else 0.0)
    return rho


def frames_of_delay(latency_s: float, frame_period_s: float) -> int:
    """d: a frame's update is applied at t + latency and first seen by the next frame after it (a frame at the same
    instant is taken before the update): d = ⌊latency / T⌋."""
    return int(math.floor(latency_s / frame_period_s + 1e-9))


def gain_limit(d: int, a: float = 0.0, mu: float = 1.0) -> float:
    """The smallest gain K at which the loop of a real mode μ > 0 (d frames of delay, lag a) loses stability, by
    bisection on :func:`spectral_radius` (= :func:`delay_gain_limit` / μ without lag)."""
    lo, hi = 0.0, 4.0 / mu
    while spectral_radius(np.array([mu]), hi, d, a) < 1.0:
        if hi > 1e9:
            return float("inf")
        lo, hi = hi, 2.0 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spectral_radius(np.array([mu]), mid, d, a) < 1.0 else (lo, mid)
    return 0.5 * (lo + hi)
