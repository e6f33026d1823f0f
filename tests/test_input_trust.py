"""Fault injection: every untrusted input gets a correct result or exit 2 with one line (issue 9).

One named test per promise, grouped by class of fault, so a regression names the promise it
broke: foreign storage, NaN, params checks, shape-set shapes, whole-experiment atomicity,
OS errors, the umask, size limits, messages, exit codes, and property-based mutation of
configs and artifacts (hypothesis, fixed seed, small budget).
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIGS, ROOT, run_cli
from mricath_cli.artifacts import (ArtifactWriter, Provenance, ShapeSet, check_artifact, read_shape_set, write_shape_set)
from mricath_cli.errors import ArtifactError, InputError

PROFILE = settings(max_examples=25, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))


# ---- helpers -------------------------------------------------------------------------------
def one_line_error(r, *needles: str) -> None:
    """Exit 2, exactly one line on stderr, no traceback, mentioning every needle."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


def stray_files(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp")


def shape_set(T=3, S=11, n_coils=3) -> ShapeSet:
    s = np.linspace(0.0, 101.35, S)
    pos = np.zeros((T, S, 3))
    pos[:, :, 2] = s
    quat = np.zeros((T, S, 4))
    quat[..., 0] = 1.0
    return ShapeSet(s_mm=s, positions_mm=pos, quaternions_wxyz=quat, currents_a=np.zeros((T, n_coils)),
                    coil_names=["axial", "side_x", "side_y"][:n_coils], model="measured", valid=np.ones(T, bool),
                    flag_reason=np.array([""] * T, dtype=object))


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "catheter.yaml")
    shutil.copy(CONFIGS / "prb_3r_star_paper.yaml", tmp_path / "prb_3r_star_paper.yaml")
    shutil.copytree(CONFIGS / "loads", tmp_path / "loads")
    (tmp_path / "cur.csv").write_text("time_index,axial_a,side_x_a,side_y_a\n0,0.0,0.0,0.0\n1,0.1,0.02,0.0\n2,-0.1,0.0,0.01\n")
    (tmp_path / "sim.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {currents_csv: cur.csv}\n"
                                       "output: {n_samples: 11}\n")
    write_shape_set(tmp_path / "measured.h5", shape_set(), Provenance("test"))
    (tmp_path / "cmp.yaml").write_text("catheter: catheter.yaml\nmeasured: measured.h5\nmodels:\n  - {label: 3R, model: {type: prb, n: 3}}\n"
                                       "figures: {enabled: false}\n")
    return tmp_path


def tamper(path: Path, fn) -> None:
    with h5py.File(path, "r+") as f:
        fn(f)


def replace(f, name, data):
    del f[name]
    f[name] = data


# ---- 1. data from outside the file --------------------------------------------------------
def test_foreign_external_storage_refused(work):
    raw = work / "secret.bin"
    raw.write_bytes(np.arange(99, dtype="<f8").tobytes())
    m = work / "measured.h5"

    def fn(f):
        del f["positions_mm"]
        f.create_dataset("positions_mm", shape=(3, 11, 3), dtype="<f8", external=[(str(raw), 0, h5py.h5f.UNLIMITED)])
    tamper(m, fn)
    r = run_cli("compare", work / "cmp.yaml", "-o", work / "c.h5")
    one_line_error(r, "measured.h5", "positions_mm", "external storage")
    assert not (work / "c.h5").exists()


def test_foreign_external_link_to_fifo_does_not_hang(work):
    fifo = work / "pipe.h5"
    os.mkfifo(fifo)
    tamper(work / "measured.h5", lambda f: (f.__delitem__("positions_mm"), f.__setitem__("positions_mm", h5py.ExternalLink(str(fifo), "/x"))))
    t0 = time.monotonic()
    r = run_cli("compare", work / "cmp.yaml", "-o", work / "c.h5")
    assert time.monotonic() - t0 < 60
    one_line_error(r, "positions_mm", "external link")


