"""The synthetic test matrix (rigs × conditions, scored against ground truth), the tip model and the new flags."""

import functools

import numpy as np
import pytest

from mricath_cli.studies import synth_matrix as M
from mricath_cli.stages.synth import build_rig
from mricath_cli.vision import _geometry as G
from mricath_cli.vision import render as R
from mricath_cli.vision.frame import FrameParams, reconstruct_frame
from mricath_cli.vision.stereo import tip_overhang_mm

SHAPES = [M.shapes()[k] for k in (0, 3)]  # straight and strongly bent (the full matrix: python -m mricath_cli.studies.synth_matrix)


_SCORES: dict = {}


@pytest.fixture(scope="module", autouse=True)
def _detect_once():
    """Board detections reused for identical images (the conditions and tests calibrating the same rendered boards)."""
    from mricath_cli.vision.calib import reuse_detections

    with reuse_detections():
        yield


def _shapes_for(cond):
    """SHAPES; for the ray caster's conditions (≈ 6 s a frame) one shape, drawn by a seed from the condition's
    name (a seeded subset that can fail; the full matrix: python -m mricath_cli.studies.synth_matrix)."""
    if not cond.raycast:
        return SHAPES
    import zlib

    all_shapes = M.shapes()
    return [all_shapes[np.random.default_rng(zlib.crc32(cond.name.encode())).integers(len(all_shapes))]]


def _score(cond):
    """The condition's score on its shapes, computed once per session (the refraction tests reuse the matrix rows)."""
    if cond.name not in _SCORES:
        _SCORES[cond.name] = M.run_condition(cond, _shapes_for(cond))
    return _SCORES[cond.name]


def _wall(c) -> bool:
    """The conditions the refraction test below compares: one xdist worker scores them once (``--dist loadgroup``)."""
    return M.WALL in c.synth and not c.raycast


_WALL_GROUP = pytest.mark.xdist_group("matrix_wall")


def _rig_key(c):
    """The rig and images a condition renders (its overrides less the knocked board images, which change one board)."""
    return None if c.raycast else tuple(o for o in c.synth if not o.startswith("calibration.disturbed"))


def _marks(c):
    """The wall group, or one group per rig that several conditions render: they share its frames and boards."""
    if _wall(c):
        return [_WALL_GROUP]
    same = [d for d in M.CONDITIONS if _rig_key(d) is not None and _rig_key(d) == _rig_key(c)]
    return [pytest.mark.xdist_group(f"matrix_rig_{M.CONDITIONS.index(same[0])}")] if len(same) > 1 else []


@pytest.mark.parametrize("cond", [pytest.param(c, marks=_marks(c)) for c in M.CONDITIONS], ids=[c.name for c in M.CONDITIONS])
def test_matrix_rule(cond):
    """Every unflagged frame within 0.25 mm RMS and 0.5 mm at the tip; every flag's reason true."""
    sc = _score(cond)
    assert sc.violations() == []
    if not cond.expected_flags and len(sc.frames) > 1:  # (a one-frame subset cannot tell a lost condition: full matrix)
        assert sc.unflagged, "whole condition lost"


@_WALL_GROUP
def test_refraction_model_beats_the_pinhole_through_a_wall():
    """The same wall, boards and frames: calibrated and triangulated with refracted rays every frame is
    within target; with the pinhole model (k1 absorbing what it can) frames are lost to flags or worse."""
    with_model = _score(next(c for c in M.CONDITIONS if c.wall_model))
    pinhole = _score(next(c for c in M.CONDITIONS if M.WALL in c.synth and not c.wall_model))
    assert len(with_model.unflagged) == len(SHAPES)
    assert with_model.violations() == []
    assert (len(pinhole.unflagged) < len(with_model.unflagged)
            or pinhole.worst("rms_arc_mm") > 1.3 * with_model.worst("rms_arc_mm"))


