"""The command line as a user meets it: --version, help, completion, --json summaries, progress, inspect."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli import __version__
from mricath_cli.main import COMMANDS


def test_version_prints_and_exits_0():
    r = run_cli("--version", process=True)  # the interpreter's own start and exit, in a process
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"mricath {__version__}"


@pytest.mark.parametrize("name", [c[0] for c in COMMANDS])
def test_every_command_help_has_an_example_and_no_bool_type(name):
    from typer.testing import CliRunner

    from mricath_cli.main import app

    r = CliRunner().invoke(app, [name, "--help"], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    assert "Example:" in r.output and f"mricath {name} " in r.output
    assert "<bool>" not in r.output


def test_top_level_help_offers_shell_completion():
    from typer.testing import CliRunner

    from mricath_cli.main import app

    r = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "200"})
    assert r.exit_code == 0 and "--install-completion" in r.output and "<bool>" not in r.output
    # typer's own switch: the shell named on the command line, not detected from the parent process (which fails
    # where the tests' parent is no shell, e.g. a backgrounded job with SHELL unset)
    r = run_cli("--show-completion", "bash", env={"_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"})
    assert r.returncode == 0 and "complete" in r.stdout and "mricath" in r.stdout.lower()


@pytest.fixture
def work(tmp_path):
    for f in ("catheter.yaml", "prb_3r_star_paper.yaml"):
        shutil.copy(CONFIGS / f, tmp_path / f)
    (tmp_path / "cur.csv").write_text("time_index,axial_a,side_x_a,side_y_a\n0,0.0,0.0,0.0\n1,0.1,0.02,0.0\n2,-0.1,0.0,0.01\n")
    (tmp_path / "sim.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {currents_csv: cur.csv}\n")
    return tmp_path


def test_simulate_json_summary_on_stdout_human_text_on_stderr(work):
    out = work / "s.h5"
    r = run_cli("simulate", work / "sim.yaml", "-o", out, "--json", env={"MRICATH_PROGRESS": "0"}, process=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)  # stdout is exactly one JSON document
    assert d["stage"] == "simulate" and d["mricath_version"] == __version__
    assert d["artifacts"] == {"shapes": str(out)} and d["n_flagged"] == 0 and d["warnings"] == []
    s = d["summary"]
    assert s["n_cases"] == 3 and s["n_converged"] == 3 and s["model"] == "3R"
    # the same figures as the human summary, which went to stderr
    assert "converged 3/3" in r.stderr and f"max {s['max_tip_deflection_mm']:.3f} mm" in r.stderr
    from mricath_cli.artifacts import read_shape_set

    np.testing.assert_allclose(s["final_tip_position_mm"], read_shape_set(out).tip_position_mm[-1], rtol=1e-12)


def test_json_summary_is_strict_json_and_counts_flagged(work):
    """A non-converged case is counted in n_flagged (what --strict reads); NaN never reaches the JSON."""
    (work / "bad.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {currents_csv: cur.csv}\n"
                                   "solver: {max_iter: 1}\n")
    r = run_cli("simulate", work / "bad.yaml", "-o", work / "b.h5", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    n_bad = 3 - d["summary"]["n_converged"]
    assert n_bad > 0 and d["n_flagged"] == n_bad and "did not converge" in d["warnings"][0]


def test_forced_progress_into_a_file_counts_cases(work):
    (work / "rod.yaml").write_text("catheter: catheter.yaml\nmodel: {type: rod, rod: {segments: 6, steps_per_segment: 2}}\n"
                                   "actuation: {currents_csv: cur.csv}\nsolver: {warm_start: true}\n")
    r = run_cli("simulate", work / "rod.yaml", "-o", work / "r.h5", env={"MRICATH_PROGRESS": "1"})
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.startswith("simulate:")]
    assert lines and lines[-1].startswith("simulate: 3/3 cases (100 %)"), r.stderr
    r = run_cli("simulate", work / "rod.yaml", "-o", work / "r2.h5")  # not a terminal: no bar
    assert r.returncode == 0 and "simulate:" not in r.stderr


def test_bar_logs_every_tenth_and_the_final_count(capsys, monkeypatch):
    from mricath_cli.cli._common import Bar

    monkeypatch.setenv("MRICATH_PROGRESS", "1")
    with Bar("swarm", 200, "particle evaluations") as bar:
        for k in range(1, 201):
            bar.update(k, info=f"best {1.0 / k:.3g}")
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 11 and err[0].startswith("swarm: 1/200 particle evaluations (0 %), best 1,")  # first step, then every 10 %
    assert err[1].startswith("swarm: 20/200 particle evaluations (10 %), best 0.05,")
    assert err[-1].startswith("swarm: 200/200 particle evaluations (100 %), best 0.005")
    monkeypatch.setenv("MRICATH_PROGRESS", "0")
    with Bar("x", 5, "cases") as bar:
        bar.update(5)
    assert capsys.readouterr().err == ""


def test_inspect_json_show_tree_and_check(work):
    out = work / "s.h5"
    assert run_cli("simulate", work / "sim.yaml", "-o", out).returncode == 0
    r = run_cli("inspect", out, "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["kind"] == "shape_set" and d["stage"] == "simulate"
    assert d["datasets"]["positions_mm"] == {"shape": [3, 101, 3], "dtype": "float64", "unit": "mm",
                                             "description": d["datasets"]["positions_mm"]["description"]}
    assert any(k.endswith("cur.csv") for k in d["inputs"])
    r = run_cli("inspect", out, "--show", "currents_a")
    assert r.returncode == 0, r.stderr
    rows = r.stdout.splitlines()
    assert rows[1].split() == ["index", "axial", "side_x", "side_y"]  # column names from the dataset's attribute
    assert [float(x) for x in rows[3].split()[1:]] == [0.1, 0.02, 0.0]
    r = run_cli("inspect", out, "--show", "currents_a", "--json")
    assert json.loads(r.stdout)["values"][2] == [-0.1, 0.0, 0.01]
    r = run_cli("inspect", out, "--tree")
    assert r.returncode == 0 and "├── " in r.stdout and "positions_mm  (3, 101, 3) float64 [mm]" in r.stdout
    r = run_cli("inspect", out, "--check")
    assert r.returncode == 0 and "valid 'shape_set' artifact" in r.stdout
    r = run_cli("inspect", out, "--show", "no/such")
    assert r.returncode == 2 and "no/such" in r.stderr and "Traceback" not in r.stderr


def test_inspect_check_names_the_bad_field(work):
    import h5py

    out = work / "s.h5"
    assert run_cli("simulate", work / "sim.yaml", "-o", out).returncode == 0
    with h5py.File(out, "a") as f:
        del f["s_mm"]
    r = run_cli("inspect", out, "--check")
    assert r.returncode == 2 and "s_mm" in r.stderr and "Traceback" not in r.stderr