def test_foreign_virtual_dataset_refused(work):
    src = work / "other.h5"
    with h5py.File(src, "w") as g:
        g["d"] = np.zeros((3, 11, 3))
    layout = h5py.VirtualLayout(shape=(3, 11, 3), dtype="f8")
    layout[:] = h5py.VirtualSource(str(src), "d", shape=(3, 11, 3))
    tamper(work / "measured.h5", lambda f: (f.__delitem__("positions_mm"), f.create_virtual_dataset("positions_mm", layout)))
    with pytest.raises(ArtifactError, match="virtual dataset"):
        read_shape_set(work / "measured.h5")


def test_foreign_soft_link_and_fifo_input_refused(work):
    tamper(work / "measured.h5", lambda f: (f.__delitem__("valid"), f.__setitem__("valid", h5py.SoftLink("/flag_reason"))))
    with pytest.raises(ArtifactError, match="soft link"):
        read_shape_set(work / "measured.h5")
    fifo = work / "in.h5"
    os.mkfifo(fifo)
    with pytest.raises(ArtifactError, match="not a regular file"):
        read_shape_set(fifo)


# ---- 2. NaN never passes ------------------------------------------------------------------
def test_nan_position_on_a_valid_case_refused(work):
    tamper(work / "measured.h5", lambda f: f["positions_mm"].__setitem__((1, 4, 0), np.nan))
    r = run_cli("compare", work / "cmp.yaml", "-o", work / "c.h5")
    one_line_error(r, "measured.h5", "positions_mm", "NaN", "case 1")
    assert not (work / "c.h5").exists()


def test_nan_allowed_only_on_flagged_cases(work):
    def fn(f):
        f["positions_mm"][1, 4, 0] = np.nan
        f["valid"][1] = False
    tamper(work / "measured.h5", fn)
    assert not read_shape_set(work / "measured.h5").valid[1]


def _reference_problem(tmp_path):
    import mricath_cli.stages.calibrate as cal
    from mricath_cli.config import CalibrateConfig, parse_config, resolve_paths

    data = {"catheter": str(CONFIGS / "catheter.yaml"),
            "loads": {"name": "small", "groups": [{"name": "tip_fx", "at": "tip", "direction": [1, 0, 0, 0, 0, 0], "values": [0.01, 0.02]}]},
            "reference": {"model": {"type": "prb", "n": 6, "layout": "centered"}}, "optimizer": {"particles": 4, "iterations": 2}}
    cfg = parse_config(CalibrateConfig, data, "t")
    resolve_paths(cfg, tmp_path)
    return cal, cfg, cal.resolve_problem(cfg, "t")


@pytest.mark.parametrize("damage", ["nan", "finite_edit", "drop_dataset"])
def test_nan_reference_cache_recomputed_not_reused(tmp_path, damage):
    cal, cfg, problem = _reference_problem(tmp_path)
    cache = tmp_path / "reference.h5"
    r1, reused1 = cal.get_reference(problem, cfg, cache, Provenance("t"), "t")
    assert not reused1 and cal.get_reference(problem, cfg, cache, Provenance("t"), "t")[1]
    edits = {"nan": lambda f: f["positions_mm"].__setitem__((0, 0, 0), np.nan),
             "finite_edit": lambda f: f["positions_mm"].__setitem__((0, 0, 0), f["positions_mm"][0, 0, 0] + 1.0),
             "drop_dataset": lambda f: f.__delitem__("cases/valid")}
    tamper(cache, edits[damage])
    r2, reused2 = cal.get_reference(problem, cfg, cache, Provenance("t"), "t")
    assert not reused2 and ("checksum" in r2.cache_note or "unusable" in r2.cache_note), r2.cache_note
    assert np.array_equal(r2.positions_mm, r1.positions_mm)
    assert cal.get_reference(problem, cfg, cache, Provenance("t"), "t")[1]


def test_nan_reference_never_overwrites_another_kind(tmp_path):
    cal, cfg, problem = _reference_problem(tmp_path)
    other = tmp_path / "shapes.h5"
    write_shape_set(other, shape_set(), Provenance("t"))
    before = other.read_bytes()
    with pytest.raises(ArtifactError, match="'shape_set' artifact; refusing to overwrite"):
        cal.get_reference(problem, cfg, other, Provenance("t"), "t")
    foreign = tmp_path / "notes.txt"
    foreign.write_text("mine")
    ref, reused = cal.get_reference(problem, cfg, foreign, Provenance("t"), "t")  # recomputed, the file left alone
    assert not reused and "not an mricath artifact, so it is left untouched" in ref.cache_note, ref.cache_note
    assert other.read_bytes() == before and foreign.read_text() == "mine"


