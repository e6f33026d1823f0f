"""CI smoke test of the `make demo` pipeline (reconstruct → identify, calibrate → compare → actuate → report)
on the sample data, with the shortened calibration and actuation configs."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, assert_figures, make_here
from mricath_cli.artifacts import read_compare_summary, read_shape_set


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_demo_pipeline_smoke(tmp_path):
    out = tmp_path / "ci"
    bin_dir = Path(sys.executable).parent
    variables = [f"OUTDIR={out}", f"BIN={bin_dir}", "CALIB_CFG=configs/calibrate_ci.yaml",
                 "ACTUATE_CFG=configs/actuate_circle_ci.yaml", "WORKSPACE_CFG=configs/workspace_ci.yaml",
                 "FIGURE_FORMATS=svg"]
    cmd = ["make", "--no-print-directory", "--old-file=.venv/.installed", "demo", *variables]  # as make_here: no setup
    # Make's commands for the demo, in Make's order, the mricath ones in this process (conftest.make_here)
    r = make_here("demo", *variables)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    # ends with the report path and its headline table
    lines = r.stdout.splitlines()
    assert f"report: {out}/report.md" in r.stdout
    head = max(i for i, line in enumerate(lines) if line.startswith("model") and "mean tip error" in line)
    assert [line.split()[0] for line in lines[head + 1:]][:3] == ["3R", "6R", "9R"]  # the table closes the output
    for f in ("shapes_measured.h5", "rig.h5", "params_3r.h5", "params_3r.params.yaml", "compare.h5", "compare.csv",
              "actuate.h5", "report.md", "report.html", "compare_fig4_tip_error.png", "compare_fig6_overlay_t05.png",
              "identified.h5", "identified_catheter.yaml"):
        assert (out / f).exists(), f
    from mricath_cli.artifacts import check_artifact

    for f in sorted(out.glob("*.h5")):  # every artifact the pipeline writes passes its own schema check
        check_artifact(f)
    # every figure as PNG and SVG, with its title, axis and panel labels and legend entries
    assert_figures(out, {
        "compare_fig4_tip_error": ["cf. paper Fig. 4", "time index", "tip position error (mm)", "3R* (calibrated)", "rod"],
        "compare_fig5_currents": ["cf. paper Fig. 5", "current (mA)", "axial", "side_x", "side_y"],
        "compare_shapes_3d": ["(a)", "(b)", "time index 5", "x (mm)", "y (mm), along B0", "z (mm), down", "measured", "rod"],
        "compare_fig6_overlay_t05": ["(a) direct view", "(b) mirror view", "10 mm", "cf. paper Fig. 6", "measured"],
        "compare_fig6_overlay_t11": ["(a) direct view", "(b) mirror view", "10 mm"],
        "actuate_fig2": ["cf. paper Fig. 2", "(a) tip paths", "(b) seen along z", "x (mm)", "y (mm), along B0", "target",
                         "3R*-ci (calibrated)"],
        "actuate_fig3_currents": ["cf. paper Fig. 3", "path index", "current (mA)", "axial", "limit"],
        "actuate_fig3": ["cf. paper Fig. 3", "3R* (paper Table II)", "3R*-ci (calibrated)", "6R"],
        "params_3r_convergence": ["PSO convergence", "PSO iteration", "swarm best", "mean personal best", "after polish"],
        "workspace_workspace3d": ["(a) reachable tips", "x (mm)", "y (mm), along B0", "manipulability", "singular locus",
                                  "(b) seen along z", "footprint"],
        "workspace_slices": ["convex hull per slab", "x (mm)", "y (mm)"],
    })
    html = (out / "report.html").read_text()
    assert html.count("<img src=\"data:image/png;base64,") == 11  # every figure embedded, the HTML stands alone
    # identify: the sample prototype's physical parameters next to their truth (configs/synth.yaml)
    md = (out / "report.md").read_text()
    assert "Identified physical parameters" in md and "truth (synth)" in md and "identify: E_mpa" in r.stdout
    # issue 27: the prototype's workspace and its coil heating with the winding's worked example (38 AWG, 100/30 turns)
    assert "Workspace of 3R" in md and "Coil heating" in md and "| axial | 100 | 15.55 |" in md
    from mricath_cli.artifacts import read_identified

    ida = read_identified(out / "identified.h5")
    names = list(ida["parameters/names"])
    est = dict(zip(names, ida["parameters/estimate"]))
    tru = dict(zip(names, ida["parameters/truth"]))
    assert abs(est["E_mpa"] / tru["E_mpa"] - 1) < 0.01 and abs(est["G_mpa"] / tru["G_mpa"] - 1) < 0.01
    assert np.isclose(tru["E_mpa"], 5.05 * 1.03) and np.isnan(tru["base_x_mm"])
    # calibrate: intervals at the optimum and the series twist compliance, in the artifact and the report
    from mricath_cli.artifacts import read_params

    ct = read_params(out / "params_3r.h5").uncertainty["uncertainty/series_twist_compliance"][0]
    assert ct[0] > 0 and "series twist compliance" in md
    meas = read_shape_set(out / "shapes_measured.h5")
    assert meas.valid_mask().all()
    rows = {x["model"]: x["mean_tip_error_mm"] for x in read_compare_summary(out / "compare.h5")}
    assert rows["3R"] > rows["6R"] > rows["9R"]  # the paper's finding, on the sample experiment
    # Make re-runs only what changed: a second run rebuilds nothing but the report
    r2 = subprocess.run(cmd + ["-n"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert "mricath reconstruct" not in r2.stdout and "mricath calibrate" not in r2.stdout
    assert "mricath identify" not in r2.stdout


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_example_pipeline_own_catheter(tmp_path):
    """make example: a two-segment, two-coil-set catheter through simulate, calibrate (3R*, 5R*), compare,
    actuate and report; the calibrated models beat the uniform ones, every circle point is reached."""
    from mricath_cli.artifacts import read_actuate

    out = tmp_path / "ex"
    r = make_here("example", f"EXOUT={out}", f"BIN={Path(sys.executable).parent}")  # Make's commands, in process
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = {x["model"]: x for x in read_compare_summary(out / "compare.h5")}
    assert rows["3R* (calibrated)"]["mean_tip_error_mm"] < rows["3R"]["mean_tip_error_mm"]
    assert rows["5R* (calibrated)"]["mean_tip_error_mm"] < rows["5R"]["mean_tip_error_mm"]
    assert all(not np.isfinite(x["paper_solve_time_s"]) for x in rows.values())  # not the paper's prototype
    a = read_actuate(out / "actuate.h5")
    assert a.reached.all() and len(a.coil_names) == 6 and np.nanmax(a.replay_error_mm) < 1e-6
    md = (out / "report.md").read_text()
    assert "paper (s)" not in md and ("5R*" in md or "5R\\*" in md)  # Markdown escapes the star
