"""Catadioptric geometry: reflection, skew-symmetric F, triangulation of known points, frames."""

import numpy as np
import pytest

from mricath_cli.vision import _geometry as G
from mricath_cli.vision import stereo as ST
from mricath_cli.vision.rig import Camera, Mirror, Rig


def _rig(dist=None):
    f = 30000.0
    K = np.array([[f, 0, 380.0], [0, f, 295.0], [0, 0, 1]])
    n = G.unit(np.array([0.7, -0.003, 0.714]))
    return Rig(Camera(K, np.zeros(5) if dist is None else np.asarray(dist, float), 750, 600), Mirror(n, 4354.0))


def _points(rng, n=50):
    return np.array([0.0, 0.0, 6000.0]) + rng.uniform(-30, 30, (n, 3))


def test_reflection_is_an_improper_involution():
    rig = _rig()
    D = rig.mirror.matrix
    assert np.allclose(D @ D, np.eye(4))
    assert np.linalg.det(D[:3, :3]) == pytest.approx(-1.0)
    assert np.linalg.det(rig.P_mirror[:, :3]) < 0  # the virtual camera is left-handed
    # the virtual centre is the reflection of the real one and projects nowhere (null space of P_v)
    c = rig.virtual_center()
    assert np.allclose(rig.mirror.reflect(np.zeros(3)), c)
    assert np.allclose(rig.P_mirror @ np.append(c, 1.0), 0, atol=1e-6 * np.abs(rig.P_mirror).max())


def test_fundamental_matrix_is_skew_and_epipolar_constraint_holds(rng):
    rig = _rig()
    F = rig.fundamental
    assert np.allclose(F, -F.T)
    X = _points(rng)
    x = G.to_h(G.project(rig.camera.K, None, X))
    xp = G.to_h(G.project(rig.camera.K, None, rig.mirror.reflect(X)))
    lines = x @ F.T
    resid = np.abs((xp * lines).sum(1)) / np.linalg.norm(lines[:, :2], axis=1)
    assert resid.max() < 1e-6  # pixel distance of x' to the epipolar line of x
    # every line through a point and its reflection passes through e = K n
    L = G.line_through(rig.epipole, x[:, :2])
    assert np.abs((L * xp).sum(1)).max() < 1e-6


def test_triangulation_of_known_points(rng):
    rig = _rig()
    X = _points(rng)
    xd = G.project(rig.camera.K, None, X)
    xm = G.project(rig.camera.K, None, rig.mirror.reflect(X))
    Xt = G.triangulate_dlt(rig.P_direct, rig.P_mirror, xd, xm)
    assert np.abs(Xt - X).max() < 1e-6
    # with 0.1 px noise the mirror-stereo error stays well below a pixel footprint (0.2 mm)
    Xn = G.triangulate_dlt(rig.P_direct, rig.P_mirror, xd + rng.normal(0, 0.1, xd.shape), xm + rng.normal(0, 0.1, xm.shape))
    err = np.linalg.norm(Xn - X, axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.1


def test_projection_and_undistortion_round_trip(rng):
    rig = _rig(dist=(-0.8, 0.3, 1e-4, -2e-4, 0.0))
    X = _points(rng)
    uv = rig.camera.project(X)
    ideal = G.project(rig.camera.K, None, X)
    assert np.abs(uv - ideal).max() > 1e-3  # distortion does something
    assert np.abs(rig.camera.undistort(uv) - ideal).max() < 1e-4


def test_bishop_frames_are_minimal_rotation():
    s = np.linspace(0, 100, 201)
    k = 0.012
    T = np.stack([np.sin(k * s) * 0.6, np.sin(k * s) * 0.8, np.cos(k * s)], axis=1)  # a planar arc
    R = ST.bishop_frames(T)
    assert np.allclose(R[:, :, 2], T, atol=1e-12)
    assert np.allclose(np.einsum("sij,sik->sjk", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(R[0], np.eye(3))
    # minimal rotation: the relative rotation between neighbours has no component along the tangent
    for a in range(len(s) - 1):
        w = G.matrix_to_rotvec(R[a + 1] @ R[a].T)
        assert abs(w @ T[a]) < 1e-9
    # for a planar curve the plane's normal keeps its body coordinates (no rotation about it)
    n = np.array([0.8, -0.6, 0.0])
    nb = np.einsum("sji,j->si", R, n)
    assert np.allclose(nb, nb[0], atol=1e-9)
