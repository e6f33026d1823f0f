import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def catheter():
    from mricath_cli.config import load_config, CatheterConfig

    cfg, _ = load_config(CatheterConfig, CONFIGS / "catheter.yaml")
    return cfg.to_physics()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def run_cli(*args, cwd=None, env=None):
    """Run ``mricath`` in a subprocess; returns CompletedProcess (text)."""
    import subprocess

    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "mricath_cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=e, timeout=600)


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
