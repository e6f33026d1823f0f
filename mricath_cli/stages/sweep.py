"""``mricath sweep``: one stage run over a design of parameter values, on Dask (issue 14).

A sweep is a base stage config, a list of dotted parameter paths (applied through the
``--set`` mechanism, so they reach into referenced files too) and a design that turns
them into points: a grid, random draws, a Sobol' or Latin-hypercube design
(``scipy.stats.qmc``) mapped through each parameter's distribution, or a CSV table.

Each point runs the stage in its own folder ``points/<id>/`` (``id`` hashes the stage,
the base config's text and the point's overrides), with its own reference cache. A point
whose folder holds a complete result — ``result.json`` written after its artifact, and
the artifact's recorded inputs unchanged — is skipped, so a killed sweep resumes where it
stopped. A failing point is recorded with its one-line reason and the sweep goes on.

Execution goes through :func:`run_points`: serially in this process, on a local Dask
cluster (one single-threaded worker process per core, started and stopped here), or on
an existing cluster by its scheduler address — the same ``Client`` API for both.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..config import SweepConfig, SweepParameterConfig
from ..errors import InputError


# ---------------------------------------------------------------------------------------
# the design
# ---------------------------------------------------------------------------------------
@dataclass
class Design:
    """The points of a sweep: for each point, the text set on each parameter (and its number)."""

    names: list[str]  # (P,) parameter paths
    text: list[list[str]]  # (N, P) values as --set reads them
    values: np.ndarray  # (N, P) the same as numbers (NaN where not numeric)
    kind: str

    @property
    def n_points(self) -> int:
        return len(self.text)


def _scalar_text(v) -> str:
    """A value as YAML 1.2 reads it back exactly (floats by their shortest round-trip repr)."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _levels(p: SweepParameterConfig) -> list:
    if p.values is not None:
        return list(p.values)
    lo, hi, k = p.linspace
    return [lo + (hi - lo) * i / (k - 1) for i in range(k)] if k > 1 else [lo]


def _ppf(p: SweepParameterConfig, u: np.ndarray) -> np.ndarray:
    """Map unit samples ``u`` through the parameter's distribution (inverse CDF)."""
    from scipy.stats import norm

    u = np.clip(u, 1e-12, 1 - 1e-12)
    if p.normal is not None:
        x = norm.ppf(u, loc=p.normal[0], scale=p.normal[1])
    elif p.uniform is not None:
        x = p.uniform[0] + u * (p.uniform[1] - p.uniform[0])
    else:
        x = p.lognormal[0] * np.exp(p.lognormal[1] * norm.ppf(u))
    return np.rint(x) if p.integer else x


def unit_samples(kind: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) samples in the unit cube: independent uniforms, a scrambled Sobol' or a Latin hypercube."""
    import warnings

    from scipy.stats import qmc

    if kind == "random":
        return np.random.default_rng(seed).random((n, d))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Sobol' balance warnings for n not a power of 2
        eng = qmc.Sobol(d, scramble=True, seed=seed) if kind == "sobol" else qmc.LatinHypercube(d, seed=seed)
        return eng.random(n)


def build_design(cfg: SweepConfig, source: str) -> Design:
    """The points of ``cfg.design`` (module doc), checked against ``cfg.max_points``."""
    names = [p.path for p in cfg.parameters]
    if len(set(names)) != len(names):
        raise InputError(source, "parameters", "each parameter path may appear once")
    d = cfg.design
    if d.kind == "grid":
        levels = [_levels(p) for p in cfg.parameters]
        n = int(np.prod([len(x) for x in levels]))
        _check_points(n, cfg, source)
        rows = [list(r) for r in itertools.product(*levels)]
    elif d.kind == "table":
        from .common import read_numeric_csv

        rows = read_numeric_csv(d.table, names, "the parameter's unit", "point", "one column per parameter path",
                                other_columns=(), max_rows=cfg.max_points, limit_key="max_points").tolist()
    else:
        _check_points(d.samples, cfg, source)
        u = unit_samples(d.kind, d.samples, len(names), d.seed)
        cols = [_ppf(p, u[:, j]) for j, p in enumerate(cfg.parameters)]
        rows = [[int(c[i]) if p.integer else float(c[i]) for c, p in zip(cols, cfg.parameters)] for i in range(d.samples)]
    text = [[_scalar_text(v) for v in r] for r in rows]
    values = np.array([[float(v) if isinstance(v, (int, float, np.number)) and not isinstance(v, bool) else np.nan
                        for v in r] for r in rows], float).reshape(len(rows), len(names))
    return Design(names, text, values, d.kind)


