"""Metrics and statuses of a force-regulation run (issue 26; docs/control.md says what each certifies).

All on the *true* normal contact force (and the true tip along the matched tangent) over t ≥ ``from_s``; the measured
force (noise, latency) is not the truth. Every check that fails is listed in ``flags``; the status is the first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .force import ForceLoopResult
from .metrics import PLANT_FAILED, SETTLED, TRACKING, UNSTABLE, _rms, correction_growth, settling_time

LOST_CONTACT = "lost contact"
UNSTABLE_CONTACT = "unstable contact"
OVER_FORCE = "force limit"
FORCE_STATUSES = (SETTLED, TRACKING, UNSTABLE, PLANT_FAILED, LOST_CONTACT, UNSTABLE_CONTACT, OVER_FORCE)
FORCE_METRIC_NAMES = ("rms_force_error_n", "max_force_error_n", "final_force_error_n", "settling_time_s",
                      "overshoot_pct", "rms_tangent_error_mm", "max_force_n", "over_limit_steps", "lost_contact_fraction",
                      "unstable_contact_fraction", "current_rms_a", "current_peak_a", "saturated_fraction", "growth")


@dataclass
class ForceMetrics:
    rms_force_error_n: float
    max_force_error_n: float
    final_force_error_n: float
    settling_time_s: float  # first time after which |λ − F*| stays ≤ settle_tol_n (NaN: never)
    overshoot_pct: float  # one held target: the largest excursion of λ past F* along the step, % of the step
    rms_tangent_error_mm: float  # NaN: no tangent matched
    max_force_n: float  # the largest true force over the whole run
    over_limit_steps: int  # steps of the whole run with λ > max_force_n
    lost_contact_fraction: float  # steps in the window with the tip off the surface
    unstable_contact_fraction: float  # steps in the window whose contact state failed the stability check
    current_rms_a: float
    current_peak_a: float
    saturated_fraction: float
    growth: float
    status: str
    reason: str
    flags: list[str] = field(default_factory=list)




def _overshoot(res: ForceLoopResult, w: np.ndarray) -> float:
    if np.unique(res.target_force_n).size != 1 or not np.any(w):
        return float("nan")
    F, f0 = float(res.target_force_n[0]), float(res.force_n[0])
    step = F - f0
    if step == 0:
        return float("nan")
    return float(max(0.0, np.nanmax((res.force_n[w] - f0) / step) - 1.0) * 100.0)


def force_metrics(res: ForceLoopResult, from_s: float, settle_tol_n: float, max_force_n: float,
                  tangent: np.ndarray | None = None, growth_limit: float = 3.0,
                  min_oscillation_a: float = 1e-4) -> ForceMetrics:
    """Metrics over t ≥ ``from_s`` and every flag of the run (module docstring; the force limit over the whole run)."""
    w = res.t_s >= from_s - 1e-12
    err = np.abs(res.force_n - res.target_force_n)
    e, t = err[w], res.t_s[w]
    te = (float("nan") if tangent is None else
          _rms(((res.true_tip_mm - res.target_point_mm) @ np.asarray(tangent, float))[w]))
    pressing = res.target_force_n[w] > 0
    lost = float(np.mean(~res.active[w] & pressing)) if e.size else 0.0
    bad_state = float(np.mean(res.active[w] & ~res.stable[w])) if e.size else 0.0
    over = int(np.sum(res.force_n > max_force_n))
    g, osc = correction_growth(res) if res.command_a.size else (float("nan"), float("nan"))
    sat = float(np.mean(res.saturated)) if res.saturated.size else 0.0
    late_sat = res.saturated.size and np.mean(res.saturated[res.saturated.size // 2:]) > 0.5
    qe = max(1, e.size // 4)
    e2, e4 = _rms(e[qe:2 * qe]), _rms(e[-qe:])
    e_growth = e4 / e2 if e2 > 0 else (1.0 if e4 == 0 else float("inf"))
    ts = settling_time(t, e, settle_tol_n) if e.size else float("nan")
    flags = []
    if not np.all(res.plant_ok[w]) or np.any(res.body_contact[w]):
        flags.append((PLANT_FAILED, f"the plant's contact solve failed at {int((~res.plant_ok[w]).sum())} step(s), "
                                    f"body contact at {int(res.body_contact[w].sum())} (only tip contact is modelled)"))
    if bad_state > 0:
        k = res.active[w] & ~res.stable[w]
        flags.append((UNSTABLE_CONTACT, f"the true contact state fails the stability check at {int(k.sum())} step(s) "
                                        f"(reduced-Hessian eigenvalue down to {np.nanmin(res.min_eig[w][k]):.3g} N·mm/rad)"))
    if lost > 0:
        flags.append((LOST_CONTACT, f"the tip is off the surface at {100 * lost:.3g} % of the steps in the window while a "
                                    "force is demanded"))
    if over:
        flags.append((OVER_FORCE, f"the true force exceeds max_force_n = {max_force_n:g} N at {over} step(s) (up to "
                                  f"{np.nanmax(res.force_n):.4g} N)"))
    if not np.all(np.isfinite(e)):
        flags.append((UNSTABLE, "non-finite force error"))
    elif g > growth_limit and osc > min_oscillation_a and e_growth > growth_limit:
        flags.append((UNSTABLE, f"the feedback correction oscillates with a growing amplitude (×{g:.2f}, the force "
                                f"error RMS ×{e_growth:.2f} from the second to the last quarter)"))
    elif late_sat and e.size and e[-1] > settle_tol_n:
        flags.append((UNSTABLE, "the currents sit at their limit over most of the second half (a saturated loop)"))
    if flags:
        status, reason = flags[0][0], "; ".join(r for _, r in flags)
    elif np.unique(res.target_force_n).size == 1 and np.isfinite(ts):
        status, reason = SETTLED, ""
    else:
        status, reason = TRACKING, ""
    u = res.currents_a[w]
    return ForceMetrics(_rms(e), float(np.max(e)) if e.size else float("nan"), float(e[-1]) if e.size else float("nan"),
                        ts, _overshoot(res, w), te, float(np.nanmax(res.force_n)) if res.force_n.size else float("nan"),
                        over, lost, bad_state, _rms(u), float(np.max(np.abs(u))) if u.size else float("nan"), sat, g,
                        status, reason, [s for s, _ in flags])
