"""Coverage of identify's 95 % intervals over seeded noisy repetitions (slow: ``make identify-coverage``).

The prototype perturbed as in the recovery test (E ×1.03, G ×0.96, side_x axis tilted 2°, B0 tilted 1°,
a 0.5 mm base offset), 6 frames of the sample currents, Gaussian noise of 0.03 mm on every coordinate,
a fresh seed per repetition; every fit starts from the nominal catheter. Each parameter's interval
must cover its truth in 85–100 % of the repetitions. Runs only with MRICATH_SLOW=1 (about 3 min).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from _identify_data import clean_shapes, nominal, perturbed, sample_currents, write_measured
from test_identify import RECOVERY_FREE, _cfg, _row

pytestmark = pytest.mark.skipif(os.environ.get("MRICATH_SLOW") != "1", reason="slow: make identify-coverage")


def test_interval_coverage_over_seeded_repetitions(tmp_path):
    from mricath_cli.stages.identify import run_identify

    reps = int(os.environ.get("MRICATH_COVERAGE_REPS", "40"))
    cat = nominal()
    truth = {"E_mpa": 1.03 * cat.tube.youngs_modulus_mpa, "G_mpa": 0.96 * cat.tube.shear_modulus_mpa,
             "tilt_side_x_a_deg": 0.0, "tilt_side_x_b_deg": -2.0, "b0_tilt_a_deg": 1.0, "b0_tilt_b_deg": 0.0,
             "base_x_mm": 0.5, "base_y_mm": 0.0, "base_z_mm": 0.0}
    I = sample_currents(6)
    s, sol = clean_shapes(perturbed(1.03, 0.96, 2.0, 1.0), I)
    hits = {n: 0 for n in truth}
    for k in range(reps):
        p = write_measured(tmp_path / f"m{k}.h5", s, sol, I, offset_mm=(0.5, 0.0, 0.0), noise_mm=0.03, seed=1000 + k)
        res = run_identify(_cfg(p, RECOVERY_FREE, fit={"points": 6}))
        assert not res.failed
        for n, tv in truth.items():
            _, (lo, hi), _ = _row(res, n)
            hits[n] += bool(lo <= tv <= hi)
        p.unlink()
    cover = {n: h / reps for n, h in hits.items()}
    print(f"\ncoverage of the 95 % intervals over {reps} repetitions:")
    for n, c in cover.items():
        print(f"  {n:20s} {100 * c:5.1f} %")
    print(f"  {'all parameters':20s} {100 * np.mean(list(cover.values())):5.1f} %")
    assert all(0.85 <= c <= 1.0 for c in cover.values()), cover
