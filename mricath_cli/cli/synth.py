"""``mricath synth CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import JSON_OPTION, StageSummary, finish, stage_progress, user_errors


def synth(
    config: Path = typer.Argument(..., help="Synth config YAML (see configs/synth.yaml)."),
    out_dir: Optional[Path] = typer.Option(None, "-o", "--out-dir", help="Output directory (default: output.dir of the config)."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set seed=5."),
    json_out: bool = JSON_OPTION,
) -> None:
    """Render a synthetic catadioptric experiment (frames, board images) with exact ground truth (truth.h5)."""
    with user_errors():
        import time

        import numpy as np

        from ..artifacts import Provenance, atomic_dir, check_output_dir, write_truth
        from ..config import SynthConfig, load_config
        from ..stages.synth import rig_data, run_synth, write_experiment

        t0 = time.perf_counter()
        cfg, text = load_config(SynthConfig, config, set_)
        check_output_dir(Path(out_dir) if out_dir is not None else cfg.output.dir)  # before rendering
        res = run_synth(cfg, str(config), progress=stage_progress("frames"))
        od = Path(out_dir) if out_dir is not None else cfg.output.dir
        rel_inputs = [str(p) for p in res.inputs]
        with atomic_dir(od) as stage:  # the experiment appears whole, or the old one stays
            files = write_experiment(res, stage, od)
            write_truth(stage / "truth.h5", res.shapes, rig_data(res.rig), Provenance.for_inputs("synth", text, config, rel_inputs),
                        res.extras, {"experiment_dir": "."})
            size = sum(p.stat().st_size for p in files) + (stage / "truth.h5").stat().st_size
        tip = res.shapes.tip_position_mm
        defl = tip[:, :2] - tip[:1, :2]
        elapsed = time.perf_counter() - t0
        mm_px = res.rig.t_cam_cath[2] / res.rig.camera.f_px
        lines = [
            f"wrote {od}/: {len(res.frame_files)} frames, {len(res.board_files)} board images + registration.png, truth.h5 "
            f"({size / 1e6:.1f} MB) in {elapsed:.1f} s",
            f"truth model {res.shapes.model}; tip lateral range x [{tip[:, 0].min():.1f}, {tip[:, 0].max():.1f}] mm, "
            f"y [{tip[:, 1].min():.1f}, {tip[:, 1].max():.1f}] mm; max deflection {np.linalg.norm(defl, axis=1).max():.1f} mm",
            f"rig: {res.rig.camera.width}×{res.rig.camera.height} px, f = {res.rig.camera.f_px:.0f} px, "
            f"{mm_px:.3f} mm/px at the catheter",
        ]
        conv = res.shapes.valid_mask()
        finish(StageSummary(
            "synth", lines,
            {"n_frames": len(res.frame_files), "n_board_images": len(res.board_files), "size_mb": size / 1e6,
             "elapsed_s": elapsed, "truth_model": res.shapes.model,
             "tip_range_x_mm": [tip[:, 0].min(), tip[:, 0].max()], "tip_range_y_mm": [tip[:, 1].min(), tip[:, 1].max()],
             "max_deflection_mm": np.linalg.norm(defl, axis=1).max(),
             "image_px": [res.rig.camera.width, res.rig.camera.height], "focal_px": res.rig.camera.f_px,
             "mm_per_px": mm_px},
            {"truth": str(od / "truth.h5"), "experiment_dir": str(od)}, n_flagged=int((~conv).sum())), json_out)
