"""Issue 22: a sweep whose paths, exit codes, resume and sensitivity say what is true.

Each test is one promise of docs/sweep.md; the fault tests at the end mutate configs, point
folders and result files generatively (hypothesis) and ask for a correct result or exit 2.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_sweep

CURRENTS = (CONFIGS / "currents_demo.csv").read_text()


def _sweep(folder: Path, name: str = "sweep.yaml", **kw) -> Path:
    d = {"stage": "simulate", "base": str(CONFIGS / "simulate_demo.yaml"),
         "parameters": [{"path": "model.n", "values": [3, 4]}],
         "design": {"kind": "grid"},
         "fixed": ["output.n_samples=11"],
         "collect": [{"name": "tip_x_mm", "dataset": "tip/position_mm", "index": [5, 0]}]}
    d.update(kw)
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(yaml.safe_dump(d))
    return p


def _zero_csv(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = CURRENTS.splitlines()
    path.write_text("\n".join([lines[0]] + [f"{i},0,0,0" for i in range(len(lines) - 1)]) + "\n")


def _outputs(out: Path):
    s = read_sweep(out / "sweep.h5")
    return s["outputs/values"], list(s["points/status"])


# ---- item 3: paths resolve against the sweep file ------------------------------------------
def test_sweep_fixed_and_parameter_paths_resolve_against_the_sweep_file(tmp_path):
    """From another working directory, with a decoy all-zero CSV of the same relative name there,
    every point reads the sweep folder's CSV (non-zero tips, the same as run from the sweep folder)."""
    study, cwd = tmp_path / "study", tmp_path / "elsewhere"
    (study / "data").mkdir(parents=True)
    (study / "data" / "c.csv").write_text(CURRENTS)
    _zero_csv(cwd / "data" / "c.csv")  # the decoy
    _zero_csv(cwd / "data" / "z.csv")
    (study / "data" / "z.csv").write_text(CURRENTS)
    p = _sweep(study, fixed=["actuation.currents_csv=data/c.csv", "output.n_samples=11"],
               parameters=[{"path": "model.n", "values": [3, 4]},
                           {"path": "actuation.currents_csv", "values": ["data/c.csv", "data/z.csv"]}])
    r = run_cli("sweep", p, "-o", cwd / "out", "--scheduler", "serial", "--json", cwd=cwd)
    assert r.returncode == 0, r.stderr
    y, st = _outputs(cwd / "out")
    assert st == ["ok"] * 4 and np.all(np.abs(y) > 1.0), y  # zero currents would give a zero tip x
    r2 = run_cli("sweep", p, "-o", study / "out", "--scheduler", "serial", cwd=study)
    assert r2.returncode == 0, r2.stderr
    assert np.array_equal(_outputs(study / "out")[0], y)


# ---- exit codes ------------------------------------------------------------------------------
@pytest.mark.parametrize("values,strict,code,n_failed", [([3, 4], False, 0, 0), ([3, -1, 4], False, 4, 1),
                                                         ([3, -1, 4], True, 3, 1), ([-1, -2], False, 5, 2),
                                                         ([-1, -2], True, 5, 2)])
def test_sweep_exit_code_tells_the_truth(tmp_path, values, strict, code, n_failed):
    p = _sweep(tmp_path, parameters=[{"path": "model.n", "values": values}])
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--json", *(["--strict"] if strict else []))
    assert r.returncode == code, r.stderr
    j = json.loads(r.stdout)
    assert j["summary"]["n_failed"] == n_failed and j["summary"]["exit_code"] == code
    last = r.stderr.strip().splitlines()[-1]
    assert f"{n_failed} of {len(values)} point(s) failed" in last and f"exit code {code}" in last
    if code == 4:  # the text summary too (the failed points resume as failed runs again: same code)
        r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial")
        assert r.returncode == code and f"{n_failed} of {len(values)} point(s) failed" in r.stdout.strip().splitlines()[-1]


