"""Currents for a target contact force (physics/contact/inverse.py): round trips through the forward contact solve."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIGS
from mricath_cli.config import CatheterConfig, load_config
from mricath_cli.physics.contact import Surface, solve_contact
from mricath_cli.physics.contact.inverse import currents_for_contact_force
from mricath_cli.physics.loads import pack_loads
from mricath_cli.physics.prb import PRBModel
from mricath_cli.models.inputs import build_catheter

WALL = Surface("plane", (0.0, 30.0, 0.0), (0.0, -1.0, 0.0))


@pytest.fixture(scope="module")
def cath():
    return build_catheter(load_config(CatheterConfig, CONFIGS / "catheter.yaml", [])[0])[0]


def forward(m, cath, U, surf=WALL):
    B = U.shape[0]
    ld = pack_loads(cath, B, U, None, link_lengths_mm=np.broadcast_to(m.lengths_mm, (B, m.n_joints + 1)))
    return solve_contact(m, ld, surf).contact


@pytest.mark.parametrize("surf", [WALL, Surface("plane", (0.0, 30.0, 0.0), (0.0, -1.0, 0.0), stiffness_n_per_mm=0.01)])
def test_currents_for_a_reachable_force_and_point_replay_to_it(cath, surf):
    """Targets made by the forward model from known currents: the inverse (from zero currents, off the
    surface) finds currents whose forward replay presses with F at p within 1 % (here far better)."""
    m = PRBModel.uniform(cath.tube, 3)
    U = np.array([[0.12, 0.0, 0.0], [0.12, 0.02, 0.0], [0.15, 0.04, 0.01]])
    c = forward(m, cath, U, surf)
    assert c.active.all()
    r = currents_for_contact_force(m, cath, surf, c.contact_point_mm, c.normal_force_n, 0.3)
    assert r.converged.all(), r.reason
    replay = forward(m, cath, r.currents_a, surf)
    assert replay.active.all()
    assert np.allclose(replay.normal_force_n, c.normal_force_n, rtol=1e-2)
    assert np.abs(replay.normal_force_n - c.normal_force_n).max() <= 1e-6 * c.normal_force_n.max()
    assert np.abs(replay.contact_point_mm - c.contact_point_mm).max() <= 1e-6


def test_a_line_of_lesions_at_constant_force(cath):
    """Constant F along a line on the wall (position along z left free): every point presses with F."""
    m = PRBModel.centered(cath.tube, 6)
    F = 0.004
    pts = np.stack([np.linspace(0.0, -6.0, 4), np.full(4, 30.0), np.full(4, 94.0)], 1)
    r = currents_for_contact_force(m, cath, WALL, pts, F, 0.3, free_tangent=(0.0, 0.0, 1.0))
    assert r.converged.all(), r.reason
    replay = forward(m, cath, r.currents_a)
    assert np.allclose(replay.normal_force_n, F, rtol=1e-2) and replay.active.all()
    assert np.allclose(replay.contact_point_mm[:, 0], pts[:, 0], atol=1e-6)


def test_an_unreachable_target_is_reported(cath):
    """Torque ⟂ B0: a force and a full point are one condition too many in general; said so, not hidden."""
    m = PRBModel.uniform(cath.tube, 3)
    r = currents_for_contact_force(m, cath, WALL, [[0.0, 30.0, 80.0]], 0.005, 0.3, max_iter=30, restarts=2)
    assert not r.converged[0] and r.reason[0].startswith("not reached: the nearest equilibrium found presses")
    # the true count of controllable conditions (issue 22 item 8): one set, torque ⟂ B0 → 2 of the 3
    assert "the currents control 2 of the 3 matched conditions" in r.reason[0] and "two controllable" not in r.reason[0]


TILTED = Surface("plane", (0.0, 30.0, 0.0), (0.0, -0.94, -0.34))
CHAMBER = Surface("sphere", (0.0, 0.0, 50.0), radius_mm=58.0, inside=True)


ROD_U = np.array([[0.12, 0.0, 0.0], [0.15, 0.04, 0.01]])  # the known currents of the rod contact tests below
_CHAMBER_GROUP = pytest.mark.xdist_group("rod_chamber")  # the chamber's rod contact solve, made once for both tests


@pytest.fixture(scope="module")
def rod_contact(cath):
    """``solve_rod_contact`` of the prototype under :data:`ROD_U` at 41 arc lengths against a surface, computed once
    per surface in this module (the chamber's serves two tests). Read-only."""
    from mricath_cli.physics.contact import solve_rod_contact

    memo = {}

    def solve(surf):
        key = repr(surf)
        if key not in memo:
            memo[key] = solve_rod_contact(cath, ROD_U, None, np.linspace(0.0, cath.length_mm, 41), surf)
        return memo[key]
    return solve


@pytest.mark.parametrize("surf", [WALL, Surface("plane", (0.0, 30.0, 0.0), (0.0, -1.0, 0.0), stiffness_n_per_mm=0.01),
                                  TILTED, pytest.param(CHAMBER, marks=_CHAMBER_GROUP)])
def test_rod_currents_for_a_force_and_point_replay_through_the_rod_contact_solve(cath, surf, rod_contact):
    """Targets made by the rod's own contact solve from known currents: the rod inverse, started from a 10R
    PRB inverse, finds currents whose replay (the rod contact solve, no force guess) presses with F at p:
    within 1 % as the issue asks, here to 1e-7 relative and 1e-6 mm."""
    from mricath_cli.physics.contact import solve_rod_contact
    from mricath_cli.physics.contact.inverse import rod_currents_for_contact_force

    s = np.linspace(0.0, cath.length_mm, 41)
    c = rod_contact(surf).contact
    assert c.active.all()
    prb = currents_for_contact_force(PRBModel.centered(cath.tube, 10), cath, surf, c.contact_point_mm,
                                     c.normal_force_n, 0.3, restarts=0)  # a surrogate: its own misses are expected
    r = rod_currents_for_contact_force(cath, surf, c.contact_point_mm, c.normal_force_n, 0.3, u_guess=prb.currents_a)
    assert r.converged.all(), r.reason
    assert np.abs(r.currents_a - prb.currents_a).max() > 1e-4  # the PRB's currents were only a start
    replay = solve_rod_contact(cath, r.currents_a, None, s, surf)
    assert replay.converged.all() and replay.contact.active.all()
    assert np.allclose(replay.contact.normal_force_n, c.normal_force_n, rtol=1e-7, atol=0)
    assert np.abs(replay.contact.contact_point_mm - c.contact_point_mm).max() <= 1e-6


def test_rod_inverse_from_zero_currents_and_an_unreachable_point_is_reported(cath):
    """Without a guess the rod inverse still finds a line of lesions at constant F; a full point and a force
    (one condition too many, torque ⟂ B0) ends unconverged with the reason."""
    from mricath_cli.physics.contact.inverse import rod_currents_for_contact_force

    pts = np.array([[0.0, 30.0, 94.0], [-3.0, 30.0, 94.0]])
    r = rod_currents_for_contact_force(cath, WALL, pts, 0.004, 0.3, free_tangent=(0.0, 0.0, 1.0))
    assert r.converged.all(), r.reason
    assert np.allclose(r.normal_force_n, 0.004, rtol=1e-8) and np.allclose(r.tip_mm[:, :2], pts[:, :2], atol=1e-8)
    bad = rod_currents_for_contact_force(cath, WALL, [[0.0, 30.0, 80.0]], 0.005, 0.3, max_iter=15)
    assert not bad.converged[0] and bad.reason[0].startswith("not reached")


@_CHAMBER_GROUP
def test_rod_contact_on_a_chamber_wall_is_a_rod_equilibrium_and_the_prb_limit(cath, rod_contact):
    """Inside a sphere the normal turns with the tip (the secant's bracket does not hold; the vector Newton
    fallback solves it): the tip lies on the wall, the same rod under the dead tip force λν(x_L) has the same
    shape, and a fine centred PRB (160R) presses with the same force to 0.5 % (it converges unevenly: the coils
    fall at different places of the links as n changes; 10R +6 %, 40R −2 %, 160R +0.2 %)."""
    from mricath_cli.physics.contact.contact import _tip_slot
    from mricath_cli.physics.rod import solve_rod

    U = ROD_U
    s = np.linspace(0.0, cath.length_mm, 41)
    r = rod_contact(CHAMBER)
    assert r.converged.all() and r.contact.active.all() and not r.contact.body_contact.any()
    x = r.contact.contact_point_mm
    assert np.abs(CHAMBER.gap(x)).max() <= 1e-9
    f = r.contact.normal_force_n[:, None] * CHAMBER.normal_at(x)
    again = solve_rod(cath, U, _tip_slot(None, 2, cath.length_mm, f), s)
    assert np.abs(again.positions_mm - r.rod.positions_mm).max() <= 1e-7
    prb = forward(PRBModel.centered(cath.tube, 160), cath, U, CHAMBER)
    assert np.allclose(prb.normal_force_n, r.contact.normal_force_n, rtol=5e-3)
