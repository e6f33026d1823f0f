"""``simulate`` with ``contact:`` (issue 12): the contact state in the shape set, checked reads, bad input."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import open_artifact
from mricath_cli.config import SimulateConfig, load_config
from mricath_cli.stages.simulate import run_simulate

WALL = "contact:\n  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}\n"
CURRENTS = "actuation: {currents_a: [[0.05, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.05, 0.0]]}\n"


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "catheter.yaml")
    return tmp_path


def _simulate(work, model: str, contact: str = WALL):
    p = work / "sim.yaml"
    p.write_text(f"catheter: catheter.yaml\nmodel: {model}\n{CURRENTS}{contact}")
    cfg, _ = load_config(SimulateConfig, p, [])
    return run_simulate(cfg, str(p))[0]


def test_contact_state_in_the_shape_set(work):
    rod = _simulate(work, "{type: rod}")
    prb = _simulate(work, "{type: prb, n: 40, layout: centered}")
    for s in (rod, prb):
        assert s.valid_mask().all()
        lam = s.extras["contact/normal_force_n"][0]
        act = s.extras["contact/active"][0]
        gap = s.extras["contact/gap_mm"][0]
        pt = s.extras["contact/point_mm"][0]
        assert act[1:].all() and np.all(lam[1:] > 0)
        assert np.abs(gap[act]).max() <= 1e-9 * 101.35 and np.allclose(pt[act, 1], 30.0, atol=1e-8)
        # the tube (radius 1.59 mm), not its axis, touches: the centreline tip stops 1.59 mm short of the wall
        assert np.allclose(pt, s.tip_position_mm + [0.0, 1.59, 0.0], atol=1e-9)
        assert np.allclose(s.tip_position_mm[act, 1], 30.0 - 1.59, atol=1e-8)
        assert np.allclose(s.extras["contact/normal"][0][act], [0, -1, 0])
        assert np.all(lam[~act] == 0) and np.all(gap[~act] > 0)
        # the tip slides freely along the wall (frictionless): side current moves it in x
        assert abs(pt[2, 0]) > 1.0 and not np.any(s.extras["contact/tangential_force_n"][0])
    both = rod.extras["contact/active"][0] & prb.extras["contact/active"][0]
    fr, fp = rod.extras["contact/normal_force_n"][0][both], prb.extras["contact/normal_force_n"][0][both]
    assert np.abs(fp - fr).max() / fr.max() < 5e-3  # a fine PRB is within 0.5 % of the rod


def test_simulate_cli_writes_checked_contact_datasets_and_flags_body_contact(work):
    # a sphere that the catheter's middle would cross: body contact, flagged invalid with the reason
    (work / "sim.yaml").write_text(
        f"catheter: catheter.yaml\nmodel: {{type: prb, n: 3}}\n{CURRENTS}"
        "contact:\n  surface: {type: sphere, point_mm: [0, 25, 45], radius_mm: 10, inside: false, stiffness_n_per_mm: 0.05}\n")
    out = work / "o.h5"
    r = run_cli("simulate", work / "sim.yaml", "-o", out)
    assert r.returncode == 0, r.stderr
    with open_artifact(out, ("shape_set",)) as art:
        body = art.read("contact/body_contact")
        reason = art.read("flag_reason")
        valid = art.read("valid")
        for name in ("active", "normal_force_n", "tangential_force_n", "normal", "point_mm", "gap_mm",
                     "body_contact_s_mm", "body_penetration_mm"):
            art.read(f"contact/{name}")
    assert body.any()
    for t in np.flatnonzero(body):
        assert not valid[t] and "body contact at s =" in str(reason[t])


@pytest.mark.parametrize("surface, expect", [
    ("{type: plane, point_mm: [0, 30, 0], stiffness_n_per_mm: rigid}", "a plane needs normal"),
    ("{type: sphere, point_mm: [0, 0, 0], radius_mm: 5, stiffness_n_per_mm: rigid}", "needs radius_mm and inside"),
    ("{type: plane, point_mm: [0, 30, 0], normal: [0, 1, 0], stiffness_n_per_mm: rigid}", "base mount (0, 0, 0) must be on the free side"),
    ("{type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: -1}", "stiffness_n_per_mm"),
    ("{type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0]}", "stiffness_n_per_mm"),
])
def test_bad_contact_config_exits_2_naming_the_field(work, surface, expect):
    (work / "sim.yaml").write_text(f"catheter: catheter.yaml\nmodel: {{type: prb, n: 3}}\n{CURRENTS}"
                                   f"contact:\n  surface: {surface}\n")
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5")
    assert r.returncode == 2 and expect in r.stderr and "contact" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not (work / "o.h5").exists()


ACT = """catheter: catheter.yaml
model: {type: prb, n: 3}
path: {csv: line.csv}
contact_force:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
  force_n: 0.004
  free_tangent: [0, 0, 1]