@pytest.mark.parametrize("content", [b"\x00\xff garbage \x13" * 40, b"\x89HDF\r\n\x1a\n" + b"\x00" * 64])
def test_garbage_reference_cache_recomputed_with_reason(tmp_path, content):
    """A garbage-byte (or truncated-HDF5) cache: one line saying why, recomputed as the README promises, never replaced."""
    cal, cfg, problem = _reference_problem(tmp_path)
    cache = tmp_path / "reference.h5"
    good, _ = cal.get_reference(problem, cfg, tmp_path / "good.h5", Provenance("t"), "t")
    cache.write_bytes(content)
    ref, reused = cal.get_reference(problem, cfg, cache, Provenance("t"), "t")
    assert not reused and "\n" not in ref.cache_note
    assert "unusable" in ref.cache_note and "recomputed, not cached" in ref.cache_note, ref.cache_note
    assert np.array_equal(ref.positions_mm, good.positions_mm) and cache.read_bytes() == content


# ---- 3. params.h5 checked like params YAML ------------------------------------------------
def _params_h5(path: Path, lengths, k) -> Path:
    with ArtifactWriter(path, "params", Provenance("test"), {"model": "bad"}) as w:
        w.dataset("params/lengths_mm", np.asarray(lengths, float), "mm")
        w.dataset("params/stiffness_nmm_per_rad", np.asarray(k, float), "N·mm/rad")
    return path


GOOD_L = [20.0, 30.0, 30.0, 21.35]
GOOD_K = [[1.0, 1.0, 0.5]] * 3


@pytest.mark.parametrize("lengths,k,needle", [
    ([-20.0, 70.0, 30.0, 21.35], GOOD_K, "lengths_mm: expected values > 0"),
    ([0.0, 50.0, 30.0, 21.35], GOOD_K, "lengths_mm: expected values > 0"),
    ([np.nan, 50.0, 30.0, 21.35], GOOD_K, "lengths_mm: contains NaN"),
    (GOOD_L, [[1.0, np.nan, 0.5]] * 3, "stiffness_nmm_per_rad: contains NaN"),
    (GOOD_L, [[0.0, 1.0, 0.5]] * 3, "stiffness_nmm_per_rad: expected values > 0"),
    (GOOD_L, [[-1.0, 1.0, 0.5]] * 3, "stiffness_nmm_per_rad: expected values > 0"),
    (GOOD_L, [[1.0, 1.0, 0.5]] * 2, "stiffness_nmm_per_rad: expected shape (n=3, 3)"),
    (GOOD_L, [[1.0, 1.0]] * 3, "stiffness_nmm_per_rad: expected shape"),
    ([20.0, 30.0, 30.0, 20.0], GOOD_K, "links sum to 100 mm but the catheter is 101.35 mm"),
])
def test_params_h5_tampered(work, lengths, k, needle):
    from mricath_cli.models.inputs import build_prb
    from mricath_cli.config import ModelConfig

    p = _params_h5(work / "params.h5", lengths, k)
    from mricath_cli.models.inputs import build_catheter

    cath, _, _ = build_catheter(work / "catheter.yaml")
    with pytest.raises(InputError) as e:
        build_prb(ModelConfig(params=p), cath)
    assert needle in str(e.value) and "params.h5" in str(e.value)


def test_params_h5_tampered_cli_one_line(work):
    _params_h5(work / "params.h5", [-20.0, 70.0, 30.0, 21.35], GOOD_K)
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--set", "model.params=" + str(work / "params.h5"))
    one_line_error(r, "params.h5", "params/lengths_mm")
    assert not (work / "o.h5").exists()


