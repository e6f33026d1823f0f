"""Fold-over and self-crossing of the tube in a view (issue 21): the detector (``frame.fold_mask``) on generated
curves with the answer known by construction, and J-hooks drawn by a seeded generator (bend angle, bend radius,
bend plane, rig pose), rendered by ``vision/render.py`` and by the independent ray caster: no silent frame, every
flag's reason true against the truth. Slow (MRICATH_SLOW=1): more draws."""

import os

import numpy as np
import pytest

from mricath_cli.studies import synth_matrix as M
from mricath_cli.vision import _geometry as G
from mricath_cli.vision.frame import fold_mask

SLOW = os.environ.get("MRICATH_SLOW") == "1"


def _polyline(rng, kind, r_px):
    """A projected centreline (1 px steps) of a known kind: 'bend' (an arc of image radius ≥ r: a tube can bend
    so), 'foreshortened' (a monotone path with a slowing speed: a tip turning towards the camera), 'hairpin' (a
    U-turn of the projection back onto itself: folded along the viewing rays), 'crossing' (a loop over itself)."""
    a0 = rng.uniform(0, 2 * np.pi)
    rot = np.array([[np.cos(a0), -np.sin(a0)], [np.sin(a0), np.cos(a0)]])
    straight = np.stack([np.zeros(200), np.arange(200.0)], 1)
    if kind == "bend":
        rho = rng.uniform(1.05, 6.0) * r_px
        th = np.arange(0, rng.uniform(0.5, 1.0) * np.pi * 2 * 0.9, 1.0 / rho)  # up to ~320° of turn
        th = th[th < np.pi - 1e-9] if rho < 1.6 * r_px else th[th < np.pi]  # (a bend past 180° would cross: no)
        tail = np.stack([rho * (1 - np.cos(th)), 200 + rho * np.sin(th)], 1)
    elif kind == "foreshortened":
        t = np.cumsum(np.linspace(1.0, 0.02, 150))
        tail = np.stack([0.2 * t, 200 + t], 1)
    elif kind == "hairpin":
        gap = rng.uniform(0, 1.6) * r_px  # the branches' centres closer than the tube's width
        back = rng.uniform(1.5, 6.0) * r_px
        th = np.linspace(0, np.pi, 40)
        tail = np.vstack([np.stack([gap / 2 * (1 - np.cos(th)), 200 + gap / 2 * np.sin(th) * 0.2], 1),
                          np.stack([np.full(int(back), gap), 200 - np.arange(int(back), dtype=float)], 1)])
    else:  # crossing: a loop of radius ≥ r whose end passes back over the body
        rho = rng.uniform(2.0, 5.0) * r_px
        th = np.arange(0, 1.75 * np.pi, 1.0 / rho)
        tail = np.stack([rho * (1 - np.cos(th)), 200 + rho * np.sin(th)], 1)
        tail = np.vstack([tail, tail[-1] + np.arange(1, 4 * rho)[:, None] * np.array([-np.cos(0.25 * np.pi), -np.sin(0.25 * np.pi)])])
    return np.vstack([straight, tail]) @ rot.T + rng.uniform(0, 500, 2)


@pytest.mark.parametrize("seed", range(6))
def test_fold_mask_on_generated_curves(seed):
    """Bends a tube can make and monotone foreshortening are not folds; hairpins and crossings are, wherever
    drawn, at any tube radius."""
    rng = np.random.default_rng(seed)
    r_px = rng.uniform(3.0, 12.0)
    for kind, want in (("bend", False), ("foreshortened", False), ("hairpin", True), ("crossing", True)):
        uv = _polyline(rng, kind, r_px)
        uv = uv + rng.normal(0, 0.05 * r_px, uv.shape)  # centreline noise
        assert fold_mask(uv, r_px).any() == want, kind


def test_fold_truth_of_a_j_hook_edge_on_and_side_on():
    """The same J-hook (180°, ρ 12 mm) folds in the view that sees its plane edge-on, not in the other."""
    from mricath_cli.stages.synth import build_rig

    rig = build_rig(M.synth_config(M.Condition("c")))
    edge_direct, _ = M.j_hook(np.pi, 12.0, np.radians(90.0))  # its plane holds the direct view's rays (y)
    edge_mirror, _ = M.j_hook(np.pi, 12.0, np.radians(180.0))  # … the mirror view's (x)
    assert M.true_folds(rig, edge_direct) == ("fold-over in the direct view",)
    assert M.true_folds(rig, edge_mirror) == ("fold-over in the mirror view",)
    assert M.true_folds(rig, M.arc(0.0125, np.radians(-115.0))[0]) == ()


def _assert_rule(sc):
    assert sc.violations() == []  # unflagged frames within 0.25 mm RMS and 0.5 mm at the tip; every flag true


def test_j_hooks_never_silent_renderer():
    """Seeded J-hooks (renderer), each under its own drawn rig pose: 0 silent frames, every reason true; when slow (12
    draws) the experiment is not lost (some frames reconstructed: the other view carries the curve through the fold)."""
    sc = M.run_fold_cases(M.fold_cases(21, 12 if SLOW else 2))
    _assert_rule(sc)
    assert sc.unflagged or not SLOW


def test_j_hooks_never_silent_ray_caster():
    """The same rule on hooks rendered by the independent ray caster (≈ 6 s a frame: one draw; 8 and not lost when slow)."""
    sc = M.run_fold_cases(M.fold_cases(22, 8 if SLOW else 1), raycast=True)
    _assert_rule(sc)
    assert sc.unflagged or not SLOW


