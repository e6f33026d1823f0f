"""The measured shape of a closed loop with reconstruction-like errors (issue 26; docs/control.md, "Measurement").

A frame measures the centreline at S arc lengths s_j with an error e (3S,) ~ N(0, Σ) drawn from one of:

- a shape set's per-point covariance (``reconstruct`` stores ``uncertainty/position_cov_mm2`` (T, S, 3, 3): the rig
  calibration propagated to each point plus the curve fit's), averaged over its frames: Σ = blockdiag(Σ_j), points
  independent (what the shape set states);
- the parametric model

      Σ = I_S ⊗ (σ_iid² I₃ + Σ_v σ_v² (I₃ − d_v d_vᵀ)) + σ_smooth² C ⊗ I₃,    C_jk = exp(−(s_j − s_k)² / (2 ℓ²)),

  iid noise per point, a lateral error per view v (σ_v across its unit viewing direction d_v: a camera resolves the
  image plane, not the depth) and an error smooth along the arc (correlation length ℓ: the spline fit's bias, the
  registration's drift).

Draws are e = L z with L Σ Lᵀ-factor (Cholesky, with the eigen-decomposition for a semi-definite Σ) and z from the
loop's seeded generator, so the same seed gives the same errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ViewError:
    direction: tuple[float, float, float]  # the view's viewing direction (normalized here)
    lateral_mm: float  # σ across it


def parametric_covariance(s_mm, iid_mm: float = 0.0, smooth_mm: float = 0.0, smooth_length_mm: float = 1.0,
                          views: tuple[ViewError, ...] = ()) -> np.ndarray:
    """Σ (3S, 3S) of the parametric model (module docstring) at the arc lengths ``s_mm`` (S,), point-major
    (index 3j + a: point j, axis a)."""
    s = np.asarray(s_mm, float)
    P = iid_mm ** 2 * np.eye(3)
    for v in views:
        d = np.asarray(v.direction, float) / np.linalg.norm(v.direction)
        P = P + v.lateral_mm ** 2 * (np.eye(3) - np.outer(d, d))
    C = np.exp(-0.5 * ((s[:, None] - s[None, :]) / smooth_length_mm) ** 2)
    return np.kron(np.eye(s.size), P) + smooth_mm ** 2 * np.kron(C, np.eye(3))


def block_covariance(point_cov_mm2) -> np.ndarray:
    """Σ (3S, 3S) = blockdiag of per-point covariances (S, 3, 3) (symmetrized)."""
    c = np.asarray(point_cov_mm2, float)
    c = 0.5 * (c + np.swapaxes(c, 1, 2))
    S = c.shape[0]
    out = np.zeros((3 * S, 3 * S))
    for j in range(S):
        out[3 * j:3 * j + 3, 3 * j:3 * j + 3] = c[j]
    return out


@dataclass
class ShapeNoise:
    """Errors of a measured shape at ``s_mm`` (S,) with covariance ``cov`` (3S, 3S)."""

    s_mm: np.ndarray
    cov: np.ndarray

    def __post_init__(self):
        self.s_mm = np.asarray(self.s_mm, float)
        self.cov = np.asarray(self.cov, float)
        w, V = np.linalg.eigh(0.5 * (self.cov + self.cov.T))
        if w.min() < -1e-9 * max(w.max(), 1e-300):
            raise ValueError(f"the shape covariance is not positive semi-definite (eigenvalue {w.min():.3g} mm²)")
        w = np.where(w > 1e-12 * w.max(), w, 0.0)  # round-off of a semi-definite Σ (a view's depth) is no direction
        self._factor = V * np.sqrt(w)  # F Fᵀ = Σ

    @property
    def n_points(self) -> int:
        return self.s_mm.size

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One error (S, 3), mm."""
        return (self._factor @ rng.standard_normal(self._factor.shape[1])).reshape(self.n_points, 3)

    def point_cov(self, j: int) -> np.ndarray:
        """The 3 × 3 covariance of point j (the tip: j = −1)."""
        j = j % self.n_points
        return self.cov[3 * j:3 * j + 3, 3 * j:3 * j + 3]