# ---- 4. shape-set shapes fully checked ----------------------------------------------------
SHAPE_FAULTS = {
    "positions_T_S_2": (lambda f: replace(f, "positions_mm", np.zeros((3, 11, 2))), "positions_mm: expected shape (T=3, S=11, 3)"),
    "swapped": (lambda f: (f.move("positions_mm", "tmp"), f.move("quaternions_wxyz", "positions_mm"), f.move("tmp", "quaternions_wxyz")),
                "expected shape"),
    "valid_wrong_length": (lambda f: replace(f, "valid", np.ones(2, bool)), "valid: expected shape (T=3,)"),
    "valid_not_bool": (lambda f: replace(f, "valid", np.ones(3)), "valid: expected booleans"),
    "s_not_monotonic": (lambda f: f["s_mm"].__setitem__(5, 0.0), "increase strictly"),
    "s_not_from_zero": (lambda f: f["s_mm"].__setitem__(0, 1.0), "start at 0"),
    "zero_quaternions": (lambda f: f["quaternions_wxyz"].__setitem__((2, 3), np.zeros(4)), "unit quaternions"),
    "n_cases_string": (lambda f: f.attrs.__setitem__("n_cases", "3"), "n_cases: expected an integer"),
    "n_cases_mismatch": (lambda f: f.attrs.__setitem__("n_cases", 16), "expected shape (T=16"),
    "coil_names_not_json": (lambda f: f.attrs.__setitem__("coil_names", "axial"), "coil_names: expected a JSON list"),
    "currents_inf": (lambda f: f["currents_a"].__setitem__((0, 0), np.inf), "currents_a: contains NaN or infinite"),
    "group_for_dataset": (lambda f: (f.__delitem__("s_mm"), f.create_group("s_mm")), "is a group"),
    "unit_changed": (lambda f: f["positions_mm"].attrs.__setitem__("unit", "m"), "unit attribute is 'm'; expected 'mm'"),
}


@pytest.mark.parametrize("fault", sorted(SHAPE_FAULTS))
def test_shape_set_shapes(work, fault):
    fn, needle = SHAPE_FAULTS[fault]
    tamper(work / "measured.h5", fn)
    with pytest.raises(ArtifactError) as e:
        read_shape_set(work / "measured.h5")
    assert needle in str(e.value)


def test_shape_set_shapes_cli_report_is_true(work):
    tamper(work / "measured.h5", SHAPE_FAULTS["valid_wrong_length"][0])
    r = run_cli("compare", work / "cmp.yaml", "-o", work / "c.h5")
    one_line_error(r, "measured.h5", "valid")


# ---- 5. synth is atomic as a whole --------------------------------------------------------
SMALL = ["camera.focal_mm=150.6", "camera.width_px=750", "camera.height_px=600"]
# the killed run: images of the same size (the same PNG writes, the same window to kill in), rendered without
# supersampling or blur (a quarter of the rendering's CPU): what is tested is the staging, not the picture
QUICK = ["scene.supersample=1", "scene.blur_sigma_px=0"]


def _synth(out: Path, cur: Path, *more, wait=True):
    args = [sys.executable, "-m", "mricath_cli", "synth", str(CONFIGS / "synth.yaml"), "-o", str(out)]
    for s in SMALL + [f"truth.actuation.currents_csv={cur}", *more]:
        args += ["--set", s]
    if wait:  # the signal tests kill only the Popen run: the others run in this process
        return run_cli(*args[3:])
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def old_experiment(tmp_path_factory):
    """The experiment a killed synth must leave whole: a finished synth into a folder holding a user's file (the
    same for both signals: made once, copied into each test)."""
    d = tmp_path_factory.mktemp("old")
    cur = d / "cur.csv"
    cur.write_text("time_index,axial_a,side_x_a,side_y_a\n0,0,0,0\n1,0.09,0.03,0.0\n")
    exp = d / "exp"
    exp.mkdir()
    (exp / "README.md").write_text("my notes\n")
    r = _synth(exp, cur, *QUICK)  # the old experiment's pictures do not matter either: only that it stays whole
    assert r.returncode == 0, r.stderr
    assert (exp / "README.md").read_text() == "my notes\n"  # foreign files are carried over
    return exp


# the killed run's frames: its kill window after frame_001 appears is the PNG writes of 14 frames and 6 boards
# (over a third of the run's wall time, against 50 ms of polling); more frames would only render more before it opens
KILLED_FRAMES = 16