evaluate_models:
  - {type: prb, params: prb.yaml}
"""


def _replay(work, model: str):
    """`simulate` ``model`` against the wall under actuate's currents: (normal forces, contact points)."""
    (work / "sim.yaml").write_text(f"catheter: catheter.yaml\nmodel: {model}\n"
                                   "actuation: {currents_csv: act_currents.csv}\nsolver: {warm_start: false}\n" + WALL)
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "sim.h5")
    assert r.returncode == 0, r.stderr
    with open_artifact(work / "sim.h5", ("shape_set",)) as art:
        return art.read("contact/normal_force_n"), art.read("contact/point_mm")


def test_actuate_contact_force_replayed_through_simulate_gives_the_force(work):
    """Currents from `actuate` (contact_force target) replayed by `simulate` press with F within 1 %."""
    shutil.copy(CONFIGS / "prb_3r_star_paper.yaml", work / "prb.yaml")
    (work / "line.csv").write_text("x_mm,y_mm,z_mm\n0,30,94\n-2,30,94\n-4,30,94\n")
    (work / "act.yaml").write_text(ACT)
    r = run_cli("actuate", work / "act.yaml", "-o", work / "act.h5")
    assert r.returncode == 0, r.stderr
    assert "reached 3/3" in r.stdout and "contact force: target 0.004 N" in r.stdout
    assert (work / "act_contact_force.png").exists()
    from mricath_cli.artifacts import read_actuate

    a = read_actuate(work / "act.h5")
    assert np.allclose(a.contact_force_n, 0.004, rtol=1e-6) and np.allclose(a.replay_force_n, 0.004, rtol=1e-6)
    assert a.eval_contact_force_n.shape == (1, 3) and np.all(a.eval_contact_force_n > 0)
    f, x = _replay(work, "{type: prb, n: 3}")
    assert np.all(np.abs(f - 0.004) <= 0.01 * 0.004)
    assert np.allclose(x[:, 0], [0.0, -2.0, -4.0], atol=1e-6)


def test_actuate_contact_force_with_the_rod_replayed_through_simulate_gives_the_force(work):
    """The rod inverted for 4 mN along a line on the wall (from a 10R surrogate): the currents, replayed by
    `simulate` with the rod against the wall (its own contact solve, from no force guess), press with F
    within 1 % (here to 1e-8) at the path's points; the evaluated 3R misses F by several %."""
    (work / "line.csv").write_text("x_mm,y_mm,z_mm\n0,30,94\n-3,30,94\n")
    (work / "act.yaml").write_text(ACT.replace("model: {type: prb, n: 3}", "model: {type: rod}")
                                   .replace("{type: prb, params: prb.yaml}", "{type: prb, n: 3}"))
    r = run_cli("actuate", work / "act.yaml", "-o", work / "act.h5")
    assert r.returncode == 0, r.stderr
    assert "reached 2/2" in r.stdout and "contact force: target 0.004 N; rod" in r.stdout
    from mricath_cli.artifacts import read_actuate

    a = read_actuate(work / "act.h5")
    assert a.model == "rod" and a.surrogate == "10R-centered" and a.surrogate_currents_a.shape == (2, 3)
    assert np.abs(a.currents_a - a.surrogate_currents_a).max() > 1e-4  # the rod corrected the PRB's currents
    assert np.allclose(a.contact_force_n, 0.004, rtol=1e-8) and np.allclose(a.replay_force_n, 0.004, rtol=1e-8)
    assert np.all(np.abs(a.eval_contact_force_n[0] - 0.004) > 0.01 * 0.004)
    f, x = _replay(work, "{type: rod}")
    assert np.all(np.abs(f - 0.004) <= 1e-8 * 0.004)
    assert np.allclose(x[:, :2], [[0.0, 30.0], [-3.0, 30.0]], atol=1e-7)


