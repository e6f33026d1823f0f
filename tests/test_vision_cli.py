"""``mricath synth`` + ``mricath reconstruct`` end to end on a tiny experiment, and bad inputs (exit 2, file named)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from _memo import memoized
from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SMALL = ["camera.focal_mm=150.6", "camera.width_px=750", "camera.height_px=600"]  # 0.2 mm/px
# one worker (make test: --dist loadgroup) builds the experiment and calibrates its rig for every test here
pytestmark = pytest.mark.xdist_group("vision_cli")


@pytest.fixture(scope="module", autouse=True)
def _calibrate_once():
    """The tests reconstruct the same experiment's board images again and again: its board detection and rig
    calibration run once per distinct input (the detection through calib.reuse_detections, as the vision matrix
    tests; the calibration through tests/_memo.py: the same results, bit for bit), every other step of each
    reconstruct (reading, pairing, checks, frames, artifacts) runs in every test."""
    from mricath_cli.vision import calib

    with calib.reuse_detections(), memoized((calib, "calibrate_robust")) as stats:
        yield stats


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    d = tmp_path_factory.mktemp("exp")
    cur = d / "currents_in.csv"
    cur.write_text("time_index,axial_a,side_x_a,side_y_a\n0,0,0,0\n1,0.09,0.03,0.0\n2,-0.08,-0.04,0.02\n")
    sets = SMALL + [f"truth.actuation.currents_csv={cur}"]
    r = run_cli("synth", CONFIGS / "synth.yaml", "-o", d, *[a for s in sets for a in ("--set", s)])
    assert r.returncode == 0, r.stderr
    assert "3 frames" in r.stdout
    cfg = yaml.safe_load((CONFIGS / "reconstruct.yaml").read_text())
    cfg["catheter"] = str(CONFIGS / "catheter.yaml")
    cfg["calibration"]["images"] = str(d / "calib" / "board_*.png")
    cfg["registration"]["image"] = str(d / "calib" / "registration.png")
    cfg["frames"] = {"images": str(d / "frames" / "frame_*.png"), "currents_csv": str(d / "currents.csv")}
    cfg["truth"] = str(d / "truth.h5")
    cfg["camera"]["focal_mm"] = 150.0
    return d, cfg


def _write(tmp_path, cfg, name="rec.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_synth_then_reconstruct_meets_targets(experiment, tmp_path):
    import h5py

    d, cfg = experiment
    out = tmp_path / "measured.h5"
    r = run_cli("reconstruct", _write(tmp_path, cfg), "-o", out)
    assert r.returncode == 0, r.stderr
    assert "met on 3/3 frames" in r.stdout
    assert "reprojection RMS" in r.stdout
    with h5py.File(out) as h:
        assert h.attrs["kind"] == "shape_set" and h.attrs["model"] == "measured"
        assert h["positions_mm"].shape == (3, 101, 3)
        assert h["valid"][()].all()
        assert (h["accuracy/tip_mm"][()] <= 0.5).all()
        assert h["reconstruct/rms_px"].shape == (3, 2)
        assert np.allclose(h["currents_a"][()][1], [0.09, 0.03, 0.0])
    with h5py.File(tmp_path / "rig.h5") as h:
        assert h.attrs["kind"] == "rig"
        assert h["calibration/rms_per_image_px"].shape == (6, 2)
    # the rig artifact is reusable: reconstruct again without calibrating
    cfg2 = dict(cfg, rig=str(tmp_path / "rig.h5"), calibration=None, registration=None)
    r = run_cli("reconstruct", _write(tmp_path, cfg2, "rec2.yaml"), "-o", tmp_path / "m2.h5", "--json",
                env={"MRICATH_PROGRESS": "1"})
    assert r.returncode == 0, r.stderr
    assert "met on 3/3 frames" in r.stderr and "reconstructing frames: 3/3 frames (100 %)" in r.stderr
    import json

    d = json.loads(r.stdout)
    assert d["summary"]["n_reconstructed"] == 3 and d["summary"]["accuracy"]["tip_mm"]["max"] <= 0.5
    assert d["artifacts"] == {"shapes": str(tmp_path / "m2.h5")}


def _fails(tmp_path, cfg, needle):
    r = run_cli("reconstruct", _write(tmp_path, cfg), "-o", tmp_path / "x.h5")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "x.h5").exists()
    return r.stderr


def test_missing_frame_image(experiment, tmp_path):
    d, cfg = experiment
    missing = str(d / "frames" / "nope.png")
    cfg = dict(cfg, frames=dict(cfg["frames"], images=[str(d / "frames" / "frame_000.png"), missing, missing]))
    _fails(tmp_path, cfg, "nope.png")


def test_wrong_size_image(experiment, tmp_path):
    import cv2

    d, cfg = experiment
    small = tmp_path / "board_small.png"
    cv2.imwrite(str(small), cv2.imread(str(d / "calib" / "board_00.png"), 0)[:500, :700])
    cfg = dict(cfg, calibration=dict(cfg["calibration"], images=[str(small)]))
    err = _fails(tmp_path, cfg, "board_small.png")
    assert "700×500" in err


def test_unreadable_image(experiment, tmp_path):
    d, cfg = experiment
    bad = tmp_path / "board_bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\nthis is not an image")
    cfg = dict(cfg, calibration=dict(cfg["calibration"], images=[str(bad)]))
    _fails(tmp_path, cfg, "board_bad.png")


def test_board_not_found(experiment, tmp_path):
    d, cfg = experiment
    frame = str(d / "frames" / "frame_001.png")
    cfg = dict(cfg, calibration=dict(cfg["calibration"], images=[frame]))
    err = _fails(tmp_path, cfg, "frame_001.png")
    assert "board" in err


def test_bad_rig_artifact(experiment, tmp_path):
    d, cfg = experiment
    junk = tmp_path / "rig.h5"
    junk.write_text("not hdf5")
    cfg = dict(cfg, rig=str(junk), calibration=None, registration=None)
    _fails(tmp_path, cfg, "rig.h5")


def test_synth_rejects_a_board_pose_that_hides_from_the_mirror(tmp_path):
    cfg = yaml.safe_load((CONFIGS / "synth.yaml").read_text())
    cfg["truth"]["catheter"] = str(CONFIGS / "catheter.yaml")
    cfg["truth"]["actuation"] = {"currents_a": [[0.0, 0.0, 0.0]]}
    cfg["calibration"]["poses"][1]["tilt_deg"] = [0, 0, 120]  # turned away from the mirror
    p = tmp_path / "synth.yaml"
    p.write_text(yaml.safe_dump(cfg))
    r = run_cli("synth", p, "-o", tmp_path / "out", *[a for s in SMALL for a in ("--set", s)])
    assert r.returncode == 2, r.stderr
    assert "calibration.poses.1" in r.stderr and "face" in r.stderr
    assert not (tmp_path / "out" / "truth.h5").exists()


def test_video_input_with_frame_map_and_fixed_rate_and_rig_reuse(experiment, tmp_path):
    """The frames as a lossless video (with extra frames between the time indices): mapped by a CSV
    or a fixed frame rate, reconstructed as from the images; the second run reuses rig.h5."""
    import cv2

    d, cfg = experiment
    imgs = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted((d / "frames").glob("frame_*.png"))]
    vid = tmp_path / "run.avi"
    h, w = imgs[0].shape
    wr = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"FFV1"), 10.0, (w, h), False)
    for im in imgs:  # time index k at video frame 2k + 1 (10 frames/s, 0.2 s apart, from 0.1 s)
        wr.write(np.full_like(im, 128))
        wr.write(im)
    wr.release()
    fmap = tmp_path / "frames.csv"
    fmap.write_text("time_index,frame\n0,1\n1,3\n2,5\n")
    out = tmp_path / "measured.h5"
    for i, frames in enumerate(({"video": str(vid), "frame_map_csv": str(fmap)},
                                {"video": str(vid), "fps": 10.0, "interval_s": 0.2, "start_s": 0.1})):
        c = dict(cfg, frames=dict(frames, currents_csv=cfg["frames"]["currents_csv"]))
        r = run_cli("reconstruct", _write(tmp_path, c), "-o", out)
        assert r.returncode == 0, r.stderr
        assert "met on 3/3 frames" in r.stdout
        assert ("reused" in r.stdout) == (i == 1)
    # a time index past the video's end is named
    c = dict(cfg, frames={"video": str(vid), "fps": 10.0, "interval_s": 2.0, "currents_csv": cfg["frames"]["currents_csv"]})
    r = run_cli("reconstruct", _write(tmp_path, c), "-o", out)
    assert r.returncode == 2 and "run.avi" in r.stderr and "frame 20" in r.stderr


def test_tank_wall_config_checked(experiment, tmp_path):
    """A bad tank wall exits 2 naming the file and the field: an index below 1, a wall behind the catheter, a
    reused rig calibrated without the configured wall; the rig records the wall it was calibrated with."""
    import h5py

    d, cfg = experiment
    wall = {"distance_mm": 5500.0, "thickness_mm": 12.0, "n_glass": 1.52, "n_water": 1.333}
    err = _fails(tmp_path, dict(cfg, tank_wall=dict(wall, n_water=0.5)), "rec.yaml")
    assert "tank_wall.n_water" in err
    err = _fails(tmp_path, dict(cfg, tank_wall=dict(wall, distance_mm=7000.0)), "rec.yaml")
    assert "tank_wall.distance_mm" in err and "water" in err
    # (the sample has no wall: this only checks the plumbing — the rig records it, a reuse must match it;
    # and the true mirror outline encloses the reflected boards)
    from mricath_cli.artifacts import read_rig
    from mricath_cli.models.camera import rig_from_data

    true_outline = rig_from_data(read_rig(d / "truth.h5")).mirror.outline_px.tolist()  # the true rectangle, observed px
    r = run_cli("reconstruct", _write(tmp_path, dict(cfg, tank_wall=dict(wall, n_glass=1.0, n_water=1.0),
                                                     mirror_outline_px=true_outline)), "-o",
                tmp_path / "m.h5", "--rig-out", tmp_path / "rig_wall.h5")
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "rig_wall.h5") as h:
        assert h["tank_wall/distance_mm"][()] == 5500.0 and h["tank_wall/distance_mm"].attrs["unit"] == "mm"
    reuse = dict(cfg, rig=str(tmp_path / "rig_wall.h5"), calibration=None, registration=None)
    err = _fails(tmp_path, reuse, "rec.yaml")
    assert "tank_wall" in err and "with a tank wall" in err


def test_mirror_outline_must_enclose_the_reflected_boards(experiment, tmp_path):
    """A configured outline that leaves out board corners seen in the mirror is wrong: exit 2 naming the field."""
    d, cfg = experiment
    err = _fails(tmp_path, dict(cfg, mirror_outline_px=[[0, 0], [60, 0], [60, 60], [0, 60]]), "rec.yaml")
    assert "mirror_outline_px" in err and "corners outside" in err
    # (the true outline passes: test_tank_wall_config_checked)