@pytest.mark.xdist_group("killed_synth")  # one worker makes the old experiment for both signals
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_synth_killed_midway_leaves_old_experiment_whole(tmp_path, sig, old_experiment):
    exp = tmp_path / "exp"
    shutil.copytree(old_experiment, exp)
    before = _snapshot(exp)
    many = tmp_path / "many.csv"
    many.write_text("time_index,axial_a,side_x_a,side_y_a\n" + "".join(f"{i},0.05,0.01,0.0\n" for i in range(KILLED_FRAMES)))
    p = _synth(exp, many, *QUICK, wait=False)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not any(tmp_path.glob(".exp.*/frames/frame_001.png")):
        time.sleep(0.05)
    assert any(tmp_path.glob(".exp.*/frames/frame_001.png")), "synth never started writing"
    p.send_signal(sig)
    p.wait(60)
    assert _snapshot(exp) == before  # the old experiment, byte for byte: never half new
    if sig == signal.SIGTERM:
        assert p.returncode == 130 and "Traceback" not in p.stderr.read()
        assert stray_files(tmp_path) == []  # a catchable signal cleans up its staging folder


# ---- 6. OS errors are one line, with no stray file ----------------------------------------
def test_os_output_parent_is_a_file(work):
    (work / "afile").write_text("x")
    one_line_error(run_cli("simulate", work / "sim.yaml", "-o", work / "afile" / "o.h5"), "afile", "is a file")


def test_os_output_is_a_directory(work):
    (work / "adir.h5").mkdir()
    one_line_error(run_cli("simulate", work / "sim.yaml", "-o", work / "adir.h5"), "adir.h5", "is a directory")


def test_os_output_overwrites_another_kind_refused(work):
    _params_h5(work / "params.h5", GOOD_L, GOOD_K)
    before = (work / "params.h5").read_bytes()
    one_line_error(run_cli("simulate", work / "sim.yaml", "-o", work / "params.h5"), "params.h5", "refusing to overwrite")
    assert (work / "params.h5").read_bytes() == before


def test_os_unwritable_directory(work, monkeypatch):
    """As root, permissions do not bite: inject the PermissionError a read-only directory gives."""
    from typer.testing import CliRunner

    from mricath_cli.main import app

    real = os.replace

    def deny(src, dst, *a, **k):
        if str(dst).endswith("o.h5"):
            raise PermissionError(13, "Permission denied", str(dst))
        return real(src, dst, *a, **k)
    monkeypatch.setattr(os, "replace", deny)
    r = CliRunner().invoke(app, ["simulate", str(work / "sim.yaml"), "-o", str(work / "o.h5")])
    assert r.exit_code == 2
    assert "Permission denied" in r.output and "o.h5" in r.output
    assert stray_files(work) == [] and not (work / "o.h5").exists()


def test_os_disk_full(work):
    """RLIMIT_FSIZE makes writes fail as a full disk does (EFBIG instead of ENOSPC)."""
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
    r = subprocess.run([sys.executable, "-m", "mricath_cli", "simulate", str(work / "sim.yaml"), "-o", str(work / "o.h5"),
                        "--set", "output.n_samples=2001"], capture_output=True, text=True, preexec_fn=limit, timeout=300)
    one_line_error(r, "o.h5")
    assert stray_files(work) == [] and not (work / "o.h5").exists()


# ---- 7. files honour the umask --------------------------------------------------------------
@pytest.mark.parametrize("umask,mode,process", [(0o022, 0o644, True), (0o002, 0o664, False), (0o077, 0o600, False)])
def test_umask_honoured(work, umask, mode, process):
    """The umask a command starts with (a process started under it) and the one it runs under (set in this process
    just before the call: read at write time, not at import)."""
    args = ["simulate", str(work / "sim.yaml"), "-o", str(work / "o.h5")]
    if process:
        r = subprocess.run([sys.executable, "-m", "mricath_cli", *args], capture_output=True, text=True,
                           preexec_fn=lambda: os.umask(umask), timeout=300)
    else:
        old = os.umask(umask)
        try:
            r = run_cli(*args)
        finally:
            os.umask(old)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE((work / "o.h5").stat().st_mode) == mode


