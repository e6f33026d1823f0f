"""`mricath compare` and `mricath report`: metrics, self-consistency, bad input."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_compare_summary
from mricath_cli.stages.compare import shape_errors


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    for f in ("catheter.yaml", "prb_3r_star_paper.yaml", "currents_demo.csv"):
        shutil.copy(CONFIGS / f, d / f)
    (d / "sim.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 12, layout: centered}\n"
                                "actuation: {currents_csv: currents_demo.csv}\noutput: {n_samples: 41}\n")
    r = run_cli("simulate", d / "sim.yaml", "-o", d / "meas.h5")
    assert r.returncode == 0, r.stderr
    return d


CMP = """catheter: catheter.yaml
measured: meas.h5
models:
  - {label: 3R, model: {type: prb, n: 3}}
  - {label: 6R, model: {type: prb, n: 6}}
  - {label: 9R, model: {type: prb, n: 9}}
  - {label: 3R* (paper), model: {type: prb, params: prb_3r_star_paper.yaml}}
  - {label: same, model: {type: prb, n: 12, layout: centered}}
figures: {time_indices: [2, 5]}
"""


def test_compare_metrics_and_self_consistency(measured):
    d = measured
    (d / "cmp.yaml").write_text(CMP)
    r = run_cli("compare", d / "cmp.yaml", "-o", d / "cmp.h5")
    assert r.returncode == 0, r.stderr
    rows = {x["model"]: x for x in read_compare_summary(d / "cmp.h5")}
    # the model that generated the shapes reproduces them exactly
    assert rows["same"]["max_tip_error_mm"] < 1e-9
    # uniform models converge toward the finer model: 3R > 6R > 9R
    assert rows["3R"]["mean_tip_error_mm"] > rows["6R"]["mean_tip_error_mm"] > rows["9R"]["mean_tip_error_mm"] > 0
    df = pd.read_csv(d / "cmp.csv")
    assert len(df) == 5 * 16 and set(df.columns) >= {"model", "time_index", "tip_error_mm", "shape_rms_mm"}
    for f in ("cmp_fig4_tip_error.png", "cmp_fig5_currents.png", "cmp_shapes_3d.png"):
        assert (d / f).stat().st_size > 1000
    (d / "rep.yaml").write_text("title: t\ncompare: cmp.h5\nmeasured: meas.h5\n")
    r = run_cli("report", d / "rep.yaml", "-o", d / "report.md")
    assert r.returncode == 0, r.stderr
    md = (d / "report.md").read_text()
    assert "| 3R |" in md and "cmp_fig4_tip_error.png" in md and "sha256" in md
    assert "<table>" in (d / "report.html").read_text()


def test_shape_errors_known_offset(measured):
    from mricath_cli.artifacts import read_shape_set

    ss = read_shape_set(measured / "meas.h5")
    other = read_shape_set(measured / "meas.h5")
    other.positions_mm = other.positions_mm + np.array([0.0, 0.3, 0.4])  # a rigid 0.5 mm offset
    tip, rms, ang = shape_errors(other, ss)
    assert np.allclose(tip, 0.5) and np.allclose(rms, 0.5) and np.allclose(ang, 0.0, atol=1e-6)


@pytest.mark.parametrize("text,expect", [
    (CMP.replace("measured: meas.h5", "measured: missing.h5"), "file not found"),
    (CMP.replace("models:", "modles:"), "unknown key"),
    (CMP.replace("measured: meas.h5", "measured: catheter.yaml"), "not an HDF5 file"),
    ("catheter: catheter.yaml\nmeasured: meas.h5\nmodels: []\n", "models"),
])
def test_compare_bad_config(measured, text, expect):
    d = measured
    (d / "bad.yaml").write_text(text)
    r = run_cli("compare", d / "bad.yaml", "-o", d / "bad.h5")
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (d / "bad.h5").exists()


def test_paper_times_only_for_the_papers_models_on_its_prototype(tmp_path):
    """The paper's solve times label only the paper's models, and only on the paper's prototype."""
    import yaml

    from mricath_cli.config import CompareConfig, parse_config, resolve_paths
    from mricath_cli.physics.catheter import is_paper_prototype
    from mricath_cli.stages.common import build_catheter
    from mricath_cli.stages.compare import paper_times

    models = [{"label": "3R", "model": {"type": "prb", "n": 3}}, {"label": "3R-ish", "model": {"type": "prb", "n": 3}},
              {"label": "6R", "model": {"type": "prb", "n": 5}},
              {"label": "3R* (paper)", "model": {"type": "prb", "params": str(CONFIGS / "prb_3r_star_paper.yaml")}},
              {"label": "9R centred", "model": {"type": "prb", "n": 9, "layout": "centered"}}]

    def times(cath):
        cfg = parse_config(CompareConfig, {"catheter": str(cath), "measured": "m.h5", "models": models}, "t")
        return paper_times(cfg, build_catheter(cfg.catheter)[0])

    assert times(CONFIGS / "catheter.yaml") == {"3R": 0.2093, "3R* (paper)": 0.25}
    other = tmp_path / "other.yaml"
    other.write_text((CONFIGS / "catheter.yaml").read_text().replace("youngs_modulus_mpa: 5.05", "youngs_modulus_mpa: 8"))
    assert not is_paper_prototype(build_catheter(other)[0]) and is_paper_prototype(build_catheter(CONFIGS / "catheter.yaml")[0])
    # a 3-joint PRB on another catheter: no paper figure (the params file's lengths would not fit; use layouts)
    models[:] = [m for m in models if "params" not in m["model"]]
    assert times(other) == {}
    assert not is_paper_prototype(build_catheter(CONFIGS / "examples" / "catheter_two_sets.yaml")[0])
