"""Rig calibration: mirror-plane recovery from synthetic corners (incl. reversed mirror order), board IDs."""

from pathlib import Path

import numpy as np
import pytest

from mricath_cli.config import SynthConfig, load_config
from mricath_cli.stages.synth import board_poses, build_rig
from mricath_cli.vision import calib as CB
from mricath_cli.vision import render as R

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SMALL = ["camera.focal_mm=150.6", "camera.width_px=750", "camera.height_px=600", "camera.principal_offset_px=[4,-2]"]


@pytest.fixture(scope="module")
def setup():
    cfg, _ = load_config(SynthConfig, CONFIGS / "synth.yaml", SMALL)
    rig = build_rig(cfg)
    board = cfg.calibration.board.to_vision()
    poses, reg = board_poses(cfg, rig, board)
    return cfg, rig, board, poses + [reg]


def _corners(rig, board, Rb, tb):
    X = board.object_points() @ Rb.T + tb
    return rig.camera.project(X), rig.project_mirror(X)


def test_mirror_plane_from_synthetic_corners_with_reversed_mirror_order(setup, rng):
    _, rig, board, poses = setup
    K = rig.camera.K
    pairs = []
    # tilted poses only: a board exactly on the camera/mirror bisector is symmetric under the
    # reflection, which the board's colours (not the geometry) disambiguate (next test)
    poses = poses[1:5]
    for Rb, tb in poses:
        d, m = _corners(rig, board, Rb, tb)
        d = d + rng.normal(0, 0.05, d.shape)
        m = m + rng.normal(0, 0.05, m.shape)
        # what a detector returns for the mirrored board: the rows in reverse order
        m_detected = m.reshape(board.ny, board.nx, 2)[::-1].reshape(-1, 2)
        vp = CB.pair_corners(d, m_detected, board, K, None)
        assert vp is not None
        assert np.abs(vp.mirror_px - m).max() < 0.3  # physical IDs recovered
        assert vp.consistency < 1e-2
        # taking the detector order as the physical one is caught by the reflection test
        wrong = CB.pair_corners(d, m_detected, board, K, None, mirror_ids=m_detected)
        assert wrong is None or (not wrong.ids_verified and wrong.consistency > 3 * vp.consistency)
        pairs.append(vp)
    cal = CB.calibrate_rig(pairs, board, K)
    assert cal.success
    assert max(cal.rms_direct_px, cal.rms_mirror_px) < 0.1
    ang = np.degrees(np.arccos(np.clip(cal.normal @ rig.mirror.normal, -1, 1)))
    assert ang < 0.02
    assert abs(cal.d - rig.mirror.d) < 1.0
    for (Rb, tb), Re, te in zip(poses, cal.R_boards, cal.t_boards):
        assert np.abs(te - tb).max() < 1.0
        assert np.degrees(np.arccos(np.clip((np.trace(Rb.T @ Re) - 1) / 2, -1, 1))) < 0.05


def test_rendered_board_gets_physical_ids_in_both_views(setup):
    cfg, rig, board, poses = setup
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 1)
    Rb, tb = poses[1]
    img = R.render_board(rig, scene, ctx, board, Rb, tb, np.random.default_rng(3))
    dets = CB.find_boards(img, board)
    assert len(dets) == 2
    vp = CB.pair_views(img, dets, board, rig.camera.K, None)
    d, m = _corners(rig, board, Rb, tb)
    assert np.abs(vp.direct_px - d).max() < 0.5
    assert np.abs(vp.mirror_px - m).max() < 0.5


def test_missing_board_raises(setup):
    cfg, rig, board, _ = setup
    scene = cfg.scene.to_vision()
    ctx = R.prepare(rig, scene, 1)
    img = R.finish(rig, scene, ctx, R.compose(rig, scene, ctx, [], []), np.random.default_rng(0))
    with pytest.raises(CB.BoardNotFound):
        CB.pair_views(img, CB.find_boards(img, board), board, rig.camera.K, None)