@pytest.mark.parametrize("renderer", ["render", "raycast"])
def test_a_j_hooks_shaft_is_drawn(renderer):
    """The shaft of a hook whose tip turns back up lies beyond the tip's end plane: both renderers draw it (the
    flat end cuts only the segments within 2r of the end) — the whole tube is dark along its true projection."""
    from mricath_cli.stages.synth import build_rig
    from mricath_cli.vision import raycast as RC
    from mricath_cli.vision import render as R

    cfg = M.synth_config(M.Condition("c", ("scene.read_noise_dn=0", "scene.gain_e_per_dn=0", "scene.texture_dn=0")))
    rig = build_rig(cfg)
    X, s = M.j_hook(np.radians(200.0), 12.0, 0.0)  # side-on in the direct view
    if renderer == "render":
        scene = cfg.scene.to_vision()
        img = R.render_frame(rig, scene, R.prepare(rig, scene, 1), X, s, M.RADIUS_MM, None, np.random.default_rng(0))
    else:
        img = RC.render_frame(rig, X, s, M.RADIUS_MM, np.zeros((0, 2)), RC.RayScene(read_noise_dn=0.0, gain_e_per_dn=0.0),
                              np.random.default_rng(0))
    uv = rig.camera.project(rig.to_cam(X))
    on = img[np.round(uv[10:-10, 1]).astype(int), np.round(uv[10:-10, 0]).astype(int)].astype(float)
    assert on.max() < cfg.scene.background_dn - 20  # dark everywhere along the centreline, the shaft included


def _hook_frame(theta_deg, rho_mm, phi_deg, seed=0):
    from mricath_cli.stages.synth import build_rig
    from mricath_cli.vision import render as R

    cfg = M.synth_config(M.Condition("c"))
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    X, s = M.j_hook(np.radians(theta_deg), rho_mm, np.radians(phi_deg))
    img = R.render_frame(rig, scene, R.prepare(rig, scene, seed), X, s, M.RADIUS_MM, None, np.random.default_rng(seed))
    return rig, X, s, img


@pytest.mark.parametrize("seed", range(3))
def test_track_along_follows_a_bend_the_tracker_loses(seed):
    """A hook seen obliquely in the direct view bends tighter in the image than the straight-predicting tracker follows;
    following the true projection displaced by a smooth drift of up to ±r/3 (a curve carried by the other view is
    not exact), :func:`centerline.track_along` stays on the tube to its end."""
    from mricath_cli.vision import centerline as CL

    rng = np.random.default_rng(seed)
    rig, X, s, img = _hook_frame(rng.uniform(100, 130), rng.uniform(20, 29), rng.uniform(68, 76), seed)
    Xc = rig.to_cam(X)
    uv = rig.camera.project(Xc)
    r_px = rig.camera.f_px * M.RADIUS_MM / Xc[:, 2].mean()
    img_f = img.astype(np.float32)
    coarse = CL.track(img_f, uv[2], uv[6] - uv[2], r_px, 3.0)
    from scipy.spatial import cKDTree

    def reach(pts):
        return s[cKDTree(uv).query(pts)[1]].max()

    k0 = int(np.argmin(np.abs(s - 0.4 * s[-1])))
    t = G.unit(np.gradient(uv, axis=0))
    drift = (r_px / 3) * np.sin(np.linspace(0, np.pi, len(uv) - k0) * rng.uniform(1, 3))
    path = uv[k0:] + drift[:, None] * np.stack([-t[k0:, 1], t[k0:, 0]], 1)
    got = CL.track_along(img_f, path, r_px, 3.0, 8 * r_px)
    assert reach(coarse) < s[-1] - 8.0  # the tracker alone stops in the bend
    assert reach(got) > s[-1] - 3.0  # followed to within ~2 r of the end
    d, k = cKDTree(uv).query(got)
    assert d[k < len(uv) - 1].max() < 0.5 * r_px  # and on the tube all the way (its end face past the last sample aside)


@pytest.mark.parametrize("seed", range(3))
def test_silhouette_error_sees_a_branch_the_other_view_cannot(seed):
    """A J-hook folded over in the direct view: its true curve matches the direct view's outline in the fold (RMS < the
    1 px limit); the same curve with its returning branch moved 0.6–1.5 mm along the mirror view's rays (invisible to
    the mirror) misses it by more."""
    from types import SimpleNamespace

    from mricath_cli.vision import frame as F

    rng = np.random.default_rng(seed)
    rig, X, s, img = _hook_frame(rng.uniform(170, 220), rng.uniform(14, 20), 90 + rng.normal(0, 5), seed)
    views = rig.views()
    r_px = rig.camera.f_px * M.RADIUS_MM / rig.to_cam(X)[:, 2].mean()
    ray = G.unit(views[1].center - X[-1])  # the mirror view's ray direction near the tip (its virtual centre)
    s0 = s[-1] - 0.75 * (s[-1] - s[np.argmax(X[:, 2])])
    shift = rng.uniform(0.6, 1.5) * np.clip((s - s0) / 5.0, 0, 1)[:, None] * ray[None]

    def curve(Y):
        return SimpleNamespace(sample=lambda tau: np.stack([np.interp(np.asarray(tau) * s[-1], s, Y[:, k]) for k in range(3)], 1))

    good, bad = curve(X), curve(X + shift)
    zone = F.fold_zone(good, views[0], r_px)
    assert zone.any()
    pts = views[0].project(X[s < 0.5 * s[-1]])[0]  # the view's centreline on the single-tube shaft
    e_good = F.silhouette_error_px(img, good, views[0], rig.camera, zone, r_px, pts)
    e_bad = F.silhouette_error_px(img, bad, views[0], rig.camera, F.fold_zone(bad, views[0], r_px), r_px, pts)
    assert e_good < F.FrameParams(M.RADIUS_MM, M.L_MM).max_silhouette_px < e_bad
