"""Refraction through a flat tank wall (one piece of geometry for ``synth`` and ``reconstruct``).

The camera is in air (n = 1) at the origin of the camera frame; the wall's outer face is the
plane wᵀX = D (w the unit normal pointing into the tank), its inner face wᵀX = D + T, and the
tank holds a liquid of index n_w beyond it (glass n_g in between). A ray in the air at angle
θ₀ to w bends by Snell's law at both faces (sin θ₀ = n_g sin θ₁ = n_w sin θ₂) and stays in the
plane through the camera spanned by w and the ray (Treibitz, Schechner & Singh, IEEE PAMI
34(1):51–65, 2012; Agrawal, Ramalingam, Taguchi & Chari, CVPR 2012: the flat multi-layer
refractive camera is an axial camera).

* **Backward** (pixel → ray in the water): :meth:`FlatWall.trace`, Snell's law in vector form.
* **Forward** (point in the water → the air-side ray that reaches it, i.e. its pixel): the
  point's radial distance from the axis through the camera along w is
  ρ(s) = D tan θ₀ + T tan θ₁ + H tan θ₂ (H the point's depth beyond the inner face), convex and
  increasing in s = sin θ₀, so a Newton iteration safeguarded by bisection on s finds the ray to
  machine precision (the exact solution, which Agrawal et al. write as a 12th-degree polynomial).

A point seen in the mirror (inside the tank) is projected as its reflection X' (the mirror
unfolds the water path); a mirror-view ray is the reflection of the traced water ray. Pure
geometry, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _geometry as G


def refract(v, normal, eta) -> np.ndarray:
    """Snell's law in vector form: unit directions ``v`` (N, 3) crossing a face of unit ``normal``
    (pointing along the ray) from index n₁ into n₂, ``eta`` = n₁ / n₂."""
    c = (v * normal).sum(-1, keepdims=True)
    k = 1.0 - eta ** 2 * (1.0 - c ** 2)
    return G.unit(eta * v + (np.sqrt(np.maximum(k, 0.0)) - eta * c) * normal)


@dataclass(frozen=True)
class FlatWall:
    """A flat tank wall (module doc): outer face wᵀX = ``distance_mm`` (camera frame, w unit, into
    the tank), ``thickness_mm`` of index ``n_glass``, then the liquid of index ``n_water``."""

    normal: np.ndarray
    distance_mm: float
    thickness_mm: float
    n_glass: float
    n_water: float

    def as_dict(self) -> dict:
        """The wall's parameters by name (the rig artifact's ``tank_wall/`` datasets)."""
        return {"normal": self.w, "distance_mm": float(self.distance_mm), "thickness_mm": float(self.thickness_mm),
                "n_glass": float(self.n_glass), "n_water": float(self.n_water)}

    @staticmethod
    def from_dict(d: dict) -> "FlatWall":
        return FlatWall(G.unit(np.asarray(d["normal"], float)), float(d["distance_mm"]), float(d["thickness_mm"]),
                        float(d["n_glass"]), float(d["n_water"]))

    @property
    def w(self) -> np.ndarray:
        return G.unit(np.asarray(self.normal, float))

    # -- backward: rays ---------------------------------------------------------------------
    def trace(self, dirs) -> tuple[np.ndarray, np.ndarray]:
        """Rays from the camera centre along ``dirs`` (N, 3): (points on the inner face, unit directions in the water)."""
        w = self.w
        v0 = G.unit(np.asarray(dirs, float))
        p1 = v0 * (self.distance_mm / (v0 @ w))[:, None]
        v1 = refract(v0, w, 1.0 / self.n_glass)
        p2 = p1 + v1 * (self.thickness_mm / (v1 @ w))[:, None]
        return p2, refract(v1, w, self.n_glass / self.n_water)

    def back_project(self, K, uv) -> tuple[np.ndarray, np.ndarray]:
        """Rays in the water (origins on the inner face, unit directions) of ideal pixels ``uv`` (N, 2)."""
        return self.trace(G.to_h(np.asarray(uv, float)) @ np.linalg.inv(K).T)

    # -- forward: the ray that reaches a point ------------------------------------------------
    def _sines(self, X):
        """(s₀ = sin θ₀ of the air ray reaching each point, the radial unit vector u, depth H beyond the inner face)."""
        X = np.asarray(X, float)
        w = self.w
        h = X @ w
        radial = X - h[:, None] * w
        rho = np.linalg.norm(radial, axis=1)
        u = radial / np.maximum(rho, 1e-300)[:, None]
        D, T = self.distance_mm, self.thickness_mm
        H = h - D - T
        ng, nw = self.n_glass, self.n_water
        s = np.clip(rho / np.sqrt(rho ** 2 + (D + T / ng + H / nw) ** 2), 0.0, 1.0 - 1e-15)  # paraxial start
        lo, hi = np.zeros_like(rho), np.full_like(rho, 1.0 - 1e-15)
        for _ in range(60):
            s1, s2 = s / ng, s / nw
            c0, c1, c2 = np.sqrt(1 - s * s), np.sqrt(1 - s1 * s1), np.sqrt(1 - s2 * s2)
            f = D * s / c0 + T * s1 / c1 + H * s2 / c2 - rho
            df = D / c0 ** 3 + T / (ng * c1 ** 3) + H / (nw * c2 ** 3)
            lo, hi = np.where(f < 0, s, lo), np.where(f > 0, s, hi)
            step = s - f / df
            bad = ~((step > lo) & (step < hi))
            new = np.where(bad, 0.5 * (lo + hi), step)
            done = np.abs(new - s) <= 1e-15
            s = new
            if done.all():
                break
        return s, u, H

    def air_dirs(self, X) -> np.ndarray:
        """Unit directions (N, 3) of the air-side rays from the camera centre that reach the water points ``X`` (N, 3)."""
        s, u, _ = self._sines(X)
        return np.sqrt(1 - s * s)[:, None] * self.w + s[:, None] * u

    def apparent(self, X) -> np.ndarray:
        """Each point moved to the same camera depth z on the air-side ray that reaches it: a pinhole
        view of the apparent points is the refracted view."""
        v0 = self.air_dirs(X)
        return v0 * (np.asarray(X, float)[:, 2] / v0[:, 2])[:, None]

    def project(self, K, dist, X) -> np.ndarray:
        """Pixels of the water points ``X`` (camera frame) seen through the wall (``dist=None``: ideal pixels)."""
        return G.project(K, dist, self.air_dirs(X))

    def effective_depth(self, X) -> np.ndarray:
        """The camera-frame depth a pinhole would need for the same image scale (px per mm across the
        ray, sagittal): (D/cos θ₀ + T/(n_g cos θ₁) + H/(n_w cos θ₂)) · v₀,z. Without a change of index
        it is the point's z; at normal incidence the classic apparent depth D + T/n_g + H/n_w."""
        return self.air_dirs_and_depth(X)[1]

    def air_dirs_and_depth(self, X) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`air_dirs` and :meth:`effective_depth` from one solve."""
        s, u, H = self._sines(X)
        s1, s2 = s / self.n_glass, s / self.n_water
        L = (self.distance_mm / np.sqrt(1 - s * s) + self.thickness_mm / (self.n_glass * np.sqrt(1 - s1 * s1))
             + H / (self.n_water * np.sqrt(1 - s2 * s2)))
        v0 = np.sqrt(1 - s * s)[:, None] * self.w + s[:, None] * u
        return v0, L * v0[:, 2]

    def water_dirs(self, X) -> np.ndarray:
        """Unit directions of the water-side rays arriving at ``X`` (N, 3)."""
        return self.trace(self.air_dirs(X))[1]


def from_pinhole(wall: FlatWall, X_pin) -> np.ndarray:
    """The water points seen along the same air rays as the pinhole points ``X_pin`` (N, 3; e.g. a
    pinhole PnP pose behind the wall) and at the same image scale: on each traced ray, the point
    whose :meth:`FlatWall.effective_depth` is the pinhole depth (secant iterations; a start for
    a refined calibration)."""
    X_pin = np.asarray(X_pin, float)
    o, v = wall.trace(X_pin)
    z = X_pin[:, 2]
    lam = (z - o[:, 2]) / v[:, 2]
    for _ in range(20):
        e = wall.effective_depth(o + lam[:, None] * v) - z
        de = wall.effective_depth(o + (lam + 1.0)[:, None] * v) - z - e
        lam = lam - e / np.where(np.abs(de) > 1e-12, de, 1.0)
        if np.abs(e).max() < 1e-9:
            break
    return o + lam[:, None] * v


def wall_from_tilt(distance_mm, thickness_mm, n_glass, n_water, tilt_deg) -> FlatWall:
    """A wall whose normal is the optical axis tilted by ``tilt_deg`` = (about x, about y), degrees."""
    ax, ay = np.radians(np.asarray(tilt_deg, float))
    w = G.rotvec_to_matrix(np.array([ax, 0.0, 0.0])) @ G.rotvec_to_matrix(np.array([0.0, ay, 0.0])) @ np.array([0.0, 0.0, 1.0])
    return FlatWall(w, float(distance_mm), float(thickness_mm), float(n_glass), float(n_water))
