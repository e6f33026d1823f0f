"""Taylor-safe scalar functions of the rotation angle φ = ‖θ‖.

All functions take φ² (``phi2``, any shape) and return arrays of the same shape.
Close to φ = 0 they switch to truncated Taylor series (error below 1e-17 relative)
so that values *and derivatives* are exact at the straight configuration.

Names follow Rodrigues' formula R = I + A θ̂ + B θ̂² and the SO(3) left Jacobian
J_l = I + B θ̂ + C θ̂² (Murray, Li & Sastry 1994; Solà et al. 2018, eq. 145):

- ``sinc_a``  A  = sin φ / φ
- ``cos_b``   B  = (1 − cos φ) / φ²
- ``sin_c``   C  = (φ − sin φ) / φ³
- ``dcos_b``  B'/φ = (φ sin φ − 2(1 − cos φ)) / φ⁴
- ``dsin_c``  C'/φ = (3 sin φ − φ cos φ − 2φ) / φ⁵
"""

from __future__ import annotations

import numpy as np

# Switch to series for φ < _SMALL. Chosen so that the closed forms (which lose
# ~1e-16/φ⁴ to cancellation in the derivative terms) are used only where they are
# accurate to ~1e-12, while the series (terms to φ¹⁰) are accurate to ~1e-16.
_SMALL2 = 0.25**2


def _poly(x: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    out = np.full_like(x, coeffs[-1])
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def _fact(k: int) -> float:
    return float(np.prod(np.arange(1, k + 1))) if k > 1 else 1.0


# Series coefficients in powers of φ².
_A = tuple((-1) ** k / _fact(2 * k + 1) for k in range(6))
_B = tuple((-1) ** k / _fact(2 * k + 2) for k in range(6))
_C = tuple((-1) ** k / _fact(2 * k + 3) for k in range(6))
_DB = tuple((-1) ** k * 2 * k / _fact(2 * k + 2) for k in range(1, 7))
_DC = tuple((-1) ** k * 2 * k / _fact(2 * k + 3) for k in range(1, 7))


def _switch(phi2, series, closed):
    phi2 = np.asarray(phi2, dtype=float)
    small = phi2 < _SMALL2
    out = _poly(phi2, series)
    if np.any(~small):
        big = np.where(small, 1.0, phi2)  # dummy value where the series is used
        out = np.where(small, out, closed(np.sqrt(big), big))
    return out


def sinc_a(phi2):
    """A(φ) = sin φ / φ."""
    return _switch(phi2, _A, lambda p, p2: np.sin(p) / p)


def cos_b(phi2):
    """B(φ) = (1 − cos φ) / φ²."""
    return _switch(phi2, _B, lambda p, p2: (1.0 - np.cos(p)) / p2)


def sin_c(phi2):
    """C(φ) = (φ − sin φ) / φ³."""
    return _switch(phi2, _C, lambda p, p2: (p - np.sin(p)) / (p2 * p))


def dcos_b(phi2):
    """B'(φ)/φ, the derivative of B divided by φ (so ∂B/∂θ = (B'/φ) θ)."""
    return _switch(phi2, _DB, lambda p, p2: (p * np.sin(p) - 2.0 * (1.0 - np.cos(p))) / (p2 * p2))


def dsin_c(phi2):
    """C'(φ)/φ, the derivative of C divided by φ (so ∂C/∂θ = (C'/φ) θ)."""
    return _switch(phi2, _DC, lambda p, p2: (3.0 * np.sin(p) - p * np.cos(p) - 2.0 * p) / (p2 * p2 * p))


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
    closed = np.stack([sn / p, omc / p2, (p - sn) / (p2 * p), (p * sn - 2.0 * omc) / p4,
                       (3.0 * sn - p * cs - 2.0 * p) / (p4 * p)])
    if small.any():
        ser = np.moveaxis((phi2[..., None] ** _POW) @ _COEF.T, -1, 0)
        closed = np.where(small, ser, closed)
    return tuple(closed)
