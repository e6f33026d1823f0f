import os
import sys
from pathlib import Path

# as the ``mricath`` command does before numpy loads (mricath_cli/main.py): single-threaded BLAS, so that a
# command run in this process (run_cli) sees what it sees in its own process
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
# the thread-count determinism tests compare one numba thread with two: two at least in every process (an
# xdist worker inherits it), also on a one-core runner
if (os.cpu_count() or 1) < 2:
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


WARM_PARTS = ("prb", "rod", "dynamics", "elastica")  # tests/_warm_numba.py's parts, one process each


def pytest_configure(config):
    """With xdist, on a fresh checkout (no numba cache yet): compile the PRB, rod, dynamics and PyElastica kernels
    once, in four processes side by side (tests/_warm_numba.py), before the workers start, so that the workers load them from
    the cache instead of each compiling the same kernels; the dynamics part once the prb part has cached the kernel they
    share. ``MRICATH_TEST_WARM=0`` skips it."""
    import subprocess

    if hasattr(config, "workerinput"):  # an xdist worker: the other worker keeps the other core busy, so OpenCV's
        import cv2  # own threads only add their overhead (findChessboardCornersSB: +21 % CPU on two threads)

        cv2.setNumThreads(1)
        return
    if not getattr(config.option, "numprocesses", None):
        return
    if os.environ.get("MRICATH_TEST_WARM") == "0" or any((ROOT / "mricath_cli").rglob("*.nbi")):
        return
    import select
    import time

    import _warm_numba

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))

    def start(part):
        return subprocess.Popen([sys.executable, str(ROOT / "tests" / "_warm_numba.py"), part], env=env,
                                stdout=subprocess.PIPE if part == "prb" else subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)

    procs = {part: start(part) for part in WARM_PARTS if part != "dynamics"}
    deadline = time.monotonic() + 600  # the prb part's line, its end, or (hung) ten minutes
    while select.select([procs["prb"].stdout], [], [], max(deadline - time.monotonic(), 0))[0]:
        if procs["prb"].stdout.readline() in ("", _warm_numba.SHARED_CACHED + "\n"):
            break
    procs["dynamics"] = start("dynamics")  # the kernel it shares with prb is in the cache now (or never will be)
    for part, p in procs.items():  # a failed warm-up costs time, not results: the tests compile
        try:  # what is missing; but say so, since it costs every worker (and every subprocess) the compile
            err = p.communicate(timeout=600)[1]
        except subprocess.TimeoutExpired:
            p.kill()
            err = p.communicate()[1]
        if p.returncode != 0:
            tail = (err or "").strip().splitlines()[-1:] or ["no message"]
            print(f"tests/_warm_numba.py {part} failed (the workers compile its kernels): {tail[0]}", file=sys.stderr)


@pytest.fixture(scope="session")
def catheter():
    from mricath_cli.config import load_config, CatheterConfig

    cfg, _ = load_config(CatheterConfig, CONFIGS / "catheter.yaml")
    return cfg.to_physics()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def run_cli(*args, cwd=None, env=None, process=False):
    """Run ``mricath`` with ``args``; returns a CompletedProcess (text): returncode, stdout, stderr.

    In this process by default (``mricath_cli.main.main``, as the console script calls it): stdout and stderr
    captured, ``cwd`` and ``env`` applied for the call, the environment, working directory and warning filters
    restored afterwards; an uncaught exception gives exit 1 with its traceback on stderr, as Python's own exit
    would. ``process=True`` (or ``MRICATH_TEST_SUBPROCESS=1`` for every call) runs ``python -m mricath_cli`` in a
    subprocess instead: for what only a process shows (signals, the umask, the interpreter's own start)."""
    import subprocess

    if process or os.environ.get("MRICATH_TEST_SUBPROCESS") == "1":
        e = dict(os.environ)
        e.update(env or {})
        return subprocess.run([sys.executable, "-m", "mricath_cli", *map(str, args)], capture_output=True, text=True,
                              cwd=cwd, env=e, timeout=600)
    return _run_cli_here([str(a) for a in args], cwd, env or {})


