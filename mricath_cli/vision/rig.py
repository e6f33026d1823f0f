"""The catadioptric rig: one pinhole camera and one planar mirror (paper Sec. V-B).

Frames: the **camera frame** is OpenCV's (x right, y down, z along the optical axis);
the **catheter frame** is the paper's (origin at the base mount, z along the unloaded
catheter, y along B0). ``Rig.R_cam_cath``, ``Rig.t_cam_cath`` map catheter → camera:
X_cam = R X_cath + t.

The mirror is the plane Π = {X : nᵀX = d} in the camera frame, with n the unit normal
and d > 0 (the camera centre is on the side nᵀX < d). The mirror view is seen by the
virtual camera P_v = K [I − 2nnᵀ | 2dn], the reflection of the real camera across Π; it
is left-handed (det(I − 2nnᵀ) = −1). For one mirror the fundamental matrix is
skew-symmetric, F ∝ [K n]ₓ, so every epipolar line passes through the epipole e = K n
(Gluckman & Nayar 2001; François, Medioni & Waupotitsch 2003).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _geometry as G
from .refraction import FlatWall


@dataclass(frozen=True)
class Camera:
    """Pinhole camera: intrinsics ``K`` (3×3), distortion (k1, k2, p1, p2, k3), image size."""

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    @property
    def f_px(self) -> float:
        return float(self.K[0, 0])

    def project(self, X_cam) -> np.ndarray:
        return G.project(self.K, self.dist, X_cam)

    def project_ideal(self, X_cam) -> np.ndarray:
        return G.project(self.K, None, X_cam)

    def undistort(self, uv) -> np.ndarray:
        return G.undistort_pixels(self.K, self.dist, uv)

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist))


@dataclass(frozen=True)
class Mirror:
    """Planar mirror Π = {X : nᵀX = d} (camera frame) with a rectangular extent.

    ``center`` lies on Π; ``axis_u``/``axis_v`` span it; ``half_u``/``half_v`` are half
    sizes in mm; ``reflectance`` scales the mirrored radiance.
    """

    normal: np.ndarray
    d: float
    center: np.ndarray | None = None
    axis_u: np.ndarray | None = None
    axis_v: np.ndarray | None = None
    half_u: float = 0.0
    half_v: float = 0.0
    reflectance: float = 0.9
    outline_px: np.ndarray | None = None  # (N, 2) outline in the image (observed px), e.g. measured by the user

    @staticmethod
    def canonical(normal, d) -> tuple[np.ndarray, float]:
        n = G.unit(np.asarray(normal, float))
        d = float(d)
        return (n, d) if d >= 0 else (-n, -d)

    @property
    def matrix(self) -> np.ndarray:
        return G.reflection_matrix(self.normal, self.d)

    def reflect(self, X) -> np.ndarray:
        return G.reflect_points(X, self.normal, self.d)

    def corners(self) -> np.ndarray:
        """The four corners (4, 3) of the mirror rectangle, in order around it."""
        c, u, v = self.center, self.axis_u * self.half_u, self.axis_v * self.half_v
        return np.array([c - u - v, c + u - v, c + u + v, c - u + v])


@dataclass(frozen=True)
class Rig:
    """Camera + mirror + the pose of the catheter frame (base mount) in the camera frame."""

    camera: Camera
    mirror: Mirror
    R_cam_cath: np.ndarray = field(default_factory=lambda: np.eye(3))
    t_cam_cath: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wall: FlatWall | None = None  # a flat tank wall (camera frame) the views refract through; None: none

    # -- frames ---------------------------------------------------------------------------
    def to_cam(self, X_cath) -> np.ndarray:
        return np.asarray(X_cath, float) @ self.R_cam_cath.T + self.t_cam_cath

    def to_cath(self, X_cam) -> np.ndarray:
        return (np.asarray(X_cam, float) - self.t_cam_cath) @ self.R_cam_cath

    @property
    def T_cam_cath(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_cam_cath, self.t_cam_cath
        return T

    # -- projections (camera-frame points) -----------------------------------------------
    @property
    def P_direct(self) -> np.ndarray:
        """3×4 projection of the real camera on ideal pixels: K [I | 0]."""
        return self.camera.K @ np.hstack([np.eye(3), np.zeros((3, 1))])

    @property
    def P_mirror(self) -> np.ndarray:
        """3×4 projection of the virtual (left-handed) camera: K [I − 2nnᵀ | 2dn]."""
        return self.camera.K @ self.mirror.matrix[:3]

    def P_direct_cath(self) -> np.ndarray:
        """P_direct composed with the catheter→camera transform (acts on catheter-frame points)."""
        return self.P_direct @ self.T_cam_cath

    def P_mirror_cath(self) -> np.ndarray:
        return self.P_mirror @ self.T_cam_cath

    def project_direct(self, X_cam) -> np.ndarray:
        """Observed pixels of camera-frame points (through the wall when there is one)."""
        X_cam = np.asarray(X_cam, float)
        return self.camera.project(X_cam) if self.wall is None else self.wall.project(self.camera.K, self.camera.dist, X_cam)

    def project_mirror(self, X_cam) -> np.ndarray:
        return self.project_direct(self.mirror.reflect(X_cam))

    def views(self) -> tuple["PinholeView | RefractedView", "PinholeView | RefractedView"]:
        """The (direct, mirror) views on ideal pixels, acting on catheter-frame points: the projection
        matrices K[I|0]·T and K[I − 2nnᵀ | 2dn]·T, or, behind a wall, the refracted projections."""
        if self.wall is None:
            return (PinholeView(self.P_direct_cath(), self.to_cath(np.zeros(3))),
                    PinholeView(self.P_mirror_cath(), self.to_cath(self.virtual_center())))
        K, R, t = self.camera.K, self.R_cam_cath, self.t_cam_cath
        return RefractedView(K, R, t, self.wall, None), RefractedView(K, R, t, self.wall, self.mirror)

    @property
    def epipole(self) -> np.ndarray:
        """Homogeneous epipole e = K n (the vanishing point of the mirror normal)."""
        return self.camera.K @ self.mirror.normal

    @property
    def fundamental(self) -> np.ndarray:
        """Skew-symmetric F = [K n]ₓ (x'ᵀ F x = 0 for a point x and its reflection x')."""
        return G.skew(self.epipole)

    def mirror_outline_ideal(self) -> np.ndarray | None:
        """The mirror's outline in ideal (undistorted) pixels, where its edges are straight: the given
        outline, or the projected rectangle when its extent is known; None when neither is."""
        m = self.mirror
        if m.outline_px is not None:
            return self.camera.undistort(np.asarray(m.outline_px, float))
        if m.center is not None and m.half_u > 0:
            return self.camera.project_ideal(m.corners()) if self.wall is None else self.wall.project(self.camera.K, None, m.corners())
        return None

    def virtual_center(self) -> np.ndarray:
        """Centre of the virtual camera: the reflection of the real centre, 2dn."""
        return 2.0 * self.mirror.d * self.mirror.normal


def mirror_from_world(R_cam_w, t_cam_w, center_w, normal_w, up_w, width_mm, height_mm, reflectance) -> Mirror:
    """A rectangular mirror given in another frame (e.g. the catheter frame), expressed in the camera frame.

    ``up_w`` fixes the rectangle's v axis (its projection onto the plane); ``width_mm`` is
    along u = v × n... both measured on the mirror.
    """
    n = G.unit(R_cam_w @ np.asarray(normal_w, float))
    c = R_cam_w @ np.asarray(center_w, float) + t_cam_w
    v = R_cam_w @ np.asarray(up_w, float)
    v = G.unit(v - (v @ n) * n)
    u = np.cross(v, n)
    d = float(n @ c)
    if d < 0:
        n, d = -n, -d
    return Mirror(n, d, c, u, v, 0.5 * float(width_mm), 0.5 * float(height_mm), float(reflectance))


@dataclass(frozen=True)
class PinholeView:
    """One view as a 3×4 projection ``P`` (catheter frame → ideal pixels) with its (real or
    virtual) centre: what :mod:`.stereo` needs of a view."""

    P: np.ndarray
    center: np.ndarray

    def project(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(ideal pixels (N, 2), depth p₃·X̃ (N,)) of catheter-frame points."""
        Xh = G.to_h(X) @ self.P.T
        return Xh[:, :2] / Xh[:, 2:3], Xh[:, 2]

    def rows(self, X, pts, nrm) -> np.ndarray:
        """(N, 4) rows g with g·[Y; 1] ≈ m·(π(Y) − x) in pixels near the points ``X`` (N, 3): the plane through
        the centre and the line through ``pts`` x of unit normals ``nrm`` m, over the depth at X."""
        P = self.P
        _, w = self.project(X)
        g = nrm[:, 0:1] * (P[0] - pts[:, 0:1] * P[2]) + nrm[:, 1:2] * (P[1] - pts[:, 1:2] * P[2])
        return g / w[:, None]

    def view_dirs(self, X) -> np.ndarray:
        """Unit directions of the viewing rays at ``X`` (N, 3)."""
        return G.unit(np.asarray(X, float) - self.center)

    def rays(self, uv) -> tuple[np.ndarray, np.ndarray]:
        """Rays (origins, unit directions; catheter frame) of ideal pixels ``uv``."""
        M = self.P[:, :3]
        d = G.unit(G.to_h(np.asarray(uv, float)) @ np.linalg.inv(M).T)
        return np.broadcast_to(self.center, d.shape).copy(), d


