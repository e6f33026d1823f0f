"""A test matrix of synthetic rigs and conditions, scored against ground truth (issue 11).

Each *condition* is a set of ``--set`` overrides of ``configs/synth.yaml`` (rig, scene,
calibration images) on a small, wide-field base rig (0.2 mm/px, 1000 × 720 px, so that the
shapes below stay in view), plus the reconstruction settings a user of that rig would give
(e.g. the tip model). Every condition renders the same analytic shapes (planar arcs in
several planes, a sideways tip, an out-of-plane S-curve), reconstructs them — with the true
rig, or with a rig calibrated from rendered board images — and scores each frame:

* an **unflagged** frame must be within ``RMS_TARGET_MM`` at equal arc length and
  ``TIP_TARGET_MM`` at the tip;
* a **flagged** frame must have a *true* reason: the expected reasons of a condition
  (e.g. "mirror" when the mirror's edge cuts the reflection) are listed with it; a flag on a
  clean frame of a condition that expects none is a false flag;
* no condition may lose all of its frames to false flags.

Run ``python -m mricath_cli.studies.synth_matrix`` for the table; ``tests/test_vision_matrix.py``
asserts the rule on every condition. Thresholds are never tuned to one condition: the same
defaults serve all.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
RMS_TARGET_MM, TIP_TARGET_MM = 0.25, 0.5
L_MM, RADIUS_MM = 101.35, 1.59
BAND_MM = (69.9, 75.9)
BASE = ["camera.focal_mm=150.6", "camera.width_px=1000", "camera.height_px=720", "camera.principal_offset_px=[4,-2]",
        "camera.position_mm=[-40,-6000,45]", "camera.look_at_mm=[-40,0,45]"]


@dataclass(frozen=True)
class Condition:
    """One row of the matrix: synth overrides, reconstruction settings, the flags it may truly raise."""

    name: str
    synth: tuple[str, ...] = ()
    frame: dict = field(default_factory=dict)  # FrameParams overrides
    expected_flags: tuple[str, ...] = ()  # substrings of the true reasons this condition may raise
    calibrate: bool = False  # calibrate the rig from rendered board images (else: the true rig)
    calib: dict = field(default_factory=dict)  # calibration options (estimate_k1, …)
    outline_known: bool = True  # the mirror's outline is given to reconstruct (else only the plane)
    lens_photos: int = 0  # calibrate the lens first from this many direct photos of a hand-held board
    background: bool = False  # give reconstruct a catheter-free image of the scene (background subtraction)
    wall_model: bool = False  # reconstruct knows the tank wall: calibrates and triangulates through it (refracted rays)
    raycast: bool = False  # rendered by the independent ray caster (vision/raycast.py), not vision/render.py


def arc(kappa, phi, n=271):
    """Planar arc of curvature ``kappa`` from the base along z, bending towards (cos φ, sin φ, 0)."""
    s = np.linspace(0, L_MM, n)
    d = np.array([np.cos(phi), np.sin(phi), 0.0])
    if kappa == 0:
        return np.stack([0 * s, 0 * s, s], axis=1), s
    return (1 - np.cos(kappa * s))[:, None] / kappa * d + (np.sin(kappa * s) / kappa)[:, None] * [0, 0, 1], s


def s_curve(k1, k2, n=271):
    """Out-of-plane curve: curvature ``k1`` about y on the first half, ``k2`` about x on the second (Bishop integration)."""
    from ..vision import _geometry as G

    s = np.linspace(0, L_MM, n)
    ds = s[1] - s[0]
    X = np.zeros((n, 3))
    R = np.eye(3)
    for i in range(1, n):
        w = np.array([0.0, k1, 0.0]) if s[i] < L_MM / 2 else np.array([k2, 0.0, 0.0])
        R = R @ G.rotvec_to_matrix(w * ds)
        X[i] = X[i - 1] + R[:, 2] * ds
    return X, s


def j_hook(theta_rad, rho_mm, phi_rad, n=301):
    """A J-hook: straight from the base along z, then an arc of radius ``rho_mm`` through ``theta_rad`` (past 90°
    the tip turns back up) in the plane of z and (cos φ, sin φ, 0); length L_MM."""
    s = np.linspace(0, L_MM, n)
    s0 = L_MM - rho_mm * theta_rad
    a = np.clip(s - s0, 0, None) / rho_mm
    lat = rho_mm * (1 - np.cos(a))
    ax = np.where(s > s0, s0 + rho_mm * np.sin(a), s)
    return lat[:, None] * np.array([np.cos(phi_rad), np.sin(phi_rad), 0.0]) + ax[:, None] * np.array([0.0, 0.0, 1.0]), s


def shapes() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The matrix's ground-truth shapes (catheter frame), each (name, X (S, 3), s (S,))."""
    return [
        ("straight", *arc(0.0, 0.0)),
        ("arc +x", *arc(0.008, 0.0)),
        ("sideways tip", *arc(0.0115, np.radians(10.0))),
        ("arc -115°", *arc(0.0125, np.radians(-115.0))),
        ("arc +100°", *arc(0.0110, np.radians(100.0))),
        ("towards camera", *arc(0.0120, np.radians(-80.0))),
        ("away", *arc(0.0120, np.radians(80.0))),
        ("S-curve", *s_curve(0.010, -0.012)),
    ]