@pytest.mark.parametrize("cap", [0.0, 0.8, 1.59, 3.0])
@pytest.mark.parametrize("cos_view", [0.0, 0.3, 0.7, 1.0])
def test_tip_overhang_against_sampled_silhouette(cap, cos_view):
    """The analytic overhang equals the sampled cap's silhouette support minus the apex, orthographic view."""
    r = 1.59
    t = np.array([0.0, np.sqrt(1 - cos_view ** 2), cos_view])  # tangent; view direction z, image plane x-y
    u = G.unit(t[:2]) if np.linalg.norm(t[:2]) > 1e-9 else np.array([1.0, 0.0])
    a = np.array([1.0, 0.0, 0.0])
    b = np.cross(t, a)
    th, ph = np.meshgrid(np.linspace(0, np.pi / 2, 400), np.linspace(0, 2 * np.pi, 400))
    pts = (np.cos(th)[..., None] * r * (np.cos(ph)[..., None] * a + np.sin(ph)[..., None] * b)
           + (np.sin(th) * cap)[..., None] * t).reshape(-1, 3)  # the cap surface, base centre at 0
    disk = (np.linspace(0, r, 50)[:, None, None] * (np.cos(ph[0])[None, :, None] * a + np.sin(ph[0])[None, :, None] * b)).reshape(-1, 3)
    pts = np.vstack([pts, disk])
    support = (pts[:, :2] @ u).max()
    apex = (cap * t)[:2] @ u
    assert tip_overhang_mm(r, cap, cos_view) == pytest.approx(support - apex, abs=2e-3)


def test_rendered_rounded_tip_end_where_the_model_says():
    """The renderer's hemispherical cap and the model agree: the reconstructed length is the true one."""
    cond = M.Condition("hemi", ("scene.tip_cap_mm=1.59",), {"tip_cap_mm": 1.59})
    flat_model = M.Condition("hemi, flat model", ("scene.tip_cap_mm=1.59",))
    shape = [M.shapes()[5]]  # tip towards the camera: the two models differ most
    good = M.run_condition(cond, shape).frames[0]
    assert not good.flag and abs(good.length_mm - M.L_MM) < 0.3
    bad = M.run_condition(flat_model, shape).frames[0]
    assert bad.flag or bad.length_mm < good.length_mm - 0.3


def test_an_end_merged_with_a_dark_object_is_flagged_not_fitted():
    """A dark blob against the direct view's tip lengthens that view only: the views' ends disagree."""
    cond = M.CONDITIONS[0]
    cfg = M.synth_config(cond)
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 3)
    X, s = M.arc(0.0, 0.0)
    img = R.render_frame(rig, scene, ctx, X, s, M.RADIUS_MM, M.BAND_MM, np.random.default_rng(0))
    p = FrameParams(M.RADIUS_MM, M.L_MM)
    ok = reconstruct_frame(img, rig, p)
    assert ok.flag == ""
    tip = rig.camera.project(rig.to_cam(X[-1:]))[0]
    r_px = rig.camera.f_px * M.RADIUS_MM / rig.to_cam(X[-1:])[0, 2]
    bad = img.copy()
    x0, y0 = int(round(tip[0] - r_px)), int(round(tip[1]))
    bad[y0:y0 + int(2.5 * r_px), x0:x0 + int(2 * r_px)] = 45  # tube-dark, 2.5 radii past the end
    res = reconstruct_frame(bad, rig, p)
    assert "tip end disagrees" in res.flag


def test_cut_off_needs_the_centreline_at_the_border():
    """Clutter joined to the tube's segment and touching the border is not 'cut off'."""
    cfg = M.synth_config(M.CONDITIONS[0])
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 3)
    X, s = M.arc(0.008, 0.0)
    img = R.render_frame(rig, scene, ctx, X, s, M.RADIUS_MM, M.BAND_MM, np.random.default_rng(0))
    uv = rig.camera.project(rig.to_cam(X))
    k = len(uv) // 2
    y = int(uv[k, 1])
    x = int(uv[k, 0])
    img[y - 3:y + 3, :x] = 40  # a dark cable from the tube's middle to the image border
    res = reconstruct_frame(img, rig, FrameParams(M.RADIUS_MM, M.L_MM))
    assert "border" not in res.flag


def _board_images(extra=(), seed=5):
    """The boards of a rig (knocked ones included), each rendered once per process for the same inputs."""
    from mricath_cli.stages.synth import board_poses, knocked_rig

    cfg = M.synth_config(M.Condition("c", tuple(extra)))
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx, key = M.prepared(rig, scene, seed)
    board = cfg.calibration.board.to_vision()
    poses, reg = board_poses(cfg, rig, board)
    knocked = {d.index: d.mirror_tilt_deg for d in cfg.calibration.disturbed}
    imgs = []
    for i, (Rb, tb) in enumerate(poses + [reg]):
        rig_i = knocked_rig(rig, knocked[i]) if i in knocked else rig
        imgs.append((f"b{i}.png", M._rendered(M._digest("board", key, rig_i, board, Rb, tb, i), lambda: R.render_board(
            rig_i, scene, ctx, board, Rb, tb, np.random.default_rng(i)))))
    return cfg, rig, board, imgs