def test_umask_side_files_and_folders(tmp_path):
    from mricath_cli.artifacts import atomic_dir, atomic_path

    old = os.umask(0o027)
    try:
        with atomic_path(tmp_path / "a.csv") as t:
            t.write_text("x")
        with atomic_dir(tmp_path / "exp") as d:
            (d / "sub").mkdir()
            (d / "sub" / "f.png").write_bytes(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.csv").stat().st_mode) == 0o640
    assert stat.S_IMODE((tmp_path / "exp").stat().st_mode) == 0o750
    assert stat.S_IMODE((tmp_path / "exp" / "sub").stat().st_mode) == 0o750


# ---- 8. limits on the size of the work ----------------------------------------------------
def test_limits_load_group_values(work):
    (work / "big.yaml").write_text("name: big\ngroups:\n  - {name: huge, at: tip, direction: [1, 0, 0, 0, 0, 0], linspace: [0, 1, 100000000]}\n")
    (work / "sim2.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {load_set: big.yaml}\n")
    t0 = time.monotonic()
    r = run_cli("simulate", work / "sim2.yaml", "-o", work / "o.h5")
    assert time.monotonic() - t0 < 60
    one_line_error(r, "big.yaml", "groups.0", "100,000,000 values in load group 'huge'", "limits.max_cases")
    r = run_cli("simulate", work / "sim2.yaml", "-o", work / "o.h5", "--set", "limits.max_cases=200000000",
                "--set", "solver.max_iter=0")
    assert r.returncode == 2 and "max_iter" in r.stderr  # the limit was raised; the next check speaks


def test_limits_image_size(work, tmp_path):
    import zlib

    png = tmp_path / "huge.png"
    ihdr = (200000).to_bytes(4, "big") * 2 + bytes([8, 0, 0, 0, 0])
    chunk = lambda t, d: len(d).to_bytes(4, "big") + t + d + zlib.crc32(t + d).to_bytes(4, "big")  # noqa: E731
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    from mricath_cli.models.camera import read_image

    with pytest.raises(InputError, match="200000×200000 px, above limits.max_image_pixels"):
        read_image(png, max_pixels=50_000_000)
    r = run_cli("synth", CONFIGS / "synth.yaml", "-o", tmp_path / "e", "--set", "camera.width_px=200000", "--set", "camera.height_px=200000")
    one_line_error(r, "synth.yaml", "camera", "max_image_pixels")


def test_limits_path_points(tmp_path):
    cfg = yaml.safe_load((CONFIGS / "actuate_circle_ci.yaml").read_text())
    cfg["catheter"] = str(CONFIGS / "catheter.yaml")
    cfg["evaluate_models"] = []
    cfg["path"]["circle"]["n_points"] = 100000
    p = tmp_path / "a.yaml"
    p.write_text(yaml.safe_dump(cfg))
    one_line_error(run_cli("actuate", p, "-o", tmp_path / "a.h5"), "path.circle.n_points", "max_path_points")
    csv = tmp_path / "path.csv"
    csv.write_text("x_mm,y_mm,z_mm\n" + "0,20,97\n" * 20)
    cfg["path"] = {"csv": str(csv), "match": "position"}
    p.write_text(yaml.safe_dump(cfg))
    one_line_error(run_cli("actuate", p, "-o", tmp_path / "a.h5", "--set", "limits.max_path_points=10"), "path.csv", "max_path_points")


def test_limits_particles_iterations(work):
    cfg = yaml.safe_load((CONFIGS / "calibrate_ci.yaml").read_text())
    cfg["optimizer"].update(particles=10000, iterations=100000)
    p = work / "cal.yaml"
    p.write_text(yaml.safe_dump(cfg))
    t0 = time.monotonic()
    r = run_cli("calibrate", p, "-o", work / "p.h5")
    assert time.monotonic() - t0 < 60
    one_line_error(r, "optimizer", "10000 × 100000", "max_particle_iterations")
    assert not (work / "reference.h5").exists()


# ---- 9. messages ----------------------------------------------------------------------------
MESSAGE_FAULTS = {
    "no_kind": (lambda f: f.attrs.__delitem__("kind"), "kind: expected one of"),
    "inputs_json_not_json": (lambda f: f.attrs.__setitem__("inputs_json", "{not json"), "inputs_json: expected a JSON dict"),
    "schema_version_string": (lambda f: f.attrs.__setitem__("schema_version", "1"), "schema_version: expected the integer 1, found '1' (str)"),
    "schema_version_other": (lambda f: f.attrs.__setitem__("schema_version", 7), "found version 7, this mricath reads version 1"),
}


@pytest.mark.parametrize("fault", sorted(MESSAGE_FAULTS))
def test_messages_inspect(work, fault):
    fn, needle = MESSAGE_FAULTS[fault]
    tamper(work / "measured.h5", fn)
    one_line_error(run_cli("inspect", work / "measured.h5"), "measured.h5", needle)


def test_messages_bit_flipped_file(work):
    m = work / "measured.h5"
    b = bytearray(m.read_bytes())
    for i in range(0, 2048, 7):
        b[i] ^= 0xFF
    m.write_bytes(bytes(b))
    one_line_error(run_cli("inspect", m), "measured.h5")


def test_messages_bad_environment_override_blamed_on_it(work):
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", env={"MRICATH_SET": "model.n=abc"})
    one_line_error(r, "MRICATH_SET 'model.n=abc'", "model.n")


def test_messages_truncated_png(tmp_path, capfd):
    """One message naming the file; the C decoder's own complaints (libpng writes to file descriptor 2) silenced:
    capfd captures the file descriptors themselves, as a subprocess's stderr would."""
    import cv2

    from mricath_cli.stages.reconstruct import read_image

    png = tmp_path / "t.png"
    cv2.imwrite(str(png), (np.random.default_rng(0).random((200, 300)) * 255).astype(np.uint8))
    png.write_bytes(png.read_bytes()[:3000])
    capfd.readouterr()
    with pytest.raises(InputError) as e:
        read_image(png)
    assert capfd.readouterr().err == "" and "t.png" in str(e.value) and "truncated or corrupt" in str(e.value)


def test_messages_check_mode(work):
    r = run_cli("inspect", work / "measured.h5", "--check")
    assert r.returncode == 0 and "schema check passed" in r.stdout
    tamper(work / "measured.h5", SHAPE_FAULTS["zero_quaternions"][0])
    one_line_error(run_cli("inspect", work / "measured.h5", "--check"), "quaternions_wxyz", "unit quaternions")


# ---- 10. exit codes -----------------------------------------------------------------------
def test_exit_codes_strict_on_flagged_simulate(work):
    args = ("simulate", work / "sim.yaml", "-o", work / "o.h5", "--set", "solver.max_iter=1", "--set", "solver.restarts=0")
    r = run_cli(*args)
    assert r.returncode == 0 and "did not converge" in r.stderr
    r = run_cli(*args, "--strict")
    assert r.returncode == 3 and "strict:" in r.stderr and (work / "o.h5").exists()
    assert run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--strict").returncode == 0


def test_exit_codes_strict_on_unreachable_actuate(tmp_path):
    cfg = yaml.safe_load((CONFIGS / "actuate_circle_ci.yaml").read_text())
    cfg["catheter"] = str(CONFIGS / "catheter.yaml")
    cfg["evaluate_models"] = []
    cfg["path"]["circle"].update(radius_mm=80.0, n_points=2)
    cfg["output"] = {"figures": False, "currents_csv": False, "replay": False}
    p = tmp_path / "a.yaml"
    p.write_text(yaml.safe_dump(cfg))
    r = run_cli("actuate", p, "-o", tmp_path / "a.h5", "--strict")
    assert r.returncode == 3 and (tmp_path / "a.h5").exists(), r.stderr


# ---- 11. property-based mutation --------------------------------------------------------
SIM_BASE = {"catheter": str(CONFIGS / "catheter.yaml"), "model": {"type": "prb", "n": 3, "layout": "uniform"},
            "actuation": {"currents_a": [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]}, "solver": {"max_iter": 60, "restarts": 3},
            "output": {"n_samples": 11}}
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=4), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


