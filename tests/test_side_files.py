"""Issue 22: side files are named from -o and never replace a file the user did not name."""

from __future__ import annotations

import shutil

import pytest

from conftest import CONFIGS, run_cli


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("side")
    for f in ("catheter.yaml", "currents_demo.csv", "calibrate_ci.yaml", "prb_3r_star_paper.yaml"):
        shutil.copy(CONFIGS / f, d / f)
    shutil.copytree(CONFIGS / "loads", d.parent / "loads", dirs_exist_ok=True)
    (d / "sim.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 12, layout: centered}\n"
                                "actuation: {currents_csv: currents_demo.csv}\noutput: {n_samples: 21}\n")
    r = run_cli("simulate", d / "sim.yaml", "-o", d / "meas.h5")
    assert r.returncode == 0, r.stderr
    (d / "cmp.yaml").write_text("catheter: catheter.yaml\nmeasured: meas.h5\nmodels:\n  - {label: 3R, model: {type: prb, n: 3}}\n"
                                "figures: {enabled: false}\n")
    return d


def _one_line_refusal(r, path):
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and str(path) in r.stderr and "--force" in r.stderr, r.stderr


def test_calibrate_never_replaces_the_users_catheter_yaml(work, tmp_path):
    """calibrate -o mycath.h5 beside the user's mycath.yaml: the export is mycath.params.yaml; a foreign
    file at that name is refused before the work (unless --force); calibrate's own export is replaced."""
    d = tmp_path
    shutil.copy(work / "catheter.yaml", d / "mycath.yaml")
    cfg = (CONFIGS / "calibrate_ci.yaml").read_text()
    before = (d / "mycath.yaml").read_bytes()
    foreign = d / "mycath.params.yaml"
    foreign.write_text("notes: mine\n")
    r = run_cli("calibrate", CONFIGS / "calibrate_ci.yaml", "-o", d / "mycath.h5")
    _one_line_refusal(r, foreign)
    assert foreign.read_text() == "notes: mine\n" and not (d / "mycath.h5").exists()
    r = run_cli("calibrate", CONFIGS / "calibrate_ci.yaml", "-o", d / "mycath.h5", "--force")
    assert r.returncode == 0, r.stderr
    assert (d / "mycath.yaml").read_bytes() == before and "lengths_mm" in foreign.read_text()
    r = run_cli("calibrate", CONFIGS / "calibrate_ci.yaml", "-o", d / "mycath.h5")  # its own export: replaced
    assert r.returncode == 0, r.stderr
    assert cfg  # the config itself is untouched by both runs
    assert (CONFIGS / "calibrate_ci.yaml").read_text() == cfg


def test_compare_never_replaces_a_users_csv(work, tmp_path):
    user = tmp_path / "cmp.csv"
    user.write_text("a,b\n1,2\n")
    r = run_cli("compare", work / "cmp.yaml", "-o", tmp_path / "cmp.h5")
    _one_line_refusal(r, user)
    assert user.read_text() == "a,b\n1,2\n" and not (tmp_path / "cmp.h5").exists()
    r = run_cli("compare", work / "cmp.yaml", "-o", tmp_path / "cmp.h5", "--force")
    assert r.returncode == 0, r.stderr
    assert user.read_text().startswith("model,time_index,")
    r = run_cli("compare", work / "cmp.yaml", "-o", tmp_path / "cmp.h5")  # its own table: replaced
    assert r.returncode == 0, r.stderr


def test_report_never_replaces_a_users_html(work, tmp_path):
    (tmp_path / "rep.yaml").write_text(f"title: t\nmeasured: {work / 'meas.h5'}\n")
    other = tmp_path / "other.html"
    other.write_text("<html>mine</html>")
    r = run_cli("report", tmp_path / "rep.yaml", "-o", tmp_path / "other.md")
    _one_line_refusal(r, other)
    assert other.read_text() == "<html>mine</html>" and not (tmp_path / "other.md").exists()
    r = run_cli("report", tmp_path / "rep.yaml", "-o", tmp_path / "other.md", "--force")
    assert r.returncode == 0, r.stderr
    r = run_cli("report", tmp_path / "rep.yaml", "-o", tmp_path / "other.md")  # its own page: replaced
    assert r.returncode == 0, r.stderr
    assert "mricath report" in other.read_text()[:400]


def test_side_file_recognizers_refuse_lookalikes(tmp_path):
    """A file is taken for the stage's own only by its content: near misses and binary files are not."""
    from mricath_cli.cli._side_files import is_compare_csv, is_params_yaml, is_report_html

    cases = {"y1": ("lengths_mm: [1]\nstiffness_nmm_per_rad: [[1, 1, 1]]\nsource: \"mricath calibrate: x\"\n", is_params_yaml, True),
             "y2": ("lengths_mm: [1]\nstiffness_nmm_per_rad: [[1, 1, 1]]\nsource: my own\n", is_params_yaml, False),
             "y3": ("tube: {outer_diameter_mm: 3}\n", is_params_yaml, False),
             "c1": ("model,time_index,tip_error_mm,shape_rms_mm,tip_angle_deg,converged,measured_valid,solve_time_s\n",
                    is_compare_csv, True),
             "c2": ("model,time_index\n", is_compare_csv, False),
             "h1": ('<!doctype html><html><head><meta name="generator" content="mricath report">', is_report_html, True),
             "h2": ("<!doctype html><html><head>mricath report", is_report_html, False)}
    for name, (text, fn, want) in cases.items():
        p = tmp_path / name
        p.write_text(text)
        assert fn(p) is want, name
    b = tmp_path / "bin"
    b.write_bytes(b"\xff\xfe\x00garbage")
    assert not (is_params_yaml(b) or is_compare_csv(b) or is_report_html(b))