def test_bad_board_images_rejected_by_name_or_calibration_fails_naming_them():
    from mricath_cli.config import ReconCameraConfig
    from mricath_cli.errors import InputError
    from mricath_cli.stages.reconstruct import calibrate_images

    cfg, rig, board, imgs = _board_images(["calibration.disturbed=[{index: 1, mirror_tilt_deg: 1.5}]"])
    cam = ReconCameraConfig(focal_mm=150.0)
    cal, used, rejected, _, _ = calibrate_images(imgs, board, cam, cfg.calibration.registration, "t")
    assert [n for n, _ in rejected] == ["b1.png"] and "reprojection RMS" in rejected[0][1]
    assert 1 not in used and max(cal.rms_direct_px, cal.rms_mirror_px) < 0.3
    # with only two good calibration images left, the calibration fails in one line naming the bad ones
    blank = np.full_like(imgs[0][1], 140)
    few = [imgs[0], (imgs[1][0], imgs[1][1]), ("blank.png", blank), ("blank2.png", blank), imgs[-1]]
    with pytest.raises(InputError) as e:
        calibrate_images(few, board, cam, cfg.calibration.registration, "t")
    assert "b1.png" in str(e.value) and "blank.png" in str(e.value) and "not found" in str(e.value)


def test_k1_estimated_with_uncertainty():
    """A 1 % barrel distortion at the corner is recovered within its reported 3σ."""
    from mricath_cli.config import ReconCameraConfig
    from mricath_cli.stages.reconstruct import calibrate_images

    cfg, rig, board, imgs = _board_images(["camera.distortion=[-24,0,0,0,0]"])
    cal, *_ = calibrate_images(imgs, board, ReconCameraConfig(focal_mm=150.0), cfg.calibration.registration, "t")
    assert abs(cal.dist[0] - (-24.0)) < 3 * cal.sigma["k1"] and cal.sigma["k1"] < 6.0


def test_compiled_tracker_matches_the_numpy_reference():
    from mricath_cli.vision import centerline as CL

    cfg = M.synth_config(M.CONDITIONS[0])
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 3)
    X, s = M.arc(0.0125, np.radians(-115.0))
    img = R.render_frame(rig, scene, ctx, X, s, M.RADIUS_MM, M.BAND_MM, np.random.default_rng(0)).astype(np.float32)
    Xc = rig.to_cam(np.array([[0, 0, M.RADIUS_MM], [0, 0, M.RADIUS_MM + 5]]))
    for uv in (rig.camera.project(Xc), rig.project_mirror(Xc)):
        r_px = rig.camera.f_px * M.RADIUS_MM / Xc[0, 2]
        a = CL.track(img, uv[0], uv[1] - uv[0], r_px, 3.0)
        b = CL.track_numpy(img, uv[0], uv[1] - uv[0], r_px, 3.0)
        assert abs(len(a) - len(b)) <= 1 and len(a) > 100
        n = min(len(a), len(b))
        assert np.abs(a[:n] - b[:n]).max() < 0.1


@pytest.fixture(scope="module")
def photos():
    from mricath_cli.vision.render import Board

    cfg = M.synth_config(M.Condition("photos", ("camera.distortion=[-24,0,0,0,0]", "scene.blur_sigma_px=1.2",
                                                 "scene.read_noise_dn=2", "scene.texture_dn=20")))
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 9)
    board = Board(9, 6, 6.0, 4.0)
    imgs, poses = M.handheld_photos(rig, scene, ctx, board, 25, seed=4)
    return rig, board, imgs


@pytest.mark.xdist_group("matrix_photos")  # one worker renders and detects the 25 photos once
def test_detector_finds_every_board_on_handheld_photos(photos):
    """25 photos of a hand-held board: perspective up to 45°, light ±50 % across, vignetting, blur, noise."""
    from mricath_cli.vision import calib as CB

    rig, board, imgs = photos
    found = [CB.find_boards(im, board, max_boards=1) for im in imgs]
    assert all(len(f) == 1 for f in found)


