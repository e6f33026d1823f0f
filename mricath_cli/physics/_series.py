"""Taylor-safe scalar functions of the rotation angle φ = ‖θ‖.

:func:`rodrigues_coeffs` takes φ² (``phi2``, any shape) and returns five arrays of the
same shape. Close to φ = 0 it switches to truncated Taylor series, so that values *and
derivatives* are exact at the straight configuration.

Names follow Rodrigues' formula R = I + A θ̂ + B θ̂² and the SO(3) left Jacobian
J_l = I + B θ̂ + C θ̂² (Murray, Li & Sastry 1994; Solà et al. 2018, eq. 145):

- A  = sin φ / φ
- B  = (1 − cos φ) / φ²
- C  = (φ − sin φ) / φ³
- B'/φ = (φ sin φ − 2(1 − cos φ)) / φ⁴
- C'/φ = (3 sin φ − φ cos φ − 2φ) / φ⁵
"""

from __future__ import annotations

import numpy as np

# Switch to series for φ < _SMALL. Chosen so that the closed forms (which lose
# ~1e-16/φ⁴ to cancellation in the derivative terms) are used only where they are
# accurate to ~1e-12, while the series (terms to φ¹⁰) are accurate to ~1e-16.
_SMALL2 = 0.25**2


def _fact(k: int) -> float:
    return float(np.prod(np.arange(1, k + 1))) if k > 1 else 1.0


# Series coefficients in powers of φ².
_A = tuple((-1) ** k / _fact(2 * k + 1) for k in range(6))
_B = tuple((-1) ** k / _fact(2 * k + 2) for k in range(6))
_C = tuple((-1) ** k / _fact(2 * k + 3) for k in range(6))
_DB = tuple((-1) ** k * 2 * k / _fact(2 * k + 2) for k in range(1, 7))
_DC = tuple((-1) ** k * 2 * k / _fact(2 * k + 3) for k in range(1, 7))
_COEF = np.array([_A, _B, _C, _DB, _DC])  # (5, 6): rows are the series of A, B, C, B'/φ, C'/φ
_POW = np.arange(6)


def rodrigues_coeffs(phi2):
    """(A, B, C, B'/φ, C'/φ) at once, sharing sin/cos (the hot path of eq. 8)."""
    phi2 = np.asarray(phi2, dtype=float)
    small = phi2 < _SMALL2
    if small.all():
        ser = (phi2[..., None] ** _POW) @ _COEF.T
        return tuple(np.moveaxis(ser, -1, 0))
    p2 = np.where(small, 1.0, phi2)
    p = np.sqrt(p2)
    sn, cs = np.sin(p), np.cos(p)
    omc = 1.0 - cs
    p4 = p2 * p2
    closed = (sn / p, omc / p2, (p - sn) / (p2 * p), (p * sn - 2.0 * omc) / p4, (3.0 * sn - p * cs - 2.0 * p) / (p4 * p))
    if small.any():
        ser = np.moveaxis((phi2[..., None] ** _POW) @ _COEF.T, -1, 0)
        closed = tuple(np.where(small, ser, np.stack(closed)))
    return closed