def _paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


@PROFILE
@given(st.lists(st.tuples(st.sampled_from(sorted(_paths(SIM_BASE))), st.one_of(st.just("<delete>"), JUNK)), min_size=1, max_size=3))
def test_property_mutated_configs(tmp_path_factory, edits):
    """A mutated simulate config either loads (and then is valid) or fails with one InputError."""
    import copy

    from mricath_cli.config import SimulateConfig, load_config

    d = copy.deepcopy(SIM_BASE)
    for path, value in edits:
        node = d
        for k in path[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
            if not isinstance(node, dict):
                break
        else:
            if value == "<delete>":
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
    p = tmp_path_factory.mktemp("cfg") / "sim.yaml"
    p.write_text(yaml.safe_dump(d))
    try:
        cfg, _ = load_config(SimulateConfig, p, [])
    except InputError as e:
        assert "\n" not in str(e) and str(p) in str(e)
        return
    assert cfg.model.n is None or cfg.model.n >= 1


DATASETS = ["s_mm", "positions_mm", "quaternions_wxyz", "currents_a", "valid", "flag_reason", "tip/position_mm"]
MUTATIONS = st.sampled_from(["nan", "inf", "drop", "shrink", "grow", "transpose", "dtype_str", "dtype_int", "scale", "zero"])


def _mutate(f, name, how):
    a = f[name][()]
    if how == "drop":
        del f[name]
        return
    a = np.asarray(a)
    if how in ("nan", "inf") and a.dtype.kind == "f":
        a = a.copy()
        a.flat[a.size // 2] = np.nan if how == "nan" else np.inf
    elif how == "shrink" and a.ndim:
        a = a[:-1]
    elif how == "grow" and a.ndim:
        a = np.concatenate([a, a[:1]])
    elif how == "transpose" and a.ndim >= 2:
        a = np.swapaxes(a, 0, -1)
    elif how == "dtype_str":
        a = np.asarray([str(x) for x in a.ravel()], dtype=object).reshape(a.shape)
    elif how == "dtype_int" and a.dtype.kind in "fb":
        a = a.astype(np.int64)
    elif how == "scale" and a.dtype.kind == "f":
        a = a * -3.0
    elif how == "zero" and a.dtype.kind in "fb":
        a = np.zeros_like(a)
    del f[name]
    f.create_dataset(name, data=a, dtype=h5py.string_dtype() if a.dtype.kind == "O" else None)


@PROFILE
@given(st.lists(st.tuples(st.sampled_from(DATASETS), MUTATIONS), min_size=1, max_size=2))
def test_property_mutated_shape_sets(tmp_path_factory, edits):
    """A mutated shape set either reads back with every promise of the schema kept, or raises ArtifactError."""
    p = tmp_path_factory.mktemp("art") / "s.h5"
    write_shape_set(p, shape_set(), Provenance("test"))
    with h5py.File(p, "r+") as f:
        for name, how in edits:
            if name in f:
                _mutate(f, name, how)
    try:
        ss = read_shape_set(p)
        check_artifact(p)
    except ArtifactError as e:
        assert "\n" not in str(e) and "s.h5" in str(e)
        return
    T, S = ss.positions_mm.shape[:2]
    v = ss.valid_mask()
    assert ss.s_mm.shape == (S,) and ss.s_mm[0] == 0 and np.all(np.diff(ss.s_mm) > 0)
    assert ss.quaternions_wxyz.shape == (T, S, 4) and ss.currents_a.shape[0] == T and v.shape == (T,)
    assert np.isfinite(ss.positions_mm[v]).all() and np.allclose(np.linalg.norm(ss.quaternions_wxyz[v], axis=-1), 1.0)


@PROFILE
@given(st.lists(st.integers(0, 10**9), min_size=1, max_size=8))
def test_property_bit_flips(tmp_path_factory, offsets):
    """Random byte flips anywhere in an artifact: a checked read or ArtifactError, never another exception."""
    p = tmp_path_factory.mktemp("flip") / "s.h5"
    write_shape_set(p, shape_set(), Provenance("test"))
    b = bytearray(p.read_bytes())
    for o in offsets:
        b[o % len(b)] ^= 0x5A
    p.write_bytes(bytes(b))
    try:
        check_artifact(p)
        read_shape_set(p)
    except ArtifactError as e:
        assert "\n" not in str(e)