def _check_points(n: int, cfg: SweepConfig, source: str) -> None:
    if n > cfg.max_points:
        raise InputError(source, "design", f"{n:,} points exceed max_points = {cfg.max_points:,}; raise it with "
                         "--set max_points=N if the study is intended")


# ---------------------------------------------------------------------------------------
# one point
# ---------------------------------------------------------------------------------------
@dataclass
class PointSpec:
    """Everything a worker needs to run one point (picklable)."""

    index: int
    id: str
    stage: str
    base: str
    overrides: list[str]
    folder: str
    collect: list[dict]


@dataclass
class PointResult:
    """What one point gave: its status (ok | flagged | failed), the reason, the collected outputs."""

    index: int
    id: str
    status: str
    exit_code: int
    reason: str
    outputs: dict[str, float] = field(default_factory=dict)
    artifact: str = ""
    elapsed_s: float = 0.0
    resumed: bool = False
    artifact_sha256: str = ""  # of the artifact this run wrote (resume checks the file is that one)


def point_id(stage: str, base_text: str, overrides: list[str]) -> str:
    """A point's folder name: the hash of the stage, the base config's text and its overrides."""
    blob = json.dumps({"stage": stage, "base": base_text, "overrides": overrides}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


STAGE_CONFIG = {"simulate": "SimulateConfig", "calibrate": "CalibrateConfig", "compare": "CompareConfig",
                "actuate": "ActuateConfig", "reconstruct": "ReconstructConfig"}


def _takes_path(model, parts: list[str]) -> bool:
    """Whether the dotted field ``parts`` of a ``model`` config (into referenced files too) holds a path."""
    from ..config import _field_models

    takes = False
    for p in parts:
        if p.isdigit():  # a list index: the item of the field before
            continue
        models, takes = _field_models(model, p)
        model = models[0] if len(models) == 1 else None
    return takes


def resolve_override(stage: str, text: str, base_dir: Path) -> str:
    """``key=value`` with a relative path value made absolute against ``base_dir`` (the sweep file's
    folder), as every path in a config file is; other overrides unchanged."""
    from .. import config as C

    key, sep, val = text.partition("=")
    if not sep or not _takes_path(getattr(C, STAGE_CONFIG[stage]), [p for p in key.strip().split(".") if p]):
        return text
    v = C._parse_value(val)
    fix = lambda x: x if Path(x).is_absolute() else str(base_dir / x)  # noqa: E731
    if isinstance(v, str) and v:
        return f"{key}={json.dumps(fix(v), ensure_ascii=False)}"
    if isinstance(v, list) and v and all(isinstance(x, str) and x for x in v):
        return f"{key}={json.dumps([fix(x) for x in v], ensure_ascii=False)}"
    return text


def point_specs(cfg: SweepConfig, design: Design, base_text: str, out_dir: Path,
                base_dir: Path | None = None) -> list[PointSpec]:
    """One spec per design row; the overrides' relative paths resolved against ``base_dir`` (the sweep file's folder)."""
    collect = [o.model_dump() for o in cfg.collect]
    specs = []
    for i, row in enumerate(design.text):
        ov = list(cfg.fixed) + [f"{n}={v}" for n, v in zip(design.names, row)]
        if base_dir is not None:
            ov = [resolve_override(cfg.stage, o, base_dir) for o in ov]
        pid = point_id(cfg.stage, base_text, ov)
        specs.append(PointSpec(i, pid, cfg.stage, str(cfg.base), ov, str(out_dir / "points" / pid), collect))
    return specs


def stage_command(stage: str):
    """The command function of ``stage`` (``main.COMMANDS``): it loads the config, runs the stage, writes
    the artifact and ends with the stage's summary, exactly as ``mricath STAGE`` does."""
    from ..main import COMMANDS

    return {name: fn for name, fn, _ in COMMANDS}[stage]


def call_stage(stage: str, config: str, out: Path, overrides: list[str]) -> None:
    """Run ``mricath STAGE CONFIG -o OUT --json --set …`` by calling the command function directly (no
    argument parsing): every other option at its declared default."""
    import copy
    import inspect

    from typer.models import ParameterInfo

    fn = stage_command(stage)
    kw = {}
    for name, par in inspect.signature(fn).parameters.items():
        d = par.default
        kw[name] = copy.copy(d.default) if isinstance(d, ParameterInfo) else d
    kw.update(config=Path(config), out=Path(out), set_=list(overrides), json_out=True)
    fn(**kw)


def _invoke(stage: str, config: str, out: Path, overrides: list[str]) -> tuple[int, str, str]:
    """Run one point's stage in this process (:func:`call_stage`); returns (exit code, stdout, stderr)."""
    import io

    import click
    import typer

    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        try:
            call_stage(stage, config, out, overrides)
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 1
        except (typer.Exit, click.exceptions.Exit) as e:
            code = e.exit_code
        except click.ClickException as e:
            se.write(f"error: {e.format_message()}\n")
            code = 2
        except Exception as e:  # noqa: BLE001 - an internal error of one point must not stop the sweep
            se.write(f"error: internal error {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}\n")
            code = 1
    return code, so.getvalue(), se.getvalue()


def _reason(code: int, stdout: str, stderr: str) -> str:
    errs = [x[len("error: "):] for x in stderr.splitlines() if x.startswith("error: ")]
    if errs:
        return errs[-1]
    warns = [x[len("warning: "):] for x in stderr.splitlines() if x.startswith("warning: ")]
    if code == 3 and warns:
        return "flagged: " + "; ".join(warns)
    return "" if code == 0 else f"exit code {code}"


def collect_outputs(path: Path, collect: list[dict]) -> dict[str, float]:
    """The scalars of ``collect`` from an artifact, read through the checked reader."""
    from ..artifacts import open_artifact

    out = {}
    with open_artifact(path) as art:
        for c in collect:
            a = art.read(c["dataset"])
            if c.get("index") is not None:
                try:
                    a = a[tuple(c["index"])]
                except IndexError:
                    raise InputError(path, c["dataset"], f"index {c['index']} is outside shape {a.shape}") from None
            out[c["name"]] = _reduce(np.asarray(a), c.get("reduce", "none"), path, c["dataset"])
    return out


def _reduce(a: np.ndarray, how: str, path, name: str) -> float:
    if a.dtype.kind not in "fiub":
        raise InputError(path, name, f"holds {a.dtype} values; collect needs numbers")
    a = a.astype(float)
    if how == "none":
        if a.size != 1:
            raise InputError(path, name, f"has shape {a.shape}; give index or reduce to collect one number")
        return float(a.ravel()[0])
    fns = {"mean": np.nanmean, "max": np.nanmax, "min": np.nanmin, "sum": np.nansum, "last": lambda x: x.ravel()[-1],
           "count_true": lambda x: np.sum(x != 0), "norm_max": lambda x: np.nanmax(np.linalg.norm(np.atleast_1d(x), axis=-1))}
    return float(fns[how](a))


def point_folder(spec: PointSpec) -> Path:
    """A point's folder, refused unless it is a real folder (or absent): never a symlink, which
    would write the point somewhere else, nor a file."""
    folder = Path(spec.folder)
    for p in (folder.parent, folder):
        if p.is_symlink() or (os.path.lexists(p) and not p.is_dir()):
            raise InputError(p, None, "must be a real folder of the sweep (a symlink or a file here is refused); remove it")
    return folder


def _clean_temporaries(folder: Path) -> None:
    """Remove the temporary files a killed point left (hidden files; only the sweep writes in its folders)."""
    if not folder.is_dir():
        return
    for f in folder.iterdir():
        if f.name.startswith(".") and (f.is_symlink() or f.is_file()):
            f.unlink(missing_ok=True)


def _artifact(spec: PointSpec) -> Path:
    return Path(spec.folder) / f"{spec.stage}.h5"


def checked_outputs(spec: PointSpec, full: bool = True) -> dict[str, float]:
    """The point's outputs, re-read from its own artifact (``points/<id>/<stage>.h5``): a regular
    file of the stage's kind, collected by ``spec.collect`` through the checked reader; with
    ``full`` (a resumed point, whose file this run did not write), first valid as ``inspect --check``
    says (every dataset against its schema: finite, in range). Raises InputError/ArtifactError."""
    from ..artifacts import check_artifact, open_artifact

    art = _artifact(spec)
    if art.is_symlink():
        raise InputError(art, None, "is a symlink; a point's artifact must be its own file")
    if full:
        check_artifact(art)
    with open_artifact(art, STAGE_KIND[spec.stage]):  # of the stage's kind, or ArtifactError
        pass
    return collect_outputs(art, spec.collect)


def run_point(spec: PointSpec) -> PointResult:
    """Run one point's stage in its folder and collect its outputs; never raises (failures are results)."""
    from ..artifacts import sha256_file
    from ..errors import MricathError

    os.environ["MRICATH_PROGRESS"] = "0"
    t0 = time.perf_counter()
    try:
        folder = point_folder(spec)
        folder.mkdir(parents=True, exist_ok=True)
        _clean_temporaries(folder)
        art = _artifact(spec)
        for stale in (folder / "result.json", art):  # a point that runs again: what it left is not resumable
            if stale.is_symlink() or stale.is_file():
                stale.unlink()
    except (MricathError, OSError) as e:
        return PointResult(spec.index, spec.id, "failed", 2, f"point folder: {e}")
    code, so, se = _invoke(spec.stage, spec.base, art, spec.overrides)
    if code == 130:  # Ctrl-C or SIGTERM inside the point: stop the sweep, not just this point
        raise KeyboardInterrupt
    res = PointResult(spec.index, spec.id, "ok" if code == 0 else "flagged" if code == 3 else "failed", code,
                      _reason(code, so, se), artifact=str(art) if code in (0, 3) else "")
    if code in (0, 3):
        try:
            res.outputs = checked_outputs(spec, full=False)  # the file the stage just wrote
            res.artifact_sha256 = sha256_file(art)
        except (MricathError, OSError) as e:
            res.status, res.reason, res.artifact = "failed", f"collect: {e}", ""
    res.elapsed_s = time.perf_counter() - t0
    _save_result(folder, res)
    return res


def _save_result(folder: Path, res: PointResult) -> None:
    from ..artifacts import atomic_path

    with atomic_path(folder / "result.json") as tmp:
        tmp.write_text(json.dumps(asdict(res), sort_keys=True))


_INLINED = re.compile(r"^# (\S+): inlined from (.+) \(sha256 ([0-9a-f]{64})\)$")


def recorded_inputs(art) -> dict[str, str]:
    """Every file an artifact's run read, with its SHA-256: the recorded inputs, and the files that
    ``--set`` overrides inlined into its config (recorded in the config text's header)."""
    out = dict(art.inputs)
    for line in str(art.attr("config_text", "") or "").splitlines():
        if not line.startswith("#"):
            break
        m = _INLINED.match(line)
        if m:
            out[m.group(2)] = m.group(3)
    return out


def _cached(spec: PointSpec) -> PointResult | None:
    """``result.json`` as written by :func:`run_point` for this very point, or None."""
    try:
        d = json.loads((Path(spec.folder) / "result.json").read_text())
        res = PointResult(**d) if isinstance(d, dict) else None
    except (OSError, ValueError, TypeError, UnicodeDecodeError):
        return None
    if res is None or res.id != spec.id or not isinstance(res.exit_code, int) or not isinstance(res.reason, str) \
            or (res.status, res.exit_code) not in (("ok", 0), ("flagged", 3)) or not isinstance(res.artifact_sha256, str) \
            or len(res.artifact_sha256) != 64 or not isinstance(res.elapsed_s, (int, float)):
        return None
    return res


def completed(spec: PointSpec) -> PointResult | None:
    """A point that need not run again, or None. ``result.json`` is only a cache of the stage's exit
    code and reason: it counts only when it is this point's, the artifact in the point's own (real)
    folder is the very file it recorded (SHA-256), every file that run read (including inlined
    ones) is unchanged, the run read this point's base config file, and the artifact passes the full schema check; the outputs are then
    collected afresh from the artifact (so a changed ``collect`` applies, and hand edits of
    ``result.json`` do not)."""
    from ..artifacts import open_artifact, sha256_file
    from ..errors import MricathError

    res = _cached(spec)
    if res is None:
        return None
    art = _artifact(spec)
    try:
        if art.is_symlink() or not art.is_file() or sha256_file(art) != res.artifact_sha256:
            return None
        with open_artifact(art) as a:
            inputs = recorded_inputs(a)
            if str(a.attr("config_path", "")) != spec.base:  # the same text at another path reads other files
                return None
        for p, h in inputs.items():
            if not Path(p).is_file() or sha256_file(p) != h:
                return None
        outputs = checked_outputs(spec)
    except (MricathError, OSError):
        return None
    _clean_temporaries(Path(spec.folder))
    return PointResult(spec.index, spec.id, res.status, res.exit_code, res.reason, outputs, str(art), res.elapsed_s,
                       resumed=True, artifact_sha256=res.artifact_sha256)


# ---------------------------------------------------------------------------------------
# execution: serial, a local Dask cluster or a remote scheduler (one API)
# ---------------------------------------------------------------------------------------
def temporary_security():
    """TLS credentials for a local cluster, held in memory: a fresh self-signed key and certificate that
    the scheduler, the workers and this client all require (``distributed.Security``), so a process
    without them cannot connect, let alone submit code. ``Security.temporary()`` where the
    ``cryptography`` package is installed, else the same pair made by the ``openssl`` command."""
    from distributed.security import Security

    try:
        return Security.temporary()
    except ImportError:
        pass
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which("openssl")
    if exe is None:
        raise InputError("sweep", "local cluster", "its TLS credentials need the cryptography package or the openssl "
                         "command; install one, or run with --scheduler serial")
    with tempfile.TemporaryDirectory(prefix="mricath-tls-") as d:  # 0700, removed at once
        key, crt = Path(d) / "key.pem", Path(d) / "cert.pem"
        r = subprocess.run([exe, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(crt),
                            "-days", "2", "-subj", "/CN=dask-internal", "-addext", "subjectAltName=DNS:dask-internal"],
                           capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            raise InputError("sweep", "local cluster", f"openssl could not make TLS credentials ({r.stderr.strip()[:200]})")
        k, c = key.read_text(), crt.read_text()
    return Security(require_encryption=True, tls_ca_file=c, tls_client_key=k, tls_client_cert=c, tls_scheduler_key=k,
                    tls_scheduler_cert=c, tls_worker_key=k, tls_worker_cert=c)


def has_bokeh() -> bool:
    """Whether distributed can serve its dashboard (bokeh installed)."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def parse_scheduler(address: str | None, tls_ca: Path | None = None, tls_cert: Path | None = None,
                    tls_key: Path | None = None):
    """Check a ``--scheduler`` value before the work: None (a local cluster), ``serial``, or
    ``tcp://host[:port]`` / ``tls://host[:port]``. A ``tls://`` address needs a CA and this client's
    certificate and key, from ``--tls-ca/--tls-cert/--tls-key`` or dask's config
    (``distributed.comm.tls.ca-file``, ``distributed.comm.tls.client.cert``/``key``).
    Returns (address, ``distributed.Security`` or None); bad values raise one-line ``InputError``s."""
    from urllib.parse import urlsplit

    flags = [x for x in (tls_ca, tls_cert, tls_key) if x is not None]
    if address is None or address == "serial":
        if flags:
            raise InputError("--tls-ca/--tls-cert/--tls-key", None, "apply to a tls:// --scheduler only")
        return address, None
    bad = lambda why: InputError("--scheduler", None, f"{address!r} {why}; expected tcp://host:port, "  # noqa: E731
                                 "tls://host:port or 'serial'")
    if not address.strip():
        raise bad("is empty")
    try:
        u = urlsplit(address)
        port = u.port
    except ValueError as e:
        raise bad(f"is not an address ({e})") from None
    if u.scheme not in ("tcp", "tls"):
        raise bad(f"has protocol '{u.scheme or 'none'}'")
    if not u.hostname or u.path not in ("", "/") or u.query or u.fragment or u.username or port == 0:
        raise bad("needs a host (and an optional port 1-65535), nothing else")
    if u.scheme == "tcp":
        if flags:
            raise InputError("--tls-ca/--tls-cert/--tls-key", None, f"given with {address}, which is not tls://")
        return address, None
    return address, _tls_security(tls_ca, tls_cert, tls_key)


def _tls_security(ca: Path | None, cert: Path | None, key: Path | None):
    """The client's ``Security`` for a tls:// scheduler (flags win over dask's config), checked complete."""
    from distributed.security import Security

    for flag, p in (("--tls-ca", ca), ("--tls-cert", cert), ("--tls-key", key)):
        if p is not None and not Path(p).is_file():
            raise InputError(flag, None, f"{p}: file not found")
    kw = {k: str(v) for k, v in (("tls_ca_file", ca), ("tls_client_cert", cert), ("tls_client_key", key)) if v is not None}
    sec = Security(require_encryption=True, **kw)
    if not sec.tls_ca_file or not sec.tls_client_cert:
        raise InputError("--scheduler", None, "a tls:// address needs --tls-ca and --tls-cert (with --tls-key, unless the "
                         "certificate file holds the key) or distributed.comm.tls.ca-file and .client.cert in dask's config")
    return sec


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None, timeout_s: float = 20.0,
                security=None) -> Iterator[tuple[object, str]]:
    """A ``distributed.Client``: on a new local cluster when ``scheduler`` is None, else connected to
    that address (with ``security`` for tls://). The local cluster runs one single-threaded worker
    process per core, listens on 127.0.0.1 only and requires TLS with temporary credentials
    (:func:`temporary_security`); its HTTP endpoints listen on 127.0.0.1 too, with routes only when
    bokeh can serve the dashboard. Yields (client, where): ``where`` names the cluster (and the
    dashboard, where there is one)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s", security=security)
        except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, TLS and comm errors alike: one line
            raise InputError("--scheduler", None, f"cannot connect to {scheduler} ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else ''})") from None
        with client:
            yield client, f"scheduler {scheduler}"
        return
    n = workers or os.cpu_count() or 1
    dash = has_bokeh()
    routes = {} if dash else {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    sec = temporary_security()
    with dask.config.set(routes), LocalCluster(n_workers=n, threads_per_worker=1, processes=True, protocol="tls://",
                                               host="127.0.0.1", security=sec, dashboard_address="127.0.0.1:0",
                                               worker_dashboard_address="127.0.0.1:0") as cluster, \
            Client(cluster, security=sec) as client:
        link = (getattr(client, "dashboard_link", "") or "") if dash else ""
        yield client, f"local cluster, {n} worker process(es), TLS on 127.0.0.1" + (f", dashboard {link}" if link else "")


def run_points(specs: list[PointSpec], scheduler: str | None, workers: int | None,
               on_result: Callable[[PointResult, int], None] | None = None,
               on_start: Callable[[str], None] | None = None, timeout_s: float = 20.0,
               security=None) -> list[PointResult]:
    """Run ``specs`` (``scheduler``: ``"serial"``, None for a local cluster, or an address); results by index."""
    out: list[PointResult] = []

    def done(r: PointResult, running: int) -> None:
        out.append(r)
        if on_result:
            on_result(r, running)

    if scheduler == "serial":
        if on_start:
            on_start("serial, in this process")
        for k, s in enumerate(specs):
            done(run_point(s), int(k + 1 < len(specs)))  # the next point starts at once
        return sorted(out, key=lambda r: r.index)
    with dask_client(scheduler, workers, timeout_s, security) as (client, where):
        if on_start:
            on_start(where)
        run_on_client(client, specs, done)
    return sorted(out, key=lambda r: r.index)


def run_on_client(client, specs: list[PointSpec], done: Callable[[PointResult, int], None]) -> None:
    """Submit every point to a ``distributed.Client`` and report each result as it completes."""
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    futures = client.map(run_point, specs, pure=False, key=[f"mricath-point-{s.index}-{s.id}" for s in specs])
    by_key = {f.key: s for f, s in zip(futures, specs)}
    left = len(futures)
    for fut in as_completed(futures):
        left -= 1
        try:
            r = fut.result()
        except Exception as e:  # noqa: BLE001 - a worker died or the task could not be sent
            s = by_key[fut.key]
            r = PointResult(s.index, s.id, "failed", 1, f"worker failure: {type(e).__name__}: {e}")
        done(r, min(left, n_workers))


# ---------------------------------------------------------------------------------------
# results: table, sensitivity, figures
# ---------------------------------------------------------------------------------------
def first_order_indices(x: np.ndarray, y: np.ndarray, grid: bool = False, bins: int | None = None) -> float:
    """First-order (main-effect) sensitivity index S = Var(E[y | x]) / Var(y).

    ``grid``: x takes the levels of a full-factorial design, whose other factors are
    balanced at every level, so the conditional means are exact. Otherwise (random,
    Sobol', Latin-hypercube samples) x is cut into B ≈ √N equal-count bins; the
    correlation ratio η² of the bins is biased up by c = (B − 1)/N·(1 − η²) on average,
    so S = (η² − c′)/(1 − c′) with c′ = (B − 1)/N, clipped to [0, 1]. NaN where y is
    constant or there are fewer than 4 points.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = x.size
    if n < 4 or np.var(y) == 0:
        return float("nan")
    if grid:
        groups = [y[x == v] for v in np.unique(x)]
    else:
        b = bins or max(2, int(np.sqrt(n)))
        groups = np.array_split(y[np.argsort(x, kind="stable")], b)
    ym = y.mean()
    eta2 = sum(g.size * (g.mean() - ym) ** 2 for g in groups if g.size) / n / np.var(y)
    c = 0.0 if grid else (len(groups) - 1) / n
    return float(np.clip((eta2 - c) / (1 - c), 0.0, 1.0))


MIN_SENSITIVITY_N = 100  # below this, a sampled design's binned index is printed with a warning (see below)


def sensitivity_se(n: int, grid: bool = False) -> float:
    """The binned index's standard error where the true index is 0: N·η² of B bins is then about
    χ²(B − 1), so sd(η²) ≈ √(2(B − 1))/N (B ≈ √N): 0.17 at N = 12, 0.05 at N = 81, 0.04 at N = 100. 0 on a grid."""
    if grid or n < 4:
        return 0.0 if grid else float("nan")
    b = max(2, int(np.sqrt(n)))
    return float(np.sqrt(2 * (b - 1)) / n)


def linear_indices(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Regression-based indices beside the binned ones: the least-squares fit y ≈ a + Σ b_j x_j over the
    points where all are finite gives, per parameter, the squared standardized coefficient
    SRC_j² = (b_j σ_j / σ_y)² (equal to S_j for a linear model of independent inputs) and the effect
    b_j σ_j of one standard deviation of x_j, in the output's unit. NaN with fewer than P + 2 points
    or a constant output or parameter."""
    ok = np.isfinite(y) & np.isfinite(X).all(axis=1)
    X, y = X[ok], y[ok]
    n, p = X.shape
    src2, per_sd = np.full(p, np.nan), np.full(p, np.nan)
    sx = X.std(axis=0) if n else np.zeros(p)
    if n < p + 2 or np.std(y) == 0 or not (sx > 0).all():
        return src2, per_sd
    Z = (X - X.mean(axis=0)) / sx
    b, *_ = np.linalg.lstsq(np.column_stack([np.ones(n), Z]), y, rcond=None)
    per_sd = b[1:]
    return (per_sd / np.std(y)) ** 2, per_sd


@dataclass
class SweepResult:
    design: Design
    results: list[PointResult]
    output_names: list[str]
    outputs: np.ndarray  # (N, Q) NaN where a point failed
    sensitivity: np.ndarray | None  # (Q, P) first-order indices, when the design allows
    linear: np.ndarray | None = None  # (Q, P) squared standardized regression coefficients (linear_indices)
    per_sd: np.ndarray | None = None  # (Q, P) the linear fit's effect of one σ of each parameter
    where: str = ""
    elapsed_s: float = 0.0

    @property
    def n_failed(self) -> int:
        return sum(r.status == "failed" for r in self.results)

    @property
    def n_flagged(self) -> int:
        return sum(r.status == "flagged" for r in self.results)

    def table(self):
        import pandas as pd

        d = {"point": [r.index for r in self.results], "id": [r.id for r in self.results],
             "status": [r.status for r in self.results], "exit_code": [r.exit_code for r in self.results],
             "reason": [r.reason for r in self.results], "resumed": [r.resumed for r in self.results]}
        for j, n in enumerate(self.design.names):
            col = self.design.values[:, j]
            d[n] = col if np.isfinite(col).all() else [row[j] for row in self.design.text]
        for k, n in enumerate(self.output_names):
            d[n] = self.outputs[:, k]
        d["elapsed_s"] = [r.elapsed_s for r in self.results]
        return pd.DataFrame(d)


def assemble(design: Design, results: list[PointResult], output_names: list[str]) -> SweepResult:
    Y = np.full((design.n_points, len(output_names)), np.nan)
    for r in results:
        if r.status != "failed":
            Y[r.index] = [r.outputs.get(n, np.nan) for n in output_names]
    S = lin = per_sd = None
    if design.n_points >= 8 and np.isfinite(design.values).all():
        ok = np.array([r.status != "failed" for r in results])
        grid = design.kind == "grid"
        S = np.array([[first_order_indices(design.values[ok, j], Y[ok, k], grid) for j in range(len(design.names))]
                      for k in range(len(output_names))])
        fits = [linear_indices(design.values[ok], Y[ok, k]) for k in range(len(output_names))]
        lin, per_sd = np.array([f[0] for f in fits]), np.array([f[1] for f in fits])
    return SweepResult(design, results, output_names, Y, S, lin, per_sd)


def sensitivity_warning(res: SweepResult) -> str | None:
    """A warning when a sampled design has too few usable points for its binned indices (MIN_SENSITIVITY_N)."""
    if res.sensitivity is None or res.design.kind == "grid":
        return None
    n = int(np.sum([r.status != "failed" for r in res.results]))
    if n >= MIN_SENSITIVITY_N:
        return None
    return (f"sensitivity indices from {n} point(s) (< {MIN_SENSITIVITY_N}): the binned S has a standard error of about "
            f"{sensitivity_se(n):.2f} and may read 0 for an influential parameter; see the linear indices (S_lin, "
            f"effect per σ) beside it, or raise design.samples")


def figures(res: SweepResult, out_dir: Path) -> dict[str, Path]:
    """Outputs against each parameter; histograms (random designs); sensitivity indices."""
    from ._figures import pyplot, save_figure

    plt = pyplot()
    d, Y, names = res.design, res.outputs, res.output_names
    P, Q = len(d.names), len(names)
    figs: dict[str, Path] = {}
    fig, axes = plt.subplots(Q, P, figsize=(2.8 * P + 0.6, 2.3 * Q + 0.6), squeeze=False)
    for k in range(Q):
        for j in range(P):
            ax = axes[k, j]
            x = d.values[:, j] if np.isfinite(d.values[:, j]).all() else np.arange(d.n_points)
            ax.plot(x, Y[:, k], ".", ms=3)
            ax.set_xlabel(d.names[j])
            ax.set_ylabel(names[k])
    fig.suptitle(f"sweep: outputs against parameters ({d.n_points} points, {d.kind} design)")
    figs["outputs"] = save_figure(fig, out_dir / "sweep_outputs.png")
    plt.close(fig)
    if d.kind in ("random", "sobol", "lhs"):
        fig, axes = plt.subplots(1, Q, figsize=(3.0 * Q + 0.6, 2.6), squeeze=False)
        for k in range(Q):
            y = Y[:, k][np.isfinite(Y[:, k])]
            axes[0, k].hist(y, bins=max(5, int(np.sqrt(max(y.size, 1)))), color="C0", alpha=0.8)
            axes[0, k].set_xlabel(names[k])
            axes[0, k].set_ylabel("points")
        fig.suptitle(f"sweep: distribution of the outputs ({int(np.isfinite(Y[:, 0]).sum())} points)")
        figs["histograms"] = save_figure(fig, out_dir / "sweep_histograms.png")
        plt.close(fig)
    if res.sensitivity is not None:
        fig, ax = plt.subplots(figsize=(1.2 * P * Q + 2.5, 2.8))
        w = 0.8 / max(Q, 1)
        for k in range(Q):
            ax.bar(np.arange(P) + k * w, np.nan_to_num(res.sensitivity[k]), w, label=names[k])
        ax.set_xticks(np.arange(P) + 0.4 - w / 2, d.names, rotation=15)
        ax.set_ylabel("first-order index S")
        ax.set_ylim(0, 1)
        ax.legend()
        ax.set_title("sweep: first-order sensitivity indices")
        figs["sensitivity"] = save_figure(fig, out_dir / "sweep_sensitivity.png")
        plt.close(fig)
    return figs


STAGE_KIND = {"simulate": "shape_set", "calibrate": "params", "compare": "compare", "actuate": "actuate",
              "reconstruct": "shape_set"}


def check_collect(cfg: SweepConfig, source: str) -> None:
    """Every collected dataset must be one the stage's artifact kind has (``artifacts.SCHEMAS``)."""
    from ..artifacts import SCHEMAS, spec_for

    kind = STAGE_KIND[cfg.stage]
    for i, c in enumerate(cfg.collect):
        if spec_for(kind, c.dataset) is None:
            known = ", ".join(k for k in SCHEMAS[kind] if "*" not in k)
            raise InputError(source, f"collect.{i}.dataset", f"'{c.dataset}' is not a dataset of a '{kind}' artifact "
                             f"(written by {cfg.stage}); known: {known}")


def run_sweep(cfg: SweepConfig, source: str, out_dir: Path, scheduler: str | None, workers: int | None,
              on_result=None, on_start=None, timeout_s: float = 20.0, on_design=None,
              security=None) -> tuple[SweepResult, list[Path]]:
    """Build the design, skip completed points, run the rest; returns the result and the inputs.
    ``on_design(n_points)`` is told the number of points as soon as the design is built."""
    from ..config import read_yaml

    check_collect(cfg, source)
    _, base_text = read_yaml(cfg.base)
    design = build_design(cfg, source)
    if on_design:
        on_design(design.n_points)
    specs = point_specs(cfg, design, base_text, Path(out_dir), Path(source).resolve().parent)
    for sp in specs:
        point_folder(sp)
    for f in (Path(out_dir).iterdir() if Path(out_dir).is_dir() else ()):  # a killed run's temporaries
        if f.name.startswith(".sweep") and (f.is_symlink() or f.is_file()):
            f.unlink(missing_ok=True)
    done = {s.index: r for s in specs if (r := completed(s)) is not None}
    todo = [s for s in specs if s.index not in done]
    if on_result:
        for r in done.values():
            on_result(r, 0)
    t0 = time.perf_counter()
    ran = run_points(todo, scheduler, workers, on_result, on_start, timeout_s, security) if todo else []
    res = assemble(design, sorted([*done.values(), *ran], key=lambda r: r.index), [o.name for o in cfg.collect])
    res.elapsed_s = time.perf_counter() - t0
    inputs = [cfg.base] + ([cfg.design.table] if cfg.design.table is not None else [])
    return res, inputs