def test_sweep_exit_code_function_covers_every_case():
    from mricath_cli.cli.sweep import sweep_exit_code

    for n in range(1, 6):
        for f in range(n + 1):
            for g in range(n - f + 1):
                for strict in (False, True):
                    c = sweep_exit_code(n, f, g, strict)
                    want = 5 if f == n else 3 if strict and (f or g) else 4 if f else 0
                    assert c == want


# ---- item 6: small-sample sensitivity ---------------------------------------------------------
def test_linear_indices_recover_a_linear_model_and_binned_se_is_stated():
    """y = 3 x1 + x2 + 0 x3 with unit normals: SRC² = 0.9, 0.1, 0 and the effect per σ 3, 1, 0, even from
    12 points (where the binned S can read 0), while the stated standard error exceeds 0.04 below N = 100."""
    from mricath_cli.sweep import MIN_SENSITIVITY_N, first_order_indices, linear_indices, sensitivity_se

    rng = np.random.default_rng(3)
    for n in (12, 40, 400):
        x = rng.standard_normal((n, 3))
        y = 3 * x[:, 0] + x[:, 1] + 1e-3 * rng.standard_normal(n)
        src2, eff = linear_indices(x, y)
        sx = x.std(axis=0)
        assert np.allclose(eff, [3 * sx[0], sx[1], 0], atol=1e-2)
        assert src2[2] < 1e-4
        if n == 400:
            assert np.allclose(src2, [0.9, 0.1, 0.0], atol=0.05)
    assert sensitivity_se(12) > 0.15 and sensitivity_se(MIN_SENSITIVITY_N - 1) > 0.04 and sensitivity_se(400) < 0.03
    # the null distribution of the binned index matches the stated standard error (within 30 %)
    s = [first_order_indices(rng.standard_normal(50), rng.standard_normal(50)) for _ in range(400)]
    assert 0 < np.std(s) < 1.3 * sensitivity_se(50)


def test_sweep_warns_on_small_sample_sensitivity(tmp_path):
    p = _sweep(tmp_path, parameters=[{"path": "catheter.tube.youngs_modulus_mpa", "normal": [5.05, 0.5]}],
               design={"kind": "random", "samples": 12, "seed": 0})
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--json")
    assert r.returncode == 0, r.stderr
    assert "sensitivity indices from 12 point(s) (< 100)" in r.stderr
    j = json.loads(r.stdout)["summary"]
    assert j["sensitivity_linear"][0][0] > 0.9 and abs(j["effect_per_sd"][0][0]) > 0  # a stiffer tube: a smaller tip x
    assert "S_lin" in r.stderr
    s = read_sweep(tmp_path / "o" / "sweep.h5")
    assert s["sensitivity/first_order"].shape == (1, 1)


# ---- a secure sweep -----------------------------------------------------------------------------
def _listeners(proc) -> list[str]:
    out = []
    for p in [proc] + proc.children(recursive=True):
        try:
            out += [c.laddr.ip for c in p.net_connections(kind="inet") if c.status == "LISTEN"]
        except Exception:  # noqa: BLE001 - a child that just exited
            pass
    return out


def test_local_cluster_is_loopback_only_and_refuses_clients_without_its_credentials():
    """The local cluster listens on 127.0.0.1 only (no 0.0.0.0 HTTP endpoint), requires TLS, and a client
    without its credentials (plain TCP, or TLS with another self-signed certificate) cannot connect."""
    import operator

    import psutil
    from distributed import Client

    from mricath_cli.sweep import dask_client, has_bokeh, temporary_security

    with dask_client(None, 1) as (client, where):
        addr = client.scheduler.address
        assert addr.startswith("tls://127.0.0.1:") and "TLS on 127.0.0.1" in where
        assert ("dashboard" in where) == has_bokeh()
        ips = _listeners(psutil.Process())
        assert ips and set(ips) == {"127.0.0.1"}, ips
        assert client.submit(operator.add, 1, 2).result() == 3
        for kw in ({"address": addr.replace("tls://", "tcp://")}, {"address": addr, "security": temporary_security()}):
            with pytest.raises(Exception):  # noqa: B017 - refused, whatever the comm layer calls it
                c = Client(timeout="3s", **kw)
                c.close()