WALL = "tank_wall={distance_mm: 5500, thickness_mm: 12, n_glass: 1.52, n_water: 1.333, tilt_deg: [2, 3]}"
CHARUCO = ("calibration.board={type: charuco, nx: 6, ny: 4, square_mm: 6.5, marker_mm: 4.8, dictionary: DICT_4X4_50, "
           "margin_mm: 3.0}")
LOW_CONTRAST = ("scene.tube_dn=108", "scene.tube_shade_dn=10", "scene.specular_dn=6", "scene.coil_dn=96")
STRONG_NOISE = ("scene.read_noise_dn=7", "scene.gain_e_per_dn=4")
# issue 21's classes: what real tanks and catheters produce
NEW_CONDITIONS: list[Condition] = [
    Condition("highlight stripe +90 DN", ("scene.highlight_dn=90",)),
    Condition("highlight stripe +130 DN", ("scene.highlight_dn=130",)),
    Condition("highlight stripe +180 DN", ("scene.highlight_dn=180",)),
    Condition("guide wire 1 mm out of the tip", ("scene.wire_mm=1.0", "scene.wire_radius_mm=0.35")),
    Condition("guide wire 2 mm out of the tip", ("scene.wire_mm=2.0", "scene.wire_radius_mm=0.35")),
    Condition("tip bulb (r 2.0 mm, 1.1 mm past the end), flat tip declared", ("scene.bulb_radius_mm=2.0", "scene.bulb_overhang_mm=1.1"),
              expected_flags=("tip model",)),
    Condition("bubble at the tube's edge 4 mm from the tip", ("scene.bubble_radius_mm=1.0", "scene.bubble_s_mm=4")),
    Condition("low contrast: translucent tube 30 DN below the water", LOW_CONTRAST),
    Condition("strong sensor noise (7 DN read, 4 e-/DN)", STRONG_NOISE),
    Condition("a second dark tube crossing the scene", ("scene.distractor=[[-60,-20,20],[40,15,95],1.59]",)),
]
# the same classes rendered by the independent ray caster (its own geometry, shading and highlight model)
RAYCAST_CONDITIONS: list[Condition] = [
    Condition("ray caster: clean", raycast=True),
    Condition("ray caster: highlight stripe +130 DN", ("scene.highlight_dn=130",), raycast=True),
    Condition("ray caster: highlight stripe +180 DN", ("scene.highlight_dn=180",), raycast=True),
    Condition("ray caster: guide wire 2 mm", ("scene.wire_mm=2.0", "scene.wire_radius_mm=0.35"), raycast=True),
    Condition("ray caster: tip bulb, flat tip declared", ("scene.bulb_radius_mm=2.0", "scene.bulb_overhang_mm=1.1"),
              expected_flags=("tip model",), raycast=True),
    Condition("ray caster: low contrast translucent tube", LOW_CONTRAST, raycast=True),
    Condition("ray caster: strong sensor noise", STRONG_NOISE, raycast=True),
    Condition("ray caster: a second dark tube crossing", ("scene.distractor=[[-60,-20,20],[40,15,95],1.59]",), raycast=True),
]
CONDITIONS: list[Condition] = [
    Condition("clean"),
    Condition("camera 8 m", ("camera.position_mm=[-40,-8000,45]", "camera.focal_mm=200.8")),
    Condition("camera 3 m", ("camera.position_mm=[-40,-3000,45]", "camera.focal_mm=75.3")),
    Condition("mirror 52°", ("mirror.normal=[1.0,-0.78,0.0]",)),
    Condition("texture 20 DN + clutter", ("scene.texture_dn=20", "scene.clutter_count=60", "scene.clutter_dn=45")),
    Condition("heavy clutter: 150 blobs and cables as dark as the tube", ("scene.texture_dn=25", "scene.clutter_count=150", "scene.clutter_dn=60")),
    Condition("heavy clutter, catheter-free background image subtracted", ("scene.texture_dn=25", "scene.clutter_count=150",
                                                                          "scene.clutter_dn=60"), background=True),
    Condition("blur 1.8 px + noise", ("scene.texture_dn=20", "scene.blur_sigma_px=1.8", "scene.read_noise_dn=3", "scene.gain_e_per_dn=20")),
    Condition("hemispherical tip", ("scene.tip_cap_mm=1.59",), {"tip_cap_mm": 1.59}),
    Condition("blur + noise + clutter + texture 30 DN", ("scene.texture_dn=30", "scene.blur_sigma_px=1.8", "scene.read_noise_dn=3",
                                                        "scene.gain_e_per_dn=20", "scene.clutter_count=80", "scene.clutter_dn=50")),
    Condition("mirror edge cuts the reflection", ("mirror.height_mm=100", "mirror.center_mm=[-77,1,43]"),
              expected_flags=("mirror",)),
    Condition("mirror edge at the tip", ("mirror.height_mm=112", "mirror.center_mm=[-77,1,47]"),
              expected_flags=("mirror",)),
    Condition("calibrated, clean boards", calibrate=True),
    Condition("lens distortion 1 % at the corner, calibrated", ("camera.distortion=[-24,0,0,0,0]",), calibrate=True),
    Condition("lens distortion, lens from 12 direct hand-held photos", ("camera.distortion=[-24,0,0,0,0]",), calibrate=True,
              lens_photos=12),
    Condition("refraction: 12 mm glass wall 0.5 m before the catheter, water; calibrated in situ, pinhole model",
              (WALL,), calibrate=True),
    Condition("refraction, calibrated and triangulated through the wall (refracted rays)", (WALL,), calibrate=True, wall_model=True),
    Condition("ChArUco boards (6×4 corners, DICT_4X4_50), calibrated", (CHARUCO,), calibrate=True),
    Condition("one bad board image, calibrated", ("calibration.disturbed=[{index: 2, mirror_tilt_deg: 1.5}]",), calibrate=True),
    Condition("mirror edge cuts, outline unknown", ("mirror.height_mm=100", "mirror.center_mm=[-77,1,43]"),
              expected_flags=("mirror",), outline_known=False),
    Condition("mirror edge at the tip, outline unknown", ("mirror.height_mm=112", "mirror.center_mm=[-77,1,47]"),
              expected_flags=("mirror",), outline_known=False),
] + NEW_CONDITIONS + RAYCAST_CONDITIONS


