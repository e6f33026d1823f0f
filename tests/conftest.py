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
