"""Issue 22: side files are named from -o and never replace a file the user did not name."""

from __future__ import annotations

import shutil

import pytest

from conftest import CONFIGS, run_cli, simulated_measurement


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("side")
    simulated_measurement(d)
    (d / "cmp.yaml").write_text("catheter: catheter.yaml\nmeasured: meas.h5\nmodels:\n  - {label: 3R, model: {type: prb, n: 3}}\n"
                                "figures: {enabled: false}\n")
    return d


def _clobber_cycle(args: list, foreign, text: str, output) -> None:
    """A foreign file at a side file's path: refused in one line before the work (no output), replaced
    with --force, and the stage's own file replaced on the next run without it."""
    foreign.write_text(text)
    r = run_cli(*args)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and str(foreign) in r.stderr and "--force" in r.stderr, r.stderr
    assert foreign.read_text() == text and not output.exists()
    for extra in (["--force"], []):
        r = run_cli(*args, *extra)
        assert r.returncode == 0, r.stderr


def test_calibrate_never_replaces_the_users_catheter_yaml(tmp_path):
    """calibrate -o mycath.h5 beside the user's mycath.yaml: the export is mycath.params.yaml."""
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "mycath.yaml")
    before = (tmp_path / "mycath.yaml").read_bytes()
    _clobber_cycle(["calibrate", CONFIGS / "calibrate_ci.yaml", "-o", tmp_path / "mycath.h5"],
                   tmp_path / "mycath.params.yaml", "notes: mine\n", tmp_path / "mycath.h5")
    assert (tmp_path / "mycath.yaml").read_bytes() == before and "lengths_mm" in (tmp_path / "mycath.params.yaml").read_text()


def test_compare_never_replaces_a_users_csv(work, tmp_path):
    _clobber_cycle(["compare", work / "cmp.yaml", "-o", tmp_path / "cmp.h5"], tmp_path / "cmp.csv", "a,b\n1,2\n",
                   tmp_path / "cmp.h5")
    assert (tmp_path / "cmp.csv").read_text().startswith("model,time_index,")


def test_report_never_replaces_a_users_html(work, tmp_path):
    (tmp_path / "rep.yaml").write_text(f"title: t\nmeasured: {work / 'meas.h5'}\n")
    _clobber_cycle(["report", tmp_path / "rep.yaml", "-o", tmp_path / "other.md"], tmp_path / "other.html",
                   "<html>mine</html>", tmp_path / "other.md")
    assert "mricath report" in (tmp_path / "other.html").read_text()[:400]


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