@dataclass
class FrameScore:
    shape: str
    flag: str
    rms_arc_mm: float
    tip_mm: float
    length_mm: float
    note: str = ""
    true_reasons: tuple[str, ...] = ()  # what is truly wrong with this frame (from the ground truth)


@dataclass
class ConditionScore:
    condition: Condition
    frames: list[FrameScore]
    calib_note: str = ""

    @property
    def unflagged(self) -> list[FrameScore]:
        return [f for f in self.frames if not f.flag]

    def worst(self, key) -> float:
        v = [getattr(f, key) for f in self.unflagged]
        return float(max(v)) if v else float("nan")

    def violations(self) -> list[str]:
        """Unflagged frames off target, and false flags (reasons the condition cannot truly raise)."""
        out = []
        for f in self.frames:
            if not f.flag and not (f.rms_arc_mm <= RMS_TARGET_MM and f.tip_mm <= TIP_TARGET_MM):
                out.append(f"{f.shape}: unflagged but RMS {f.rms_arc_mm:.3f} mm, tip {f.tip_mm:.3f} mm")
            if f.flag and not any(e in f.flag for e in REASON_WORDS_OK(f.true_reasons)):
                out.append(f"{f.shape}: false flag {f.flag!r} (truly: {', '.join(f.true_reasons) or 'nothing wrong'})")
        return out


def REASON_WORDS_OK(true_reasons) -> list[str]:
    """Words a flag's reason may contain, given what is truly wrong with the frame."""
    words = {"mirror edge": ["mirror"], "image border": ["border"], "views touch": ["touch"],
             "a view's end is off": ["tip end disagrees", "end lost", "poor fit", "tip not consistent"],
             "something past the tip": ["tip end disagrees", "fitted length"],
             "a bulb": ["tip model", "tip end disagrees", "fitted length"],
             "another tube crosses it": ["supports only", "tip end disagrees", "poor fit", "touch"],
             # a fold makes the view's centreline ambiguous: the fit it gives is poor, or its tip off (measured facts)
             "fold-over in the direct view": ["fold-over in the direct view:", "poor fit", "tip end disagrees"],
             "fold-over in the mirror view": ["fold-over in the mirror view:", "poor fit", "tip end disagrees"],
             "fold-over in both views": ["fold-over in the direct view and the mirror view:"]}
    return [w for r in true_reasons for w in words[r]]


def true_conditions(rig, X_cath, scene_cap: float = 0.0, wall=None) -> tuple[str, ...]:
    """What is truly wrong with a frame, from its ground truth: the reflection leaves the mirror (or
    comes within a tube width of its edge), a view leaves the image, the two views touch."""
    from ..vision import _geometry as G

    out = []
    cam = rig.camera
    Xc = rig.to_cam(X_cath)
    r_px = cam.f_px * RADIUS_MM / Xc[:, 2].mean()
    app = (lambda Y: Y) if wall is None else wall.apparent
    ud, um = cam.project_ideal(app(Xc)), cam.project_ideal(app(rig.mirror.reflect(Xc)))
    poly = cam.project_ideal(app(rig.mirror.corners()))
    if rig.mirror.center is not None and (_outside_or_near(um, poly, 0.0).any()
                                          or _outside_or_near(_visible_end(rig, Xc, scene_cap, wall), poly, 2.0 * r_px).any()):
        out.append("mirror edge")
    w, h = cam.width, cam.height
    for u in (ud, um):
        if (u.min(0) < r_px).any() or u[:, 0].max() > w - 1 - r_px or u[:, 1].max() > h - 1 - r_px:
            out.append("image border")
            break
    dmin = np.sqrt(((ud[:, None] - um[None]) ** 2).sum(-1)).min()
    if dmin < 3.0 * r_px:
        out.append("views touch")
    return tuple(out)