@pytest.mark.parametrize("edit, expect", [
    (("0,30,94", "0,29,94"), "off the contact surface"),
    (("model: {type: prb, n: 3}", "model: {type: rod}\nsolver: {surrogate: {type: rod}}"), "the surrogate must be a PRB"),
    (("model: {type: prb, n: 3}", "model: {type: prb, n: 3}\nsolver: {initial_currents_a: [0.1, 0]}"),
     "solver.initial_currents_a"),
])
def test_actuate_contact_force_bad_input(work, edit, expect):
    shutil.copy(CONFIGS / "prb_3r_star_paper.yaml", work / "prb.yaml")
    csv = "x_mm,y_mm,z_mm\n0,30,94\n-2,30,94\n"
    text = ACT
    if edit[0] in csv:
        csv = csv.replace(*edit)
    else:
        text = text.replace(*edit)
    (work / "line.csv").write_text(csv)
    (work / "act.yaml").write_text(text)
    r = run_cli("actuate", work / "act.yaml", "-o", work / "act.h5")
    assert r.returncode == 2 and expect in r.stderr, r.stderr
    assert not (work / "act.h5").exists()


def test_compare_reports_contact_force_error_against_the_rod(work):
    """`compare` with contact: every model against a rod simulated with the same wall; forces and errors."""
    shutil.copy(CONFIGS / "prb_3r_star_paper.yaml", work / "prb.yaml")
    (work / "rod.yaml").write_text(f"catheter: catheter.yaml\nmodel: {{type: rod}}\n{CURRENTS}{WALL}")
    assert run_cli("simulate", work / "rod.yaml", "-o", work / "rod.h5").returncode == 0
    (work / "cmp.yaml").write_text(
        "catheter: catheter.yaml\nmeasured: rod.h5\nfigures: {enabled: false}\n" + WALL +
        "models:\n  - {label: 3R, model: {type: prb, n: 3}}\n  - {label: 3R*, model: {type: prb, params: prb.yaml}}\n"
        "  - {label: 40R, model: {type: prb, n: 40, layout: centered}}\n")
    r = run_cli("compare", work / "cmp.yaml", "-o", work / "cmp.h5", "--json")
    assert r.returncode == 0, r.stderr
    import json

    rows = {m["model"]: m for m in json.loads(r.stdout)["summary"]["models"]}
    err = {k: rows[k]["max_contact_force_error_n"] for k in rows}
    assert err["40R"] < 0.01 * 0.00823 and err["40R"] < err["3R"] and err["40R"] < err["3R*"]
    with open_artifact(work / "cmp.h5", ("compare",)) as art:
        f = art.read("models/2/contact_force_n")
        e = art.read("summary/max_contact_force_error_n")
    assert f.shape == (3,) and np.all(f[1:] > 0) and e[2] == pytest.approx(err["40R"])


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_contact_holds_the_catheter_against_the_wall_at_the_target_force(tmp_path):
    """make contact: 3R finds the currents for 4 mN along a line on the wall; the rod and 3R* are simulated
    under them against the wall, and compare gives every model's contact-force error against the rod."""
    import sys
    from pathlib import Path

    from conftest import make_here  # Make's commands for the target, the mricath ones in this process
    from mricath_cli.artifacts import read_actuate, read_compare_summary

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "cx"
    # -o: the venv's stamp is never remade here (the setup recipe's pip install would re-point a shared editable install)
    r = make_here("contact", "-o", ".venv/.installed", f"CXOUT={out}", f"BIN={Path(sys.executable).parent}", cwd=root)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    a = read_actuate(out / "actuate.h5")
    assert a.reached.all() and np.allclose(a.replay_force_n, 0.004, rtol=1e-2)
    assert a.eval_labels[-1] == "rod" and np.all(a.eval_contact_force_n > 0)
    rows = {x["model"]: x for x in read_compare_summary(out / "compare.h5")}
    assert rows["10R"]["max_contact_force_error_n"] < rows["3R"]["max_contact_force_error_n"]
    assert (out / "compare_contact_shapes.png").exists() and (out / "actuate_contact_force.png").exists()
    rod = read_actuate(out / "actuate_rod.h5")  # the rod inverted; the PRB models under its currents
    assert rod.model == "rod" and rod.reached.all() and np.allclose(rod.replay_force_n, 0.004, rtol=1e-8)
    err = np.nanmax(np.abs(rod.eval_contact_force_n - 0.004), axis=1)
    assert rod.eval_labels[-1] == "10R-centered" and err[-1] < err[0] and err[-1] < 0.02 * 0.004
    assert (out / "actuate_rod_contact_force.png").exists() and (out / "actuate_rod_fig3_currents.png").exists()


