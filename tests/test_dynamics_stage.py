"""``mricath simulate`` with ``dynamics:`` (issue 25): the time series artifact (checked reader), its figures and
summary, and the input checks (bad configs and CSVs exit 2 naming the file and the field)."""

import h5py
import numpy as np
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli import api
from mricath_cli.artifacts import read_dynamics
from mricath_cli.errors import ArtifactError, InputError
from mricath_cli.physics.dynamics import DynamicPRB, Hydrodynamics, modal_analysis
from mricath_cli.physics.prb import layout, solve_cases

FLUID = {"added_mass_coefficient": 1.0, "drag_coefficient": 1.2, "linear_drag_ns_per_mm2": 0.0,
         "kelvin_voigt_time_s": 0.002, "rotary_inertia": True}


def _config(**dyn):
    d = {"t_end_s": 0.3, "dt_s": 0.005, "method": "sdirk2", "start_at_equilibrium": False, "fluid": dict(FLUID),
         "currents": {"step": {"time_s": 0.02, "before_a": [0, 0, 0], "after_a": [0.05, 0.0, 0.0]}}}
    d.update(dyn)
    return {"catheter": str(CONFIGS / "catheter.yaml"), "model": {"type": "prb", "n": 4, "layout": "coil_aware"},
            "output": {"n_samples": 11}, "dynamics": d}


_GROUP = pytest.mark.xdist_group("dynamics_stage")  # the run below, made once for both its readers


@pytest.fixture(scope="module")
def dyn_run(tmp_path_factory):
    """``simulate`` with the default dynamics config of this module: (artifact path, the stage run). Read-only."""
    d = tmp_path_factory.mktemp("dyn")
    return d / "dyn.h5", api.simulate(_config(), d / "dyn.h5", base_dir=d)


@_GROUP
def test_dynamic_simulate_writes_a_checked_time_series(dyn_run, catheter):
    out, run = dyn_run
    s = read_dynamics(out)
    assert s.shapes.n_cases == 61 and np.allclose(s.time_s, np.arange(61) * 0.005)
    assert np.allclose(s.shapes.positions_mm[0, -1], [0, 0, catheter.length_mm])  # straight at t = 0
    assert np.all(np.isfinite(s.data["dynamics/kinetic_energy_nmm"]))
    for name in ("tip", "step", "spectrum"):
        assert (out.parent / f"dyn_{name}.png").stat().st_size > 1000
    # the modes in the artifact are those of the physics layer about the last currents' equilibrium
    m = layout(catheter, 4, "coil_aware")
    I = np.array([0.05, 0.0, 0.0])
    eq = solve_cases(m, catheter, currents_a=I[None])
    md = modal_analysis(DynamicPRB(m, catheter, Hydrodynamics(**FLUID)), eq.theta[0], I)
    assert np.allclose(s.modes("final")["natural_hz"], md.natural_hz, rtol=1e-10)
    assert 0 < s.data["step_response/overshoot"] < 1
    assert run.summary.figures["modes_hz"][0] == pytest.approx(md.natural_hz[0])
    assert any("Hz" in line for line in run.summary.lines)


@_GROUP
def test_a_corrupt_time_series_is_refused(tmp_path, dyn_run):
    import shutil

    out = tmp_path / "dyn.h5"
    shutil.copy(dyn_run[0], out)  # a good time series (the run above), read back before it is corrupted
    read_dynamics(out)
    with h5py.File(out, "a") as f:
        f["dynamics/time_s"][3] = np.nan
    with pytest.raises(ArtifactError, match="dynamics/time_s"):
        read_dynamics(out)


@pytest.mark.parametrize("change, field", [
    ({"model": {"type": "rod"}}, "model.type"),
    ({"contact": {"surface": {"type": "plane", "point_mm": [0, 0, 90], "normal": [0, 0, -1], "stiffness_n_per_mm": 0.1}}},
     "dynamics.contact"),  # contact in time needs its damping (tests/test_dynamics_contact.py)
    ({"actuation": {"currents_a": [[0, 0, 0]]}}, "actuation"),
])
def test_dynamics_refuses_what_it_cannot_do(tmp_path, change, field):
    cfg = _config()
    cfg.update(change)
    with pytest.raises(InputError, match=field):
        api.simulate(cfg, tmp_path / "x.h5", base_dir=tmp_path)
    assert not (tmp_path / "x.h5").exists()


def test_bad_currents_tables_exit_2_naming_the_file_and_field(tmp_path):
    import yaml

    csv = tmp_path / "cur.csv"
    csv.write_text("time_s,axial_a,side_x_a,side_y_a\n0,0,0,0\n0.1,0.05,0,0\n")  # ends before t_end
    cfg = tmp_path / "dyn.yaml"
    cfg.write_text(yaml.safe_dump(_config(currents={"csv": str(csv)})))
    r = run_cli("simulate", cfg, "-o", tmp_path / "x.h5")
    assert r.returncode == 2 and "cur.csv" in r.stderr and "time_s" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    csv.write_text("time_s,axial_a,side_x_a,side_y_a\n0,0,0,0\n0.2,0.05,0,0\n0.1,0,0,0\n0.4,0,0,0\n")
    with pytest.raises(InputError, match="increase strictly"):
        api.simulate(_config(currents={"csv": str(csv)}), tmp_path / "x.h5", base_dir=tmp_path)
    with pytest.raises(InputError, match="drag_coefficient"):
        api.simulate(_config(fluid={k: v for k, v in FLUID.items() if k != "drag_coefficient"}), tmp_path / "x.h5",
                     base_dir=tmp_path)
    with pytest.raises(InputError, match="after_a"):
        api.simulate(_config(currents={"step": {"time_s": 0.0, "before_a": [0, 0, 0], "after_a": [0.1]}}),
                     tmp_path / "x.h5", base_dir=tmp_path)
    assert not (tmp_path / "x.h5").exists()


def test_report_shows_the_modes_the_step_response_and_the_settling_time(tmp_path):
    out = tmp_path / "dyn.h5"
    api.simulate(_config(t_end_s=3.0, dt_s=0.005, fluid={**FLUID, "kelvin_voigt_time_s": 0.03}), out, base_dir=tmp_path)
    s = read_dynamics(out)
    api.report({"title": "t", "dynamics": str(out)}, tmp_path / "report.md", base_dir=tmp_path)
    text = (tmp_path / "report.md").read_text()
    for k in range(3):
        assert f"| {k + 1} | {s.modes('final')['natural_hz'][k]:.4g} |" in text
    settle = float(s.data["step_response/settling_time_s"])
    assert np.isfinite(settle) and f"settling time (2 % band) {settle:.4g} s" in text
    assert "dyn_step.png" in text and "dyn_spectrum.png" in text


def test_a_unit_slip_in_the_step_is_named(tmp_path):
    with pytest.raises(InputError, match="dt_s.*ms"):
        api.simulate(_config(t_end_s=5.0, dt_s=2.0), tmp_path / "x.h5", base_dir=tmp_path)
    with pytest.raises(InputError, match="after_a.*mA"):
        api.simulate(_config(currents={"step": {"time_s": 0.0, "before_a": [0, 0, 0], "after_a": [50.0, 0, 0]}}),
                     tmp_path / "x.h5", base_dir=tmp_path)