def _visible_end(rig, Xc, cap_mm, wall=None) -> np.ndarray:
    """(1, 2) ideal pixels of the tube's true visible end in the mirror view (apex + the tip's overhang)."""
    return _visible_end_of(rig, rig.mirror.reflect(Xc), cap_mm, wall)[None]


def _visible_end_of(rig, Xv, cap_mm, wall=None) -> np.ndarray:
    """(2,) ideal pixels of the true visible end of the (real or reflected) camera-frame centreline ``Xv``
    (behind a ``wall``: of its apparent, refracted image)."""
    from ..vision import _geometry as G
    from ..vision.stereo import tip_overhang_mm

    Xv = Xv if wall is None else wall.apparent(Xv)
    t = G.unit(Xv[-1] - Xv[-2])
    cosv = abs(float(t @ G.unit(Xv[-1])))
    a, b = rig.camera.project_ideal(Xv[-1:])[0], rig.camera.project_ideal((Xv[-1] + t)[None])[0]
    return a + rig.camera.f_px / Xv[-1, 2] * tip_overhang_mm(RADIUS_MM, cap_mm, cosv) * G.unit(b - a)


def _end_off_mm(rig, X, res, cap_mm, wall=None) -> float:
    """How far (mm along the catheter) the worse view's detected visible end is from the true one:
    a tip-disagreement flag states a true fact when this exceeds half its tolerance."""
    from ..vision import _geometry as G

    Xc = rig.to_cam(X)
    worst = 0.0
    for v, Xv in enumerate((Xc, rig.mirror.reflect(Xc))):
        cl = res.centerlines[v]
        if cl is None:
            continue
        true_end = _visible_end_of(rig, Xv, cap_mm, wall)
        t = G.unit(Xv[-1] - Xv[-2])
        gain = np.sqrt(max(1 - float(t @ G.unit(Xv[-1])) ** 2, 1e-6))
        off_px = float(np.linalg.norm(rig.camera.undistort(cl.end[None])[0] - true_end))
        worst = max(worst, off_px / (rig.camera.f_px / Xv[-1, 2]) / gain)
    return worst


def _crosses(rig, X_cath, distractor) -> bool:
    """Whether the second tube's image comes within the sum of the radii of the catheter's, in either view."""
    P = np.linspace(np.asarray(distractor[0], float), np.asarray(distractor[1], float), 400)
    Xc, Pc = rig.to_cam(X_cath), rig.to_cam(P)
    r_px = rig.camera.f_px * (RADIUS_MM + float(distractor[2])) / Xc[:, 2].mean()
    for f in (lambda Y: Y, rig.mirror.reflect):
        a, b = rig.camera.project_ideal(f(Xc)), rig.camera.project_ideal(f(Pc))
        if np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min() < r_px:
            return True
    return False


def true_folds(rig, X_cath) -> tuple[str, ...]:
    """The views in which the true centreline folds over or crosses itself (``frame.fold_mask`` of its true
    projection, at the tube's true pixel radius), as true reasons "fold-over in the direct/mirror view"."""
    from ..vision.frame import fold_mask

    Xc = rig.to_cam(X_cath)
    r_px = rig.camera.f_px * RADIUS_MM / Xc[:, 2].mean()
    out = []
    for name, Y in (("direct", Xc), ("mirror", rig.mirror.reflect(Xc))):
        uv = rig.camera.project_ideal(Y)
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(uv, axis=0), axis=1))])
        dense = np.arange(0, s[-1], 1.0)  # ~1 px samples
        if fold_mask(np.stack([np.interp(dense, s, uv[:, 0]), np.interp(dense, s, uv[:, 1])], 1), r_px).any():
            out.append(f"fold-over in the {name} view")
    return tuple(out) + (("fold-over in both views",) if len(out) == 2 else ())


@dataclass(frozen=True)
class FoldCase:
    """One drawn J-hook frame: its shape, bend plane and rig pose (camera roll and offset)."""

    name: str
    X: np.ndarray
    s: np.ndarray
    synth: tuple[str, ...]


