"""The rig calibration's covariance propagated to the reconstructed 3D points (issue 21, per-frame uncertainty).

The calibration (:func:`~mricath_cli.vision.calib.calibrate_rig`) estimates the lens (log f, k1, k2 where
estimated), the mirror (its normal's two angles and its distance d) and the pose of the registration
board, whose fixture defines the catheter frame; their covariance (JᵀJ)⁻¹ s² is kept
(:class:`RigCovariance`). A reconstructed point X (catheter frame) is where the two views' rays of its
observed pixels o = (o_direct, o_mirror) meet. With the rig's parameters moved by δ the same pixels
give X + dX with J_X dX = −∂o/∂θ δ (J_X = ∂o/∂X, 4 × 3, the two-view triangulation's linearisation), so
dX/dθ = −J_X⁺ ∂o/∂θ, by central differences, and Σ_cal = (dX/dθ) Σ_θ (dX/dθ)ᵀ per point. It is the part of
the error that is common to all frames (a rig error moves every frame alike); it adds to the fit's own
covariance (:meth:`~mricath_cli.vision.stereo.CurveFit.point_covariance`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import _geometry as G
from .rig import Rig


@dataclass(frozen=True)
class RigCovariance:
    """The calibration's covariance ``cov`` (q, q) of the rig parameters ``names`` at values ``x``."""

    names: tuple
    x: np.ndarray
    cov: np.ndarray

    def perturbed(self, rig: Rig, j: int, h: float) -> Rig:
        """The rig with parameter ``j`` moved by ``h`` (the others at their values)."""
        x = np.array(self.x, float)
        x[j] += h
        return self.at(rig, x)

    def at(self, rig: Rig, x) -> Rig:
        """The rig (calibrated at :attr:`x`) with its parameters set to ``x``."""
        v = dict(zip(self.names, np.asarray(x, float)))
        v0 = dict(zip(self.names, self.x))
        cam = rig.camera
        K, dist = cam.K.copy(), np.array(cam.dist, float).copy()
        if "log_f" in v:
            K[0, 0] = K[1, 1] = float(np.exp(v["log_f"]))
        for i, k in ((0, "k1"), (1, "k2")):
            if k in v:
                dist[i] = v[k]
        n = np.array([np.sin(v["mirror_theta"]) * np.cos(v["mirror_phi"]), np.sin(v["mirror_theta"]) * np.sin(v["mirror_phi"]),
                      np.cos(v["mirror_theta"])])
        d = float(v["mirror_d"])
        n, d = (-n, -d) if d < 0 else (n, d)
        # the catheter frame follows the registration board: R_cam_cath = R_board M, t = t_board − R_cam_cath o
        rv0 = np.array([v0[f"reg_rv{i}"] for i in range(3)])
        t0 = np.array([v0[f"reg_t{i}"] for i in range(3)])
        Rb0 = G.rotvec_to_matrix(rv0)
        M = Rb0.T @ rig.R_cam_cath
        o = rig.R_cam_cath.T @ (t0 - rig.t_cam_cath)
        Rb = G.rotvec_to_matrix(np.array([v[f"reg_rv{i}"] for i in range(3)]))
        R = Rb @ M
        t = np.array([v[f"reg_t{i}"] for i in range(3)]) - R @ o
        mirror = replace(rig.mirror, normal=G.unit(n), d=d)
        return replace(rig, camera=replace(cam, K=K, dist=dist), mirror=mirror, R_cam_cath=R, t_cam_cath=t)


def observed(rig: Rig, X_cath) -> np.ndarray:
    """(n, 4) observed pixels (direct u, v, mirror u, v) of catheter-frame points, lens distortion included."""
    cam = rig.camera
    out = []
    for view in rig.views():
        u = view.project(np.asarray(X_cath, float))[0]
        if cam.has_distortion:
            xn = np.linalg.solve(cam.K, G.to_h(u).T).T
            u = G.project(cam.K, cam.dist, xn)
        out.append(u)
    return np.hstack(out)


def position_cov(rig: Rig, rc: RigCovariance, X_cath, h_mm: float = 1e-3) -> np.ndarray:
    """(n, 3, 3) covariance of the points ``X_cath`` from the rig's calibration covariance (module doc)."""
    X = np.asarray(X_cath, float)
    JX = np.empty((len(X), 4, 3))
    for c in range(3):
        e = np.zeros(3)
        e[c] = h_mm
        JX[:, :, c] = (observed(rig, X + e) - observed(rig, X - e)) / (2 * h_mm)
    sd = np.sqrt(np.maximum(np.diag(rc.cov), 0))
    D = np.empty((len(X), 3, len(rc.names)))
    pinv = np.linalg.pinv(JX)  # (n, 3, 4)
    for j in range(len(rc.names)):
        h = max(1e-3 * sd[j], 1e-9)
        do = (observed(rc.perturbed(rig, j, h), X) - observed(rc.perturbed(rig, j, -h), X)) / (2 * h)
        D[:, :, j] = -np.einsum("nij,nj->ni", pinv, do)
    C = (D @ rc.cov) @ np.swapaxes(D, 1, 2)
    return 0.5 * (C + np.swapaxes(C, 1, 2))