@dataclass(frozen=True)
class RefractedView:
    """One view through a flat tank wall (:mod:`.refraction`), on catheter-frame points: the direct
    view (``mirror`` None) or the mirror view (the point's reflection X′ seen through the wall)."""

    K: np.ndarray
    R_cam_cath: np.ndarray
    t_cam_cath: np.ndarray
    wall: FlatWall
    mirror: Mirror | None

    def _cam(self, X) -> np.ndarray:
        Y = np.asarray(X, float) @ self.R_cam_cath.T + self.t_cam_cath
        return Y if self.mirror is None else self.mirror.reflect(Y)

    def project(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(ideal pixels, effective depth: f over the local px per mm, :meth:`FlatWall.effective_depth`)."""
        v0, depth = self.wall.air_dirs_and_depth(self._cam(X))
        return G.project(self.K, None, v0), depth

    def _uv(self, X) -> np.ndarray:
        return G.project(self.K, None, self.wall.air_dirs(self._cam(X)))

    def jacobian(self, X, h_mm: float = 1e-3, uv=None) -> np.ndarray:
        """(N, 2, 3) ∂pixel/∂X (forward differences of 1 µm; the projection is smooth, its second
        derivative ~f/Z² px/mm², so the error is ~1e-9 of the first)."""
        X = np.asarray(X, float)
        uv = self._uv(X) if uv is None else uv
        J = np.empty((len(X), 2, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h_mm
            J[:, :, k] = (self._uv(X + e) - uv) / h_mm
        return J

    def rows(self, X, pts, nrm) -> np.ndarray:
        """(N, 4) rows g with g·[Y; 1] = m·(π(X) − x) + m·J(Y − X): the residual linearised at ``X``."""
        X = np.asarray(X, float)
        uv = self._uv(X)
        gx = np.einsum("ni,nij->nj", nrm, self.jacobian(X, uv=uv))
        r0 = ((uv - pts) * nrm).sum(1)
        return np.column_stack([gx, r0 - (gx * X).sum(1)])

    def view_dirs(self, X) -> np.ndarray:
        """Unit directions of the (water-side; in the mirror view reflected) viewing rays at ``X``."""
        v = self.wall.water_dirs(self._cam(X))
        if self.mirror is not None:
            v = G.reflect_directions(v, self.mirror.normal)
        return v @ self.R_cam_cath

    def rays(self, uv) -> tuple[np.ndarray, np.ndarray]:
        """Refracted rays (origins on the wall's inner face, unit directions; catheter frame; in the mirror
        view reflected) of ideal pixels ``uv``."""
        o, v = self.wall.back_project(self.K, uv)
        if self.mirror is not None:
            o, v = self.mirror.reflect(o), G.reflect_directions(v, self.mirror.normal)
        return (o - self.t_cam_cath) @ self.R_cam_cath, v @ self.R_cam_cath
