"""Issue 22: generative fault tests of the sweep (the model: the property suite of test_input_trust.py).

Mutated sweep configs, scheduler addresses, point folders and result files: each gives a correct
result (the outputs of an untouched sweep, re-read from checked artifacts) or one InputError line.
"""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_sweep
from mricath_cli.errors import InputError, MricathError

PROFILE = settings(max_examples=25, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
FEW = settings(max_examples=12, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))

BASE = {"stage": "simulate", "base": str(CONFIGS / "simulate_demo.yaml"),
        "parameters": [{"path": "model.n", "values": [3, 4]}, {"path": "solver.seed", "linspace": [0, 2, 3]}],
        "design": {"kind": "grid"}, "fixed": ["output.n_samples=11", "actuation.currents_csv=currents_demo.csv"],
        "collect": [{"name": "tip_x_mm", "dataset": "tip/position_mm", "index": [5, 0]}]}
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3),
                 st.sampled_from(["grid", "random", "sobol", "lhs", "table", "tip/position_mm", "model.n=3", "../x.csv",
                                  [{"path": "model.n", "normal": [3, 1]}], {"kind": "random", "samples": 3}]))
PATHS = [("stage",), ("base",), ("parameters",), ("parameters", 0, "values"), ("parameters", 1, "linspace"),
         ("parameters", 0, "path"), ("design",), ("design", "kind"), ("design", "samples"), ("design", "seed"),
         ("design", "table"), ("fixed",), ("fixed", 1), ("collect",), ("collect", 0, "index"), ("collect", 0, "dataset"),
         ("collect", 0, "reduce"), ("max_points",), ("extra",)]


def _edit(d, path, value):
    node = d
    for k in path[:-1]:
        try:
            node = node[k]
        except (KeyError, IndexError, TypeError):
            return
    try:
        if value == "<delete>":
            del node[path[-1]]
        else:
            node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        pass


@PROFILE
@given(st.lists(st.tuples(st.sampled_from(PATHS), st.one_of(st.just("<delete>"), JUNK)), min_size=1, max_size=3))
def test_property_mutated_sweep_configs(tmp_path_factory, edits):
    """A mutated sweep config loads and builds a design whose every point's overrides are well formed,
    with relative paths made absolute against the sweep file, or fails with one InputError line."""
    from mricath_cli.config import SweepConfig, load_config
    from mricath_cli.sweep import build_design, check_collect, point_specs

    d = copy.deepcopy(BASE)
    for path, value in edits:
        _edit(d, path, value)
    folder = tmp_path_factory.mktemp("sw")
    p = folder / "sweep.yaml"
    p.write_text(yaml.safe_dump(d))
    try:
        cfg, _ = load_config(SweepConfig, p, [])
        check_collect(cfg, str(p))
        design = build_design(cfg, str(p))
        specs = point_specs(cfg, design, "text", folder / "out", folder)
    except InputError as e:
        assert "\n" not in str(e)
        return
    assert len(specs) == design.n_points <= cfg.max_points and len({s.id for s in specs}) == len(specs)
    for s in specs:
        for o in s.overrides:
            assert "=" in o
            if o.startswith("actuation.currents_csv="):
                assert json.loads(o.split("=", 1)[1]) == str(folder / "currents_demo.csv")


ADDRESS = st.one_of(st.text(max_size=30), st.builds(lambda s, h, p: f"{s}://{h}{p}",
                                                    st.sampled_from(["tcp", "tls", "inproc", "ucx", "", "TCP", "http"]),
                                                    st.sampled_from(["h", "127.0.0.1", "[::1]", "[::1", "", "a b", "h/x"]),
                                                    st.sampled_from(["", ":8786", ":0", ":99999", ":x", ":-1", "/p", "?q"])))


@PROFILE
@given(ADDRESS)
def test_property_scheduler_addresses(address):
    """Any --scheduler value: accepted only as tcp:// (or tls:// with credentials) with a host and a port
    in 1-65535, else one InputError line."""
    from urllib.parse import urlsplit

    from mricath_cli.sweep import parse_scheduler

    try:
        addr, sec = parse_scheduler(address)
    except InputError as e:
        assert "\n" not in str(e) and str(e).startswith("--scheduler")
        return
    if addr == "serial":
        return
    u = urlsplit(addr)
    assert u.scheme == "tcp" and u.hostname and (u.port is None or 1 <= u.port <= 65535) and sec is None


# ---- point folders and result files ------------------------------------------------------------
@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    for f in ("simulate_demo.yaml", "catheter.yaml", "currents_demo.csv"):
        shutil.copy(CONFIGS / f, root / f)
    d = copy.deepcopy(BASE)
    d.update(base="simulate_demo.yaml", parameters=[{"path": "model.n", "values": [3, 4]}])
    (root / "sweep.yaml").write_text(yaml.safe_dump(d))
    r = run_cli("sweep", root / "sweep.yaml", "-o", root / "out", "--scheduler", "serial")
    assert r.returncode == 0, r.stderr
    return root