def test_simulate_with_friction_sticks_then_slips_along_the_trajectory(work):
    """A trajectory pressing on the wall and then sliding along it: with μ the tip sticks at the first contact
    point while the tangential demand is inside the cone, then slips on the cone; μ = 0 slides freely."""
    rows = "[[0.12, 0.0, 0.0], [0.12, 0.002, 0.0], [0.12, 0.004, 0.0], [0.12, 0.03, 0.0], [0.12, 0.06, 0.0]]"
    surf = "{type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}"
    out = {}
    for mu in (0.0, 0.3):
        p = work / "sim.yaml"
        p.write_text(f"catheter: catheter.yaml\nmodel: {{type: prb, n: 6}}\nactuation: {{currents_a: {rows}}}\n"
                     f"contact: {{surface: {surf}, friction_coefficient: {mu}}}\n")
        cfg, _ = load_config(SimulateConfig, p, [])
        out[mu] = run_simulate(cfg, str(p))[0]
    fr = out[0.3].extras
    modes = list(fr["contact/mode"][0])
    assert modes[0] == "slip" and "stick" in modes[1:3] and modes[-1] == "slip", modes
    ft = fr["contact/tangential_force_n"][0]
    lam = fr["contact/normal_force_n"][0]
    ratio = np.linalg.norm(ft, axis=1) / lam
    assert np.all(ratio <= 0.3 * (1 + 1e-9)) and ratio[-1] == pytest.approx(0.3, rel=1e-9)
    stick = [i for i, m in enumerate(modes) if m == "stick"]
    assert np.allclose(fr["contact/point_mm"][0][stick], fr["contact/point_mm"][0][stick[0] - 1], atol=1e-9)
    # friction holds the tip back: it slides less far along x than without friction
    x0, x3 = out[0.0].tip_position_mm[-1, 0], out[0.3].tip_position_mm[-1, 0]
    assert abs(x3) < abs(x0)
    assert not np.any(out[0.0].extras["contact/tangential_force_n"][0])


def test_rod_simulate_with_friction_sticks_then_slips_like_the_prb(work):
    """The trajectory above with the rod: the same stick/slip sequence as a 10R PRB, the tip stuck at its first
    contact point, the ratio on the cone when slipping, and the rod's forces near the 10R's (a few %)."""
    rows = "[[0.12, 0.0, 0.0], [0.12, 0.002, 0.0], [0.12, 0.004, 0.0], [0.12, 0.03, 0.0], [0.12, 0.06, 0.0]]"
    surf = "{type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}"
    out = {}
    for model in ("{type: rod}", "{type: prb, n: 10, layout: centered}"):
        p = work / "sim.yaml"
        p.write_text(f"catheter: catheter.yaml\nmodel: {model}\nactuation: {{currents_a: {rows}}}\n"
                     f"contact: {{surface: {surf}, friction_coefficient: 0.3}}\n")
        cfg, _ = load_config(SimulateConfig, p, [])
        out[model[7:10]] = run_simulate(cfg, str(p))[0]
    rod, prb = out["rod"].extras, out["prb"].extras
    assert out["rod"].valid_mask().all()
    modes = list(rod["contact/mode"][0])
    assert modes == list(prb["contact/mode"][0]) and "stick" in modes and modes[-1] == "slip", modes
    lam, ft = rod["contact/normal_force_n"][0], rod["contact/tangential_force_n"][0]
    ratio = np.linalg.norm(ft, axis=1) / lam
    assert np.all(ratio <= 0.3 * (1 + 1e-9)) and ratio[-1] == pytest.approx(0.3, rel=1e-9)
    stick = [i for i, m in enumerate(modes) if m == "stick"]
    assert np.allclose(rod["contact/point_mm"][0][stick], rod["contact/point_mm"][0][stick[0] - 1], atol=1e-7)
    assert np.allclose(out["rod"].tip_position_mm[stick] + [0.0, 1.59, 0.0], rod["contact/point_mm"][0][stick], atol=1e-7)
    assert np.allclose(lam, prb["contact/normal_force_n"][0], rtol=0.05)


@pytest.mark.parametrize("model, stiff, expect", [
    ("{type: rod}", "0.05", "friction is modelled on a rigid surface only"),
    ("{type: prb, n: 3}", "0.05", "friction is modelled on a rigid surface only"),
])
def test_friction_where_it_is_not_modelled_is_refused(work, model, stiff, expect):
    (work / "sim.yaml").write_text(
        f"catheter: catheter.yaml\nmodel: {model}\n{CURRENTS}contact:\n  surface: {{type: plane, point_mm: [0, 30, 0], "
        f"normal: [0, -1, 0], stiffness_n_per_mm: {stiff}}}\n  friction_coefficient: 0.3\n")
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5")
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, r.stderr
