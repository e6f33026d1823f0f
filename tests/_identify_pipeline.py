"""The full pipeline for identify's coverage study: synth → reconstruct over seeds, the rig noise varied.

Each case k renders the committed sample experiment (configs/synth.yaml: its truth model, rig and
currents) with seed 100 + k and a sensor read noise of READ_NOISE_DN[k % 4], then reconstructs it with
configs/reconstruct.yaml (rig calibration from the rendered boards, registration from the rendered
registration board), with the default end search (variant ``chord``: ``shapes.h5``) or, as well, with
``segmentation.tip_bend`` (``tip_bend``: ``shapes_tip_bend.h5``, the end found on the bend continued past the
last centre point, docs/vision.md), from the same images. The rendered images are deleted after reconstruct;
the synth config (the truth), the shape sets and rig.h5 stay, cached under ``root/case_kk`` (a case already
there is reused).
Run as a script to build the cases: ``python tests/_identify_pipeline.py ROOT N [chord,tip_bend]``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
READ_NOISE_DN = (0.3, 0.6, 1.2, 2.4)
VARIANTS = {"chord": ("shapes.h5", {}), "tip_bend": ("shapes_tip_bend.h5", {"tip_bend": True})}


def _env() -> dict:
    e = dict(os.environ)
    e.update({"PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1"})
    return e


def _run(*args) -> None:
    p = subprocess.run([sys.executable, "-m", "mricath_cli", *map(str, args)], capture_output=True, text=True, env=_env())
    if p.returncode != 0:
        raise RuntimeError(f"mricath {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr[-2000:]}")


def case_configs(k: int, d: Path, segmentation: dict | None = None, name: str = "reconstruct_chord.yaml") -> tuple[Path, Path]:
    """Write case k's synth and reconstruct configs into ``d`` (absolute paths throughout; ``segmentation``
    overrides the reconstruct config's segmentation settings, written as ``name``)."""
    s = yaml.safe_load((CONFIGS / "synth.yaml").read_text())
    s["seed"] = 100 + k
    s["truth"]["catheter"] = str(CONFIGS / "catheter.yaml")
    s["truth"]["actuation"]["currents_csv"] = str(ROOT / "sample_data" / "currents.csv")
    s.setdefault("scene", {})["read_noise_dn"] = READ_NOISE_DN[k % len(READ_NOISE_DN)]
    s["output"]["dir"] = str(d / "data")
    r = yaml.safe_load((CONFIGS / "reconstruct.yaml").read_text())
    r["catheter"] = str(CONFIGS / "catheter.yaml")
    r["calibration"]["images"] = str(d / "data" / "calib" / "board_*.png")
    r["registration"]["image"] = str(d / "data" / "calib" / "registration.png")
    r["frames"]["images"] = str(d / "data" / "frames" / "frame_*.png")
    r["frames"]["currents_csv"] = str(ROOT / "sample_data" / "currents.csv")
    r["truth"] = str(d / "data" / "truth.h5")
    if segmentation:
        r["segmentation"] = dict(r.get("segmentation") or {}) | segmentation
    (d / "synth.yaml").write_text(yaml.safe_dump(s, sort_keys=False))
    (d / name).write_text(yaml.safe_dump(r, sort_keys=False))
    return d / "synth.yaml", d / name


def pipeline_case(k: int, root: Path, variant: str = "chord", variants: tuple = ("chord",)) -> tuple[Path, Path]:
    """(the shape set of case k's reconstruction with the end search ``variant`` (VARIANTS), its synth config:
    the truth), built if not cached (with every one of ``variants`` at once, from the same rendered images)."""
    d = Path(root).resolve() / f"case_{k:02d}"
    if (d / VARIANTS[variant][0]).exists():
        return d / VARIANTS[variant][0], d / "synth.yaml"
    d.mkdir(parents=True, exist_ok=True)
    syn, _ = case_configs(k, d)
    _run("synth", syn)
    for v in dict.fromkeys((variant, *variants)):
        f, seg = VARIANTS[v]
        _, rec = case_configs(k, d, seg, f"reconstruct_{v}.yaml")
        tmp = d / f"{v}.tmp.h5"
        _run("reconstruct", rec, "-o", tmp, "--rig-out", d / "rig.h5")
        os.replace(tmp, d / f)
    shutil.move(d / "data" / "truth.h5", d / "truth.h5")
    shutil.rmtree(d / "data")
    return d / VARIANTS[variant][0], syn


if __name__ == "__main__":
    root, n = Path(sys.argv[1]), int(sys.argv[2])
    variants = tuple(sys.argv[3].split(",")) if len(sys.argv) > 3 else ("chord",)
    for k in range(n):
        print(k, *pipeline_case(k, root, variants[0], variants), flush=True)