def fold_cases(seed: int, n: int, edge_on_fraction: float = 0.6) -> list[FoldCase]:
    """``n`` J-hooks drawn by ``seed``: bend angle U(90°, 240°), bend radius U(8 mm, min(30 mm, 0.75 L/θ)), the bend
    plane near edge-on in the direct view (its azimuth within N(0, 8°) of the viewing direction, ±) or in the
    mirror view for ``edge_on_fraction`` of them (where a fold-over happens), uniform otherwise; the camera rolled
    U(−8°, 8°) and moved U(±15 mm) across and U(±10 mm) along the catheter (its look-at moved alike)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        th = np.radians(rng.uniform(90.0, 240.0))
        rho = rng.uniform(8.0, min(30.0, 0.75 * L_MM / th))
        u = rng.uniform()
        if u < edge_on_fraction / 2:  # the direct view looks along +y
            phi, where = np.radians(90.0 + 180.0 * rng.integers(2) + rng.normal(0, 8.0)), "direct edge-on"
        elif u < edge_on_fraction:  # the mirror (normal ~45°) views along ±x
            phi, where = np.radians(180.0 * rng.integers(2) + rng.normal(0, 8.0)), "mirror edge-on"
        else:
            phi, where = rng.uniform(0, 2 * np.pi), "random plane"
        dx, dz, roll = rng.uniform(-15, 15), rng.uniform(-10, 10), rng.uniform(-8, 8)
        pose = (f"camera.position_mm=[{-40 + dx:.2f},-6000,{45 + dz:.2f}]", f"camera.look_at_mm=[{-40 + dx:.2f},0,{45 + dz:.2f}]",
                f"camera.roll_deg={roll:.2f}")
        X, s = j_hook(th, rho, phi)
        out.append(FoldCase(f"J {np.degrees(th):.0f}° ρ {rho:.1f} φ {np.degrees(phi) % 360:.0f}° ({where})", X, s, pose))
    return out


def run_fold_cases(cases: list[FoldCase], raycast: bool = False, seed: int = 11) -> ConditionScore:
    """Render each J-hook under its own rig pose (``vision/render.py`` or the ray caster), reconstruct and score it
    (true reasons: :func:`true_conditions`, :func:`true_folds`, a view's end truly off)."""
    cond = Condition(("ray caster: " if raycast else "") + "J-hook / fold-over (drawn planes and rig poses)",
                     expected_flags=("fold-over",), raycast=raycast)
    frames = []
    for k, c in enumerate(cases):
        frames += run_condition(Condition(cond.name, c.synth, raycast=raycast), [(c.name, c.X, c.s)], seed + k).frames
    return ConditionScore(cond, frames)


def _outside_or_near(uv, poly, margin_px) -> np.ndarray:
    """Points of ``uv`` outside the convex polygon ``poly`` or within ``margin_px`` of its edges."""
    import cv2

    c = np.asarray(poly, np.float32).reshape(-1, 1, 2)
    d = np.array([cv2.pointPolygonTest(c, (float(x), float(y)), True) for x, y in uv])
    return d < margin_px


_RENDERS: dict = {}  # content digest of a render's inputs → its image(s): conditions of the same rig share them
_RENDERS_MAX = 160  # about 115 MB of 1000 × 720 images: the matrix's conditions that share a rig run close together


def _digest(*parts) -> str:
    """A digest of ``parts`` by content: arrays by dtype, shape and bytes, dataclasses field by field, numbers exactly."""
    import hashlib

    h = hashlib.blake2b(digest_size=20)

    def feed(o):
        if isinstance(o, np.ndarray):
            h.update(f"a{o.dtype.str}{o.shape}".encode())
            h.update(np.ascontiguousarray(o).tobytes())
        elif is_dataclass(o) and not isinstance(o, type):
            h.update(f"d{type(o).__qualname__}".encode())
            for f in fields(o):
                feed(getattr(o, f.name))
        elif isinstance(o, (list, tuple)):
            h.update(f"l{len(o)}(".encode())
            for v in o:
                feed(v)
            h.update(b")")
        elif o is None or isinstance(o, (bool, int, float, str, np.number)):
            h.update(f"{type(o).__name__}:{o!r};".encode())
        else:
            raise TypeError(f"no content digest for {type(o).__name__}")

    for p in parts:
        feed(p)
    return h.hexdigest()


def _rendered(key: str, render):
    """``render()`` once per process for the inputs digested in ``key`` (:func:`_digest`); a copy each time."""
    if key not in _RENDERS:
        if len(_RENDERS) >= _RENDERS_MAX:
            _RENDERS.pop(next(iter(_RENDERS)))
        _RENDERS[key] = render()
    out = _RENDERS[key]
    return [a.copy() for a in out] if isinstance(out, list) else out.copy()


def prepared(rig, scene, seed: int, wall=None):
    """``render.prepare`` and the content key of its inputs (the key of every image rendered with this context)."""
    from ..vision import render as R

    return R.prepare(rig, scene, seed, wall), _digest("context", rig, scene, seed, wall)


def synth_config(cond: Condition):
    from ..config import SynthConfig, load_config

    cfg, _ = load_config(SynthConfig, ROOT / "configs" / "synth.yaml", BASE + list(cond.synth))
    return cfg


def run_condition(cond: Condition, shape_list=None, seed: int = 11) -> ConditionScore:
    """Render the shapes under one condition, reconstruct each frame and score it against its truth."""
    from ..artifacts import ShapeSet
    from ..vision import render as R
    from ..vision.frame import FrameParams, reconstruct_frame
    from ..stages.reconstruct import accuracy
    from ..stages.synth import build_rig

    cfg = synth_config(cond)
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    from ..stages.synth import build_wall

    ctx, ctx_key = prepared(rig, scene, seed, build_wall(cfg))
    params = FrameParams(RADIUS_MM, L_MM, **cond.frame)
    rig_used, calib_note = rig, ""
    if cond.calibrate:
        rig_used, calib_note = calibrated_rig(cfg, rig, scene, ctx, cond, seed, ctx_key)
    if not cond.outline_known:
        from dataclasses import replace

        rig_used = replace(rig_used, mirror=replace(rig_used.mirror, center=None, outline_px=None))
    out = []
    bg = _rendered(_digest("background", ctx_key, seed + 999), lambda: R.finish(
        rig, scene, ctx, R.compose(rig, scene, ctx, [], []), np.random.default_rng(seed + 999))) if cond.background else None
    for k, (name, X, s) in enumerate(shape_list or shapes()):
        rng = np.random.default_rng(seed + 1000 + k)
        if cond.raycast:
            from ..vision import raycast as RC

            rs = ray_scene(cfg.scene)
            img = _rendered(_digest("ray cast", rig, X, s, RADIUS_MM, [BAND_MM], rs, seed + 1000 + k),
                            lambda: RC.render_frame(rig, X, s, RADIUS_MM, [BAND_MM], rs, rng))
        else:
            img = _rendered(_digest("frame", ctx_key, X, s, RADIUS_MM, BAND_MM, seed + 1000 + k),
                            lambda: R.render_frame(rig, scene, ctx, X, s, RADIUS_MM, BAND_MM, rng))
        res = reconstruct_frame(img, rig_used, params, bg)
        truth_reasons = true_conditions(rig, X, scene.tip_cap_mm, ctx.wall)
        truth_reasons += (("something past the tip",) if scene.wire_mm > 0 else ()) + (("a bulb",) if scene.bulb_radius_mm > 0 else ())
        truth_reasons += true_folds(rig, X)
        if scene.distractor and _crosses(rig, X, scene.distractor):
            truth_reasons += ("another tube crosses it",)
        if res.centerlines[1] is not None and _end_off_mm(rig, X, res, scene.tip_cap_mm, ctx.wall) > 0.5 * params.max_tip_disagreement_mm:
            truth_reasons += ("a view's end is off",)
        note = ""
        if res.tip is not None:
            note = f"tip arcs {res.tip.arc_mm[0] - L_MM:+.2f}/{res.tip.arc_mm[1] - L_MM:+.2f} gain {res.tip.gain[0]:.2f}/{res.tip.gain[1]:.2f}"
        if res.flag:
            out.append(FrameScore(name, res.flag, np.nan, np.nan, res.length_mm, note, truth_reasons))
            continue
        truth = ShapeSet(s, X[None], np.zeros((1, len(s), 4)), np.zeros((1, 1)), ["c"], "truth")
        acc = accuracy(truth, res.positions_mm[None], np.array([res.length_mm]), np.array([True]))
        out.append(FrameScore(name, "", float(acc["rms_arc_mm"][0]), float(acc["tip_mm"][0]), res.length_mm, note, truth_reasons))
    return ConditionScore(cond, out, calib_note)


def ray_scene(sc):
    """The ray caster's scene for a synth ``scene:`` config: the same levels, extras and noise; the
    highlight from a light source (Phong, its peak ``highlight_dn``), not a drawn stripe."""
    from ..vision.raycast import RayScene

    return RayScene(background_dn=sc.background_dn, mirror_dn=sc.mirror_background_dn, tube_dn=sc.tube_dn,
                    diffuse_dn=sc.tube_shade_dn, band_dn=sc.coil_dn - sc.tube_dn, specular_dn=sc.highlight_dn,
                    mount_dn=sc.mount_dn, mount_half_mm=tuple(sc.mount_half_mm), mount_height_mm=sc.mount_height_mm,
                    wire_mm=sc.wire_mm, wire_radius_mm=sc.wire_radius_mm, bulb_radius_mm=sc.bulb_radius_mm,
                    bulb_overhang_mm=sc.bulb_overhang_mm,
                    distractor=() if sc.distractor is None else (tuple(sc.distractor[0]), tuple(sc.distractor[1]), sc.distractor[2]),
                    blur_sigma_px=sc.blur_sigma_px, read_noise_dn=sc.read_noise_dn, gain_e_per_dn=sc.gain_e_per_dn)


def calibrated_rig(cfg, rig, scene, ctx, cond: Condition, seed: int, ctx_key: str | None = None):
    """Render the board and registration images of ``cfg`` (knocked-mirror images included) and
    calibrate a rig from them with the calibration of ``reconstruct``; the mirror's outline is
    given as a user would measure it (its projected corners). With ``ctx_key`` (:func:`prepared`) the
    images are rendered once per process for the same inputs. Returns (rig, note)."""
    from dataclasses import replace

    from ..config import ReconCameraConfig
    from ..vision import render as R
    from ..vision.rig import Camera, Mirror, Rig
    from ..stages.reconstruct import calibrate_images
    from ..stages.synth import board_poses, knocked_rig

    board = cfg.calibration.board.to_vision()
    poses, reg = board_poses(cfg, rig, board)
    knocked = {d.index: d.mirror_tilt_deg for d in cfg.calibration.disturbed}
    images = []
    for i, (Rb, tb) in enumerate(poses + [reg]):
        rig_i = knocked_rig(rig, knocked[i]) if i in knocked else rig

        def render(rig_i=rig_i, Rb=Rb, tb=tb, i=i):
            return R.render_board(rig_i, scene, ctx, board, Rb, tb, np.random.default_rng(seed + 500 + i))

        img = render() if ctx_key is None else _rendered(_digest("board", ctx_key, rig_i, board, Rb, tb, seed + 500 + i), render)
        images.append((f"board_{i:02d}.png" if i < len(poses) else "registration.png", img))
    cam_cfg = ReconCameraConfig(focal_mm=cfg.camera.focal_mm / 1.004, pixel_mm=cfg.camera.pixel_mm, **cond.calib)
    intr = None
    if cond.lens_photos:
        from ..vision import calib as CB
        from ..vision.render import Board

        big = Board(9, 6, 6.0, 4.0)
        def shoot():
            return handheld_photos(rig, scene, ctx, big, cond.lens_photos, seed + 77)[0]

        photos = shoot() if ctx_key is None else _rendered(_digest("photos", ctx_key, big, cond.lens_photos, seed + 77), shoot)
        K0 = rig.camera.K.copy()
        K0[0, 0] = K0[1, 1] = cam_cfg.focal_mm / cam_cfg.pixel_mm
        K0[:2, 2] = [(rig.camera.width - 1) / 2, (rig.camera.height - 1) / 2]
        intr = CB.calibrate_intrinsics([CB.find_boards(p, big, max_boards=1)[0] for p in photos], big,
                                       (rig.camera.width, rig.camera.height), K0)
    wall = ctx.wall if cond.wall_model else None
    cal, used, rejected, R_cc, t_cc = calibrate_images(images, board, cam_cfg, cfg.calibration.registration, "matrix", intr,
                                                       wall=wall)
    cam = Camera(cal.K, cal.dist, rig.camera.width, rig.camera.height)
    outline = replace(rig, wall=ctx.wall).project_direct(rig.mirror.corners())  # as a user would click it (through the wall)
    out = Rig(cam, Mirror(cal.normal, cal.d, outline_px=outline), R_cc, t_cc, wall)
    sig = ", ".join(f"{k} ± {v:.2g}" for k, v in cal.sigma.items())
    note = (f"calibration RMS {cal.rms_direct_px:.2f}/{cal.rms_mirror_px:.2f} px, k1 {cal.dist[0]:.3g}, k2 {cal.dist[1]:.3g} ({sig}); "
            f"rejected: {'; '.join(f'{n} ({r})' for n, r in rejected) or 'none'}")
    return replace(out), note


def handheld_photos(rig, scene, ctx, board, n: int, seed: int, gradient=0.5, vignetting=0.35, max_tilt_deg=45.0):
    """``n`` photos of a hand-held board (direct view only) at random places across the field, tilted
    up to ``max_tilt_deg`` about a random in-plane axis and turned about its normal, under uneven
    light. Returns (images, [(R, t)] true poses, camera frame)."""
    from ..vision import _geometry as G
    from ..vision import render as R

    rng = np.random.default_rng(seed)
    cam = rig.camera
    imgs, poses = [], []
    Z = float(rig.to_cam(np.zeros((1, 3)))[0, 2])
    center = np.array([(board.nx - 1) * board.square_mm / 2, (board.ny - 1) * board.square_mm / 2, 0.0])
    for _ in range(100 * n):
        if len(imgs) == n:
            break
        uv = rng.uniform([0.2 * cam.width, 0.2 * cam.height], [0.8 * cam.width, 0.8 * cam.height])
        c = Z * np.linalg.solve(cam.K, np.array([uv[0], uv[1], 1.0]))
        ax = rng.standard_normal(2)
        tilt = np.radians(rng.uniform(10, max_tilt_deg)) * np.array([ax[0], ax[1], 0.0]) / np.linalg.norm(ax)
        Rb = G.rotvec_to_matrix(tilt) @ G.rotvec_to_matrix(np.array([0, 0, rng.uniform(-np.pi, np.pi)]))
        tb = c - Rb @ center
        Hd, _ = R.board_homographies(rig, board, Rb, tb)
        ph = G.to_h(board.plate_corners()[:, :2]) @ Hd.T
        pp = ph[:, :2] / ph[:, 2:3]
        if pp.min() < 2 or pp[:, 0].max() > cam.width - 3 or pp[:, 1].max() > cam.height - 3 or not R.board_faces(rig, Rb, tb)[0]:
            continue
        imgs.append(R.render_photo(rig, scene, ctx, board, Rb, tb, rng, gradient, vignetting))
        poses.append((Rb, tb))
    if len(imgs) < n:
        raise RuntimeError(f"only {len(imgs)} of {n} hand-held poses fit the image")
    return imgs, poses


def table(scores: list[ConditionScore]) -> list[str]:
    lines = [f"| condition | frames | flagged (reasons) | worst unflagged RMS mm | worst unflagged tip mm | violations |",
             "|---|---|---|---|---|---|"]
    for sc in scores:
        flags = {}
        for f in sc.frames:
            if f.flag:
                flags[f.flag.split(" (")[0]] = flags.get(f.flag.split(" (")[0], 0) + 1
        fl = "; ".join(f"{n}× {r}" for r, n in flags.items()) or "–"
        lines.append(f"| {sc.condition.name} | {len(sc.frames)} | {sum(bool(f.flag) for f in sc.frames)}: {fl} | "
                     f"{sc.worst('rms_arc_mm'):.3f} | {sc.worst('tip_mm'):.3f} | {len(sc.violations())} |")
    return lines


def main() -> None:
    from ..vision.calib import reuse_detections

    with reuse_detections():  # conditions calibrating the same rendered boards detect them once
        _main()


def _main() -> None:
    import sys

    names = sys.argv[1:]
    scores = []
    for c in CONDITIONS:
        if names and not any(n in c.name for n in names):
            continue
        sc = run_condition(c)
        scores.append(sc)
        if sc.calib_note:
            print(f"  [{c.name}] {sc.calib_note}")
        for v in sc.violations():
            print(f"  [{c.name}] {v}")
        for f in sc.frames:
            print(f"    {c.name:32s} {f.shape:16s} rms {f.rms_arc_mm:.3f} tip {f.tip_mm:.3f} len {f.length_mm:.2f} {f.note} {f.flag}")
    if not names or any(n in "J-hook / fold-over" for n in names):
        for raycast, seed, n in ((False, FOLD_SEED, FOLD_DRAWS), (True, FOLD_SEED + 1, FOLD_DRAWS // 2)):
            sc = run_fold_cases(fold_cases(seed, n), raycast=raycast)
            scores.append(sc)
            for v in sc.violations():
                print(f"  [{sc.condition.name}] {v}")
    print("\n".join(table(scores)))


FOLD_SEED, FOLD_DRAWS = 21, 16  # the J-hook draws of the full matrix (tests/test_vision_fold.py: a subset)


if __name__ == "__main__":
    main()


def bias_field(cond: Condition | None = None, shape_list=None, seeds=range(8)) -> dict:
    """The centreline extraction's systematic error (issue 28) on rendered shapes with the exact rig: for each
    shape, the reconstruction error e(s) = X̂(s) − X(s) at 21 equal arc lengths over noise ``seeds`` (fresh
    texture and noise each), split into its mean over the seeds (the bias field) and the scatter about it;
    and each view's 2D lateral offset of the centreline points from the true projection (signed along the
    curve's left normal, px), mean over the seeds, in 10 bins of the arc. Returns {shape: {...}}."""
    from ..artifacts import ShapeSet
    from ..vision import render as R
    from ..vision.frame import FrameParams, reconstruct_frame
    from ..stages.synth import build_rig

    cond = cond or CONDITIONS[0]
    cfg = synth_config(cond)
    rig = build_rig(cfg)
    scene = cfg.scene.to_vision()
    params = FrameParams(RADIUS_MM, L_MM, **cond.frame)
    out = {}
    sq = np.linspace(0, L_MM, 21)
    for k, (name, X, s) in enumerate(shape_list or shapes()):
        errs, lat = [], []
        for seed in seeds:
            ctx, ctx_key = prepared(rig, scene, 100 + seed)
            img = _rendered(_digest("frame", ctx_key, X, s, RADIUS_MM, BAND_MM, 2000 + 31 * seed + k), lambda: R.render_frame(
                rig, scene, ctx, X, s, RADIUS_MM, BAND_MM, np.random.default_rng(2000 + 31 * seed + k)))
            res = reconstruct_frame(img, rig, params)
            if res.flag:
                continue
            sr = np.linspace(0, res.length_mm, len(res.positions_mm))
            Xr = np.stack([np.interp(sq, sr, res.positions_mm[:, c]) for c in range(3)], 1)
            Xt = np.stack([np.interp(sq, s, X[:, c]) for c in range(3)], 1)
            errs.append(Xr - Xt)
            lat.append([_lateral_offsets(rig, X, s, res.centerlines[v], v) for v in range(2)])
        E = np.array(errs)
        mean = E.mean(0)
        out[name] = {"n": len(E), "s_mm": sq, "bias_mm": mean, "scatter_mm": np.sqrt(((E - mean) ** 2).sum(-1).mean(0)),
                     "systematic_fraction": float((mean ** 2).sum() / max((E ** 2).sum(-1).mean(0).sum(), 1e-18)),
                     "lateral_px": np.nanmean(np.array(lat), axis=0)}
    return out


def _lateral_offsets(rig, X, s, cl, view: int, bins: int = 10) -> np.ndarray:
    """Mean signed lateral offset (px, along the true projected curve's left normal) of a view's centreline
    points from the true projection, in ``bins`` bins of the arc length."""
    from scipy.spatial import cKDTree

    Xc = rig.to_cam(X)
    Y = Xc if view == 0 else rig.mirror.reflect(Xc)
    uv = rig.camera.project_ideal(Y)
    t = np.gradient(uv, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    nrm = np.stack([-t[:, 1], t[:, 0]], 1)
    p = rig.camera.undistort(cl.points)
    _, k = cKDTree(uv).query(p)
    k = np.clip(k, 1, len(uv) - 2)
    # the offset from the true curve's local chord through the nearest sample
    off = ((p - uv[k]) * nrm[k]).sum(1)
    b = np.minimum((s[k] / s[-1] * bins).astype(int), bins - 1)
    return np.array([off[b == i].mean() if np.any(b == i) else np.nan for i in range(bins)])