def _run_cli_here(argv, cwd, env):
    import io
    import signal
    import traceback
    import warnings
    import subprocess

    from mricath_cli.main import main

    out, err = (io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="replace", write_through=True) for _ in "oe")
    saved_env, saved_cwd, saved_streams = dict(os.environ), os.getcwd(), (sys.stdout, sys.stderr)
    saved_term = signal.getsignal(signal.SIGTERM)  # the command installs its own handler (main.py: _terminate)
    code = 0
    try:
        os.environ.update(env)
        if cwd is not None:
            os.chdir(cwd)
        sys.stdout, sys.stderr = out, err
        with warnings.catch_warnings():  # warnings print on stderr once per call, as in a fresh process
            warnings.resetwarnings()
            warnings.simplefilter("default")
            warnings.showwarning = getattr(warnings, "_showwarning_orig", warnings.showwarning)
            try:
                main(argv)
            except SystemExit as e:
                if e.code is None or isinstance(e.code, int):
                    code = e.code or 0
                else:
                    print(e.code, file=err)
                    code = 1
            except Exception:
                traceback.print_exc(file=err)
                code = 1
    finally:
        sys.stdout, sys.stderr = saved_streams
        if saved_term is not None:
            signal.signal(signal.SIGTERM, saved_term)
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
    text = [s.buffer.getvalue().decode("utf-8", errors="replace") for s in (out, err)]
    return subprocess.CompletedProcess(["mricath", *argv], code, text[0], text[1])


def make_here(target, *variables, cwd=ROOT):
    """Run ``make target variables...`` with its ``mricath`` commands in this process: Make's own dry run (``make
    -n``: every recipe line of the target's graph, in an order Make may run them, with Make's expansions) gives the
    lines; each ``$(BIN)/mricath ARGS`` line runs through :func:`run_cli` (``mricath_cli.main.main``, as the console
    script calls it), every other line through the shell, as Make would, in ``cwd``. Stops at the first failing
    line. Returns a CompletedProcess: the return code of the first failing line (else 0), the commands' stdout and
    stderr joined. For a pipeline test that checks the stages' outputs and Make's graph (not Make's process
    handling): the commands are Make's, the CPU is one process's instead of one interpreter start and kernel load
    per stage (``BIN`` must be passed among ``variables``)."""
    import shlex
    import subprocess

    args = [str(v) for v in variables]
    bin_dir = next((a.split("=", 1)[1] for a in args if a.startswith("BIN=")), None)
    assert bin_dir, "make_here needs BIN=..."
    # the virtual environment's stamp (Makefile: STAMP) is taken as made: in a checkout without one, the setup recipe
    # (venv, pip install -e) would otherwise run here and re-point the running interpreter's editable install
    dry = subprocess.run(["make", "--no-print-directory", "-n", "--old-file=.venv/.installed", target, *args], cwd=cwd,
                         capture_output=True, text=True, timeout=120)
    if dry.returncode != 0:
        return dry
    out, err = [], []
    for line in dry.stdout.replace("\\\n", " ").splitlines():
        words = shlex.split(line) if line.strip() else []
        if not words:
            continue
        if words[0] == os.path.join(bin_dir, "mricath"):
            r = run_cli(*words[1:], cwd=cwd)
        else:
            r = subprocess.run(line, shell=True, cwd=cwd, capture_output=True, text=True, timeout=600)
        out.append(r.stdout)
        err.append(r.stderr)
        if r.returncode != 0:
            err.append(f"make_here: exit {r.returncode} from: {line}\n")
            return subprocess.CompletedProcess(["make", target, *args], r.returncode, "".join(out), "".join(err))
    return subprocess.CompletedProcess(["make", target, *args], 0, "".join(out), "".join(err))


def simulated_measurement(d, *, n=12, layout="centered", n_samples=21, out="meas.h5", extra=()):
    """A measured shape set for stage tests: the demo currents through an nR PRB, simulated into ``d / out``
    (``catheter.yaml``, ``currents_demo.csv`` and ``extra`` config files copied into ``d``)."""
    import shutil

    for f in ("catheter.yaml", "currents_demo.csv", *extra):
        shutil.copy(CONFIGS / f, Path(d) / f)
    lay = f", layout: {layout}" if layout else ""
    (Path(d) / "sim.yaml").write_text(f"catheter: catheter.yaml\nmodel: {{type: prb, n: {n}{lay}}}\n"
                                      f"actuation: {{currents_csv: currents_demo.csv}}\noutput: {{n_samples: {n_samples}}}\n")
    r = run_cli("simulate", Path(d) / "sim.yaml", "-o", Path(d) / out)
    assert r.returncode == 0, r.stderr
    return Path(d) / out


def svg_text(path) -> str:
    """All the text of an SVG figure (mricath's style keeps text as text: svg.fonttype none)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return " ".join(" ".join(t.itertext()) for t in root.iter("{http://www.w3.org/2000/svg}text"))


def assert_figures(out_dir, expected: dict) -> None:
    """Every figure ``name`` is written as PNG and SVG, and the SVG shows every expected label."""
    from pathlib import Path

    for name, labels in expected.items():
        png, svg = Path(out_dir) / f"{name}.png", Path(out_dir) / f"{name}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000, name
        text = svg_text(svg)
        missing = [lab for lab in labels if lab not in text]
        assert not missing, f"{name}.svg lacks {missing}; has: {text[:400]}"