@pytest.mark.parametrize("addr", ["inproc://x", "foo://bar", "tcp://[::1", "tcp://h:notaport", "tls://",
                                  "tls://127.0.0.1:8786", "", "tcp://h:8786/path", "tcp://:8786", "tcp://h:0"])
def test_bad_scheduler_address_is_one_line(tmp_path, addr):
    r = run_cli("sweep", _sweep(tmp_path), "-o", tmp_path / "o", "--scheduler", addr, "--connect-timeout", "2",
                env={"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": "", "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": ""})
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error: --scheduler"), r.stderr
    assert not (tmp_path / "o").exists()


def test_tls_flags_are_checked(tmp_path):
    r = run_cli("sweep", _sweep(tmp_path), "-o", tmp_path / "o", "--scheduler", "tls://127.0.0.1:9", "--tls-ca",
                tmp_path / "missing.pem", "--tls-cert", tmp_path / "missing.pem")
    assert r.returncode == 2 and "--tls-ca" in r.stderr and "file not found" in r.stderr
    r = run_cli("sweep", _sweep(tmp_path), "-o", tmp_path / "o", "--scheduler", "serial", "--tls-ca", tmp_path / "x.pem")
    assert r.returncode == 2 and "tls://" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_tls_scheduler_with_the_documented_flags(tmp_path):
    """A remote cluster started with TLS (the docs' recipe): the sweep connects with --tls-ca/--tls-cert/--tls-key;
    without them the address is refused in one line."""
    import subprocess
    import sys
    import time

    from mricath_cli.sweep import temporary_security

    sec = temporary_security()
    pem = tmp_path / "tls"
    pem.mkdir(mode=0o700)
    (pem / "ca.pem").write_text(sec.tls_ca_file)
    (pem / "cert.pem").write_text(sec.tls_client_cert)
    (pem / "key.pem").write_text(sec.tls_client_key)
    tls = ["--tls-ca-file", pem / "ca.pem", "--tls-cert", pem / "cert.pem", "--tls-key", pem / "key.pem"]
    sf = tmp_path / "scheduler.json"
    bin_ = Path(sys.executable).parent
    sched = subprocess.Popen([str(bin_ / "dask"), "scheduler", "--scheduler-file", str(sf), "--port", "0",
                              "--no-dashboard", "--host", "127.0.0.1", "--protocol", "tls", *map(str, tls)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not sf.exists():
            time.sleep(0.1)
        time.sleep(0.2)
        addr = json.loads(sf.read_text())["address"]
        assert addr.startswith("tls://127.0.0.1:")
        worker = subprocess.Popen([str(bin_ / "dask"), "worker", addr, "--no-nanny", "--nthreads", "1",
                                   "--no-dashboard", "--host", "127.0.0.1", *map(str, tls)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        p = _sweep(tmp_path)
        r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", addr, "--tls-ca", pem / "ca.pem",
                    "--tls-cert", pem / "cert.pem", "--tls-key", pem / "key.pem")
        assert r.returncode == 0, r.stderr
        assert _outputs(tmp_path / "o")[1] == ["ok", "ok"]
        r = run_cli("sweep", p, "-o", tmp_path / "o2", "--scheduler", addr,
                    env={"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": "", "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": ""})
        assert r.returncode == 2 and "needs --tls-ca" in r.stderr
    finally:
        for proc in (worker, sched):
            if proc is not None:
                proc.terminate()
                proc.wait(30)


# ---- resume that trusts nothing it did not check ---------------------------------------------------
def _study(folder: Path, **kw) -> Path:
    """A sweep over the tube's E of a private copy of the demo base config, catheter and currents."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in ("simulate_demo.yaml", "catheter.yaml", "currents_demo.csv"):
        shutil.copy(CONFIGS / f, folder / f)
    kw.setdefault("parameters", [{"path": "catheter.tube.youngs_modulus_mpa", "values": [5.05, 10.1]}])
    return _sweep(folder, base="simulate_demo.yaml", **kw)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    root = tmp_path_factory.mktemp("resume")
    p = _study(root / "study")
    r = run_cli("sweep", p, "-o", root / "out", "--scheduler", "serial")
    assert r.returncode == 0, r.stderr
    return root


def _copy(pristine, tmp_path):
    """A copy of the pristine sweep's output folder (the study's files stay where they are, unchanged)."""
    shutil.copytree(pristine / "out", tmp_path / "out")
    ids = list(read_sweep(tmp_path / "out" / "sweep.h5")["points/id"])
    return pristine / "study" / "sweep.yaml", tmp_path / "out", ids


def _rerun(p, out, *extra):
    r = run_cli("sweep", p, "-o", out, "--scheduler", "serial", "--json", *extra)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)["summary"], read_sweep(out / "sweep.h5")["outputs/values"]


def _edit_result(out, pid, **changes):
    f = out / "points" / pid / "result.json"
    d = json.loads(f.read_text())
    d.update(changes)
    f.write_text(json.dumps(d))


def test_resume_reruns_after_a_non_swept_catheter_edit(tmp_path):
    p, out = _study(tmp_path / "study"), tmp_path / "out"
    _, y0 = _rerun(p, out)
    cat = tmp_path / "study" / "catheter.yaml"
    cat.write_text(cat.read_text().replace("outer_diameter_mm: 3.18 ", "outer_diameter_mm: 3.0 "))
    assert "outer_diameter_mm: 3.0 " in cat.read_text()
    s, y = _rerun(p, out)
    assert s["counts"]["resumed"] == 0 and not np.array_equal(y, y0)
    s, y2 = _rerun(p, out)
    assert s["counts"]["resumed"] == 2 and np.array_equal(y, y2)


def test_resume_recollects_a_changed_collect_spec(tmp_path):
    p, out = _study(tmp_path / "study"), tmp_path / "out"
    _rerun(p, out)
    d = yaml.safe_load(p.read_text())
    d["collect"] = [{"name": "tip_x_mm", "dataset": "tip/position_mm", "index": [5, 1]}]
    p.write_text(yaml.safe_dump(d))
    s, y = _rerun(p, out)
    s2, fresh = _rerun(p, tmp_path / "fresh")
    assert s["counts"]["resumed"] == 2 and s2["counts"]["resumed"] == 0 and np.array_equal(y, fresh)


def _artifact_sha(path):
    from mricath_cli.artifacts import sha256_file

    return sha256_file(path)


@pytest.mark.parametrize("tamper", ["other_kind", "nan", "outputs", "artifact_outside", "result_garbage", "symlink_artifact"])
def test_resume_publishes_only_what_it_checked(pristine, tmp_path, tamper):
    """A tampered point (its artifact replaced consistently with result.json, or result.json edited)
    is never published as is: the point reruns (or its outputs are re-read from its own artifact)."""
    import h5py

    p, out, ids = _copy(pristine, tmp_path)
    truth = read_sweep(out / "sweep.h5")["outputs/values"].copy()
    pid, art = ids[0], out / "points" / ids[0] / "simulate.h5"
    if tamper == "other_kind":
        shutil.copy(out / "sweep.h5", art)
        _edit_result(out, pid, artifact_sha256=_artifact_sha(art))
    elif tamper == "nan":
        with h5py.File(art, "r+") as f:
            f["tip/position_mm"][5, 0] = np.nan
        _edit_result(out, pid, artifact_sha256=_artifact_sha(art))
    elif tamper == "outputs":
        _edit_result(out, pid, outputs={"tip_x_mm": 999.0})
    elif tamper == "artifact_outside":
        _edit_result(out, pid, artifact=str(out / "points" / ids[1] / "simulate.h5"))
    elif tamper == "result_garbage":
        (out / "points" / pid / "result.json").write_text('{"id": "%s", "status": "ok"}' % pid)
    elif tamper == "symlink_artifact":
        art.unlink()
        art.symlink_to(out / "points" / ids[1] / "simulate.h5")
    s, y = _rerun(p, out)
    assert np.array_equal(y, truth), (tamper, y, truth)
    with h5py.File(art) as f:
        assert f.attrs["kind"] == "shape_set" and np.isfinite(f["tip/position_mm"][()]).all()
    assert not art.is_symlink()


def test_symlinked_point_folder_is_refused(pristine, tmp_path):
    p, out, ids = _copy(pristine, tmp_path)
    elsewhere = tmp_path / "elsewhere"
    shutil.move(str(out / "points" / ids[0]), str(elsewhere))
    (out / "points" / ids[0]).symlink_to(elsewhere, target_is_directory=True)
    before = sorted(x.name for x in elsewhere.iterdir())
    r = run_cli("sweep", p, "-o", out, "--scheduler", "serial")
    assert r.returncode == 2 and "must be a real folder" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(x.name for x in elsewhere.iterdir()) == before


def test_killed_runs_temporaries_do_not_survive_resume(pristine, tmp_path):
    p, out, ids = _copy(pristine, tmp_path)
    left = [out / "points" / ids[0] / ".simulate.h5.k1ll3d.h5", out / "points" / ids[1] / ".result.json.x.json",
            out / ".sweep.csv.abc.csv", out / ".sweep.h5.abc.h5"]
    for f in left:
        f.write_bytes(b"")
    shutil.rmtree(out / "points" / ids[1])  # one point to run again, one to resume
    s, _ = _rerun(p, out)
    assert s["counts"]["resumed"] == 1
    assert not [f for f in out.rglob(".*")], list(out.rglob(".*"))


def test_table_design_extra_column_is_an_error(tmp_path):
    t = tmp_path / "t.csv"
    t.write_text("model.n,solver.seed\n3,0\n4,1\n")
    p = _sweep(tmp_path, parameters=[{"path": "model.n", "values": [0]}], design={"kind": "table", "table": "t.csv"})
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial")
    assert r.returncode == 2 and "solver.seed" in r.stderr and "unexpected column" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_resume_reruns_when_the_study_is_copied_elsewhere(pristine, tmp_path):
    """The same base text at another path reads other files: its points run again, in the new place."""
    shutil.copytree(pristine / "study", tmp_path / "study")
    shutil.copytree(pristine / "out", tmp_path / "out")
    s, _ = _rerun(tmp_path / "study" / "sweep.yaml", tmp_path / "out")
    assert s["counts"]["resumed"] == 0


# ---- issue 23: a point runs through the registry; its flagged results make it "flagged" ----------------
@pytest.mark.parametrize("max_iter,strict", [(1, False), (1, True), (50, True)])
def test_sweep_point_with_flagged_results_is_flagged_not_ok(tmp_path, max_iter, strict):
    """A point whose stage flags results (non-converged cases: one Newton iteration allowed) is "flagged" with
    the stage's own warning as its reason, and `--strict` exits 3; with enough iterations every point is ok."""
    p = _sweep(tmp_path, parameters=[{"path": "model.n", "values": [3, 4]}],
               fixed=["output.n_samples=11", f"solver.max_iter={max_iter}", "solver.restarts=0",
                      "solver.warm_start=false"])
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--json", *(["--strict"] if strict else []))
    flagged = max_iter == 1
    assert r.returncode == (3 if flagged and strict else 0), r.stderr
    s = read_sweep(tmp_path / "o" / "sweep.h5")
    assert list(s["points/status"]) == (["flagged"] * 2 if flagged else ["ok"] * 2)
    reasons = [str(x) for x in s["points/reason"]]
    assert all(("did not converge" in x) == flagged for x in reasons), reasons