@pytest.mark.xdist_group("matrix_photos")  # one worker renders and detects the 25 photos once
def test_intrinsics_only_calibration_from_direct_photos(photos):
    """k1 (and f) from mirror-free photos: the distortion field within 0.5 px of the truth; an outlier photo is dropped."""
    from mricath_cli.vision import calib as CB

    rig, board, imgs = photos
    corners = [CB.find_boards(im, board, max_boards=1)[0] for im in imgs]
    corners[3] = corners[3] + np.random.default_rng(0).normal(0, 3.0, corners[3].shape)  # a blurred-by-motion shot
    K0 = rig.camera.K.copy()
    K0[0, 0] = K0[1, 1] = rig.camera.f_px / 1.004  # the nominal lens
    intr = CB.calibrate_intrinsics(corners, board, (rig.camera.width, rig.camera.height), K0)
    assert [r.index for r in intr.rejected] == [3]
    # (f itself is weakly determined from 6 m — 2–3 % here, far beyond OpenCV's formal σ; only
    # depth depends on it, which the registration absorbs — so the test is on the distortion)
    assert intr.sigma["k1"] < 3.0 and abs(intr.K[0, 0] - rig.camera.f_px) < 0.05 * rig.camera.f_px
    # the distortion field across the image (corners included) within 0.5 px of the truth
    W, H = rig.camera.width, rig.camera.height
    uv = np.stack(np.meshgrid(np.linspace(0, W - 1, 9), np.linspace(0, H - 1, 7)), -1).reshape(-1, 2)

    def displacement(K, dist):
        X = np.linalg.solve(K, G.to_h(uv).T).T  # rays of the ideal pixels
        return G.project(K, dist, X) - uv

    err = displacement(intr.K, intr.dist) - displacement(rig.camera.K, rig.camera.dist)
    assert np.abs(displacement(rig.camera.K, rig.camera.dist)).max() > 3.0  # a real distortion
    assert np.linalg.norm(err, axis=1).max() < 0.5
    assert intr.rms_px < 0.3


def test_flat_wall_refraction_apparent_points_lie_on_the_traced_rays():
    """The forward map (bisection on the angle) and the backward ray trace (Snell, vector form) agree;
    without a change of index the wall is invisible."""
    wall = R.FlatWall(G.unit(np.array([0.03, -0.05, 1.0])), 5500.0, 12.0, 1.52, 1.333)
    X = np.random.default_rng(1).uniform([-300, -200, 5600], [300, 200, 6300], (50, 3))
    A = wall.apparent(X)
    o, v = wall.trace(A)
    lam = ((X - o) * v).sum(1)
    assert np.linalg.norm(o + lam[:, None] * v - X, axis=1).max() < 1e-6
    assert np.allclose(A[:, 2], X[:, 2])
    same = R.FlatWall(wall.normal, 5500.0, 12.0, 1.0, 1.0)
    assert np.abs(same.apparent(X) - X).max() < 1e-6


def _frame(extra, k=0, seed=3):
    """(X, reconstruction) of shape ``k`` rendered under the overrides ``extra`` (computed once per module)."""
    return _frame_once(tuple(extra), k, seed)


@functools.lru_cache(maxsize=None)
def _frame_once(extra, k, seed):
    cfg = M.synth_config(M.Condition("c", tuple(extra)))
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, seed)
    _, X, s = M.shapes()[k]
    img = R.render_frame(rig, scene, ctx, X, s, M.RADIUS_MM, M.BAND_MM, np.random.default_rng(seed))
    return X, reconstruct_frame(img, rig, FrameParams(M.RADIUS_MM, M.L_MM))


def test_guide_wire_stops_the_tube_and_is_reported():
    """A 2 mm guide wire out of a straight tip (seen side-on): the tube ends at its own end, the wire is
    reported (projected length within 40 % of 2 mm), the tip within target."""
    X, res = _frame(["scene.wire_mm=2.0", "scene.wire_radius_mm=0.35"])
    assert res.flag == "" and 1.2 < res.protrusion_mm < 2.8
    assert np.linalg.norm(res.positions_mm[-1] - X[-1]) < M.TIP_TARGET_MM
    _, clean = _frame([])
    assert clean.protrusion_mm == 0.0


def test_residual_limit_follows_the_noise():
    """The measured noise tracks the rendered noise (image σ and each view's centreline σ_c, strong sensor noise
    against a clean frame); the χ² limit is √((floor² + σ_c²) χ²_{N_eff}(1 − α) / N_eff): it grows with σ_c
    and, at N_eff = 150, α = 10⁻³, sits 1.18 × above √(floor² + σ_c²)."""
    from types import SimpleNamespace

    from mricath_cli.vision.frame import residual_limit_px

    _, clean = _frame([])
    _, noisy = _frame(list(M.STRONG_NOISE))
    assert min(noisy.sigma_c_px) > 2 * max(clean.sigma_c_px)
    assert noisy.noise_dn > 3 * clean.noise_dn
    fit = SimpleNamespace(n_points=(150, 150), inflation=(1.0, 1.0))
    p = FrameParams(M.RADIUS_MM, M.L_MM)
    lim = [residual_limit_px(fit, 0, sc, p) for sc in (0.1, 1.0, 2.0)]
    assert lim[0] < lim[1] < lim[2]
    assert lim[1] / np.hypot(p.residual_floor_px, 1.0) == pytest.approx(1.18, abs=0.02)