@pytest.fixture(scope="module")
def settled(pristine, tmp_path_factory):
    """The pristine study copied to one folder and rerun there once untouched (the copy reads its own files: its
    points become this study's), and a snapshot of that folder: each example restores the folder from it."""
    from mricath_cli.config import SweepConfig, load_config
    from mricath_cli.sweep import run_sweep

    root = tmp_path_factory.mktemp("t")
    for f in ("simulate_demo.yaml", "catheter.yaml", "currents_demo.csv", "sweep.yaml"):
        shutil.copy(pristine / f, root / f)
    shutil.copytree(pristine / "out", root / "out")
    cfg, _ = load_config(SweepConfig, root / "sweep.yaml", [])
    run_sweep(cfg, str(root / "sweep.yaml"), root / "out", "serial", None)
    snapshot = tmp_path_factory.mktemp("snapshot") / "t"
    shutil.copytree(root, snapshot, symlinks=True)
    return root, snapshot


RESULT_FIELDS = ["index", "id", "status", "exit_code", "reason", "outputs", "artifact", "elapsed_s", "resumed", "artifact_sha256"]
TAMPER = st.one_of(
    st.tuples(st.just("result_field"), st.sampled_from(RESULT_FIELDS), st.one_of(st.just("<delete>"), JUNK)),
    st.tuples(st.just("result_bytes"), st.binary(max_size=40), st.none()),
    st.tuples(st.just("dataset"), st.sampled_from(["tip/position_mm", "s_mm", "positions_mm", "valid", "currents_a"]),
              st.sampled_from(["nan", "drop", "shrink", "scale", "dtype_str"])),
    st.tuples(st.just("reseal"), st.none(), st.none()),  # result.json's hash made to match a tampered artifact
    st.tuples(st.just("folder"), st.sampled_from(["symlink", "file", "delete", "artifact_symlink", "artifact_dir"]), st.none()),
    st.tuples(st.just("input"), st.sampled_from(["catheter.yaml", "currents_demo.csv"]), st.none()),
)


def _tamper(root: Path, out: Path, pid: str, kind, a, b) -> None:
    from mricath_cli.artifacts import sha256_file

    folder = out / "points" / pid
    res, art = folder / "result.json", folder / "simulate.h5"
    if kind == "result_field":
        d = json.loads(res.read_text())
        d.pop(a, None) if b == "<delete>" else d.__setitem__(a, b)
        res.write_text(json.dumps(d))
    elif kind == "result_bytes":
        res.write_bytes(a)
    elif kind == "dataset":
        with h5py.File(art, "r+") as f:
            x = np.asarray(f[a][()])
            del f[a]
            if b != "drop":
                x = {"nan": lambda v: np.where(np.arange(v.size).reshape(v.shape) == 0, np.nan, v) if v.dtype.kind == "f" else v,
                     "shrink": lambda v: v[:-1] if v.ndim else v, "scale": lambda v: v * -3.0 if v.dtype.kind == "f" else v,
                     "dtype_str": lambda v: np.asarray([str(t) for t in v.ravel()], dtype=object).reshape(v.shape)}[b](x)
                f.create_dataset(a, data=x, dtype=h5py.string_dtype() if x.dtype.kind == "O" else None)
    elif kind == "reseal":
        with h5py.File(art, "r+") as f:
            f["tip/position_mm"][5, 0] = 123.0
        d = json.loads(res.read_text())
        d["artifact_sha256"] = sha256_file(art)
        res.write_text(json.dumps(d))
    elif kind == "folder":
        if a == "symlink":
            shutil.move(str(folder), str(root / f"moved-{pid}"))
            folder.symlink_to(root / f"moved-{pid}", target_is_directory=True)
        elif a == "file":
            shutil.rmtree(folder)
            folder.write_text("x")
        elif a == "delete":
            shutil.rmtree(folder)
        elif a == "artifact_symlink":
            art.unlink()
            art.symlink_to(out / "sweep.h5")
        else:
            art.unlink()
            art.mkdir()
    elif kind == "input":
        f = root / a
        f.write_text(f.read_text() + "\n# edited\n")


@FEW
@given(st.lists(TAMPER, min_size=1, max_size=2), st.integers(0, 1))
def test_property_tampered_point_folders(pristine, settled, tampers, which):
    """After any tampering, rerunning the sweep gives exactly the untouched sweep's outputs (the tampered
    points rerun), or stops with one InputError line (a point folder that is not a real folder)."""
    from mricath_cli.config import SweepConfig, load_config
    from mricath_cli.sweep import run_sweep

    root, snapshot = settled
    shutil.rmtree(root)  # the settled copy, restored byte for byte at its own path (its points are its own)
    shutil.copytree(snapshot, root, symlinks=True)
    truth = read_sweep(pristine / "out" / "sweep.h5")["outputs/values"]
    ids = list(read_sweep(root / "out" / "sweep.h5")["points/id"])
    cfg, _ = load_config(SweepConfig, root / "sweep.yaml", [])
    for kind, a, b in tampers:
        if (root / "out" / "points" / ids[which]).is_dir() or kind != "folder":
            try:
                _tamper(root, root / "out", ids[which], kind, a, b)
            except (OSError, KeyError):
                pass
    try:
        res, _ = run_sweep(cfg, str(root / "sweep.yaml"), root / "out", "serial", None)
    except MricathError as e:
        assert "\n" not in str(e) and "real folder" in str(e)
        return
    edited = any(k == "input" for k, _, _ in tampers)
    assert [r.status for r in res.results] == ["ok", "ok"]
    if not edited:  # the catheter or currents edit is a comment: the same numbers, from a rerun
        np.testing.assert_array_equal(res.outputs, truth)
    assert np.isfinite(res.outputs).all()
    for r in res.results:
        assert Path(r.artifact).parent == root / "out" / "points" / r.id and not Path(r.artifact).is_symlink()
