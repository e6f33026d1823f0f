"""``make control-study``: the closed loop of the prototype over gain × latency × model error (issue 26).

``python -m mricath_cli.studies.control_map configs/control_prototype.yaml -o build/control-study``

For each model-error level e (the true catheter's errors of the config scaled by e: e = 0 is a perfect model), each
latency and each gain, the closed loop runs on the config's plant and disturbances (heartbeat, breathing, noise) and
is scored by its true RMS tracking error and its status (docs/control.md: "unstable" from the loop linearized at the
updates, a growing correction or saturation). The open loop (the feed-forward alone) runs once per error level.
Writes control_study.csv (one row per run), control_study.png (the maps) and control_study.md (a report section).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

GAINS = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.4)
LATENCIES_S = (0.0, 0.1, 0.2, 0.3)
ERROR_LEVELS = (0.0, 1.0, 2.0)
QUICK = ((0.2, 0.5, 1.0), (0.0, 0.2), (0.0, 1.0))


def _errors(cfg, e: float) -> dict:
    """The config's plant errors scaled by ``e`` (relative errors and angles; 0: the nominal catheter)."""
    x = cfg.plant.errors
    rel = lambda v: 1.0 + e * (v - 1.0)  # noqa: E731
    return {"youngs_scale": rel(x.youngs_scale), "shear_scale": rel(x.shear_scale), "length_scale": rel(x.length_scale),
            "diameter_scale": rel(x.diameter_scale), "coil_tilt_rad": e * x.coil_tilt_rad, "b0_scale": rel(x.b0_scale),
            "b0_tilt_rad": e * x.b0_tilt_rad}


def run_study(config: Path, gains=GAINS, latencies=LATENCIES_S, levels=ERROR_LEVELS, duration_s: float = 10.0,
              on_run=None) -> list[dict]:
    """One row per (error level, latency, gain) plus the open loop per level (gain and latency NaN)."""
    from ..config import ControlConfig, load_config
    from ..physics.control import DLSController, loop_metrics, simulate_loop
    from ..stages import control as S

    base, _ = load_config(ControlConfig, Path(config), [f"timing.duration_s={duration_s}"])
    nominal = S.build_catheter(base.catheter)[0]
    _, tip_model, fwd = S.build_model(base, nominal, str(config))
    r, basis, tk, knots, static = S.build_target(base)
    u_ff, _, _ = S.feedforward(base, fwd, basis, tk, knots)
    me, c, ms = base.metrics, base.controller, base.measurement
    rows = []
    for e in levels:
        cfg = base.model_copy(update={"plant": base.plant.model_copy(
            update={"errors": base.plant.errors.model_copy(update=_errors(base, e))})})
        _, plant = S.build_plant(cfg, nominal, str(config))
        ol = simulate_loop(plant, r, S.timing(cfg), open_loop=lambda t: np.clip(u_ff(t), -c.max_current_a, c.max_current_a))
        m = loop_metrics(ol, basis, me.from_s, me.settle_tol_mm, static, me.growth_limit)
        rows.append({"error_level": e, "latency_s": float("nan"), "gain": float("nan"), "loop": "open",
                     "rms_error_mm": m.rms_error_mm, "max_error_mm": m.max_error_mm, "status": m.status,
                     "spectral_radius_max": float("nan"), "spectral_radius_median": float("nan")})
        for lat in latencies:
            tim = S.timing(cfg.model_copy(update={"measurement": ms.model_copy(update={"latency_s": lat})}))
            for g in gains:
                opts = S.controller_options(cfg, g)
                res = simulate_loop(plant, r, tim, controller=DLSController(tip_model, opts, basis, u_ff),
                                    noise_mm=ms.noise_mm, seed=ms.seed)
                m = loop_metrics(res, basis, me.from_s, me.settle_tol_mm, static, me.growth_limit)
                rows.append({"error_level": e, "latency_s": lat, "gain": g, "loop": "closed",
                             "rms_error_mm": m.rms_error_mm, "max_error_mm": m.max_error_mm, "status": m.status,
                             "spectral_radius_max": m.spectral_radius_max,
                             "spectral_radius_median": m.spectral_radius_median})
                if on_run:
                    on_run()
    return rows


def map_figure(rows: list[dict], path: Path, rate_hz: float, tau_s: float = 0.0) -> Path:
    """Per error level: the closed loop's RMS error over gain × latency (red ×: unstable), and the median linearized
    spectral radius with the boundary of a perfect model (μ = 1) with the plant's lag: the root of ρ(K) = 1 of
    (z − 1)(z − a) z^d + K(1 − a) z (without lag the closed form K = 2 sin(π/(2(2d+1))))."""
    import math

    from ..physics.control import frames_of_delay, gain_limit
    from ..reporting.figures import pyplot, save_figure

    plt = pyplot()
    levels = sorted({r["error_level"] for r in rows})
    closed = [r for r in rows if r["loop"] == "closed"]
    gains = sorted({r["gain"] for r in closed})
    lats = sorted({r["latency_s"] for r in closed})
    fig, axes = plt.subplots(2, len(levels), figsize=(4.2 * len(levels), 7), squeeze=False)
    for j, e in enumerate(levels):
        grid = np.full((len(lats), len(gains)), np.nan)
        rho = np.full_like(grid, np.nan)
        bad = np.zeros_like(grid, bool)
        for r in closed:
            if r["error_level"] == e:
                a, b = lats.index(r["latency_s"]), gains.index(r["gain"])
                grid[a, b], rho[a, b], bad[a, b] = r["rms_error_mm"], r["spectral_radius_median"], r["status"] == "unstable"
        op = next(r["rms_error_mm"] for r in rows if r["loop"] == "open" and r["error_level"] == e)
        for i, (data, lab) in enumerate(((np.log10(grid), "log10 RMS error (mm)"), (rho, "median spectral radius"))):
            ax = axes[i, j]
            im = ax.imshow(data, origin="lower", aspect="auto", cmap="viridis",
                           vmin=None if i == 0 else 0.0, vmax=None if i == 0 else 1.5)
            ax.set_xticks(range(len(gains)), [f"{g:g}" for g in gains])  # columns: gains (log-spaced positions)
            ax.set_yticks(range(len(lats)), [f"{1e3 * x:.0f}" for x in lats])
            ax.set_xlabel("gain K")
            ax.set_ylabel("latency (ms)")
            for a in range(len(lats)):
                for b in range(len(gains)):
                    txt = f"{grid[a, b]:.2g}" if i == 0 else f"{rho[a, b]:.2f}"
                    ax.text(b, a, txt, ha="center", va="center", fontsize=6, color="w")
                    if bad[a, b]:
                        ax.plot(b, a, "x", color="red", ms=14, mew=1.2, alpha=0.8)
            if i == 1:
                lag = math.exp(-1.0 / (rate_hz * tau_s)) if tau_s > 0 else 0.0
                kmax = [gain_limit(frames_of_delay(x, 1.0 / rate_hz), lag) for x in lats]
                ax.plot(np.interp(np.log(kmax), np.log(gains), range(len(gains)), left=-0.5, right=len(gains) - 0.5),
                        range(len(lats)), "r--", lw=1.0, label="perfect model (μ = 1) with the lag: ρ = 1")
                ax.legend(fontsize=6, loc="upper right")
            fig.colorbar(im, ax=ax, label=lab)
            ax.set_title(f"model error ×{e:g}" + (f" (open loop {op:.2g} mm)" if i == 0 else ""), fontsize=9)
    fig.suptitle("closed loop of the prototype (× unstable); heartbeat, breathing and noise of the config")
    fig.tight_layout()
    return save_figure(fig, path)


def section_markdown(rows: list[dict], fig: Path, rate_hz: float) -> str:
    """The report section: the best stable gain per error level and latency against the open loop."""
    lines = ["## Closed-loop control study (gain × latency × model error)", "",
             f"Imaging at {rate_hz:g} Hz; a red × in the map marks an unstable loop (docs/control.md). Model error ×0 is the "
             "nominal catheter: the true 10R catheter still differs from the controller's 3R model (structure, lag, "
             "disturbances). Best stable gain per error level and latency:", "",
             "| model error | latency (ms) | best gain | closed RMS (mm) | open RMS (mm) | open/closed | unstable gains |",
             "|---|---|---|---|---|---|---|"]
    for e in sorted({r["error_level"] for r in rows}):
        op = next(r["rms_error_mm"] for r in rows if r["loop"] == "open" and r["error_level"] == e)
        for lat in sorted({r["latency_s"] for r in rows if r["loop"] == "closed"}):
            cl = [r for r in rows if r["loop"] == "closed" and r["error_level"] == e and r["latency_s"] == lat]
            ok = [r for r in cl if r["status"] != "unstable"]
            bad = ", ".join(f"{r['gain']:g}" for r in cl if r["status"] == "unstable") or "none"
            if ok:
                b = min(ok, key=lambda r: r["rms_error_mm"])
                lines.append(f"| ×{e:g} | {1e3 * lat:.0f} | {b['gain']:g} | {b['rms_error_mm']:.3g} | {op:.3g} | "
                             f"{op / b['rms_error_mm']:.3g} | {bad} |")
            else:
                lines.append(f"| ×{e:g} | {1e3 * lat:.0f} | – | – | {op:.3g} | – | {bad} |")
    lines += ["", f"![control study map]({fig.name})", ""]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m mricath_cli.studies.control_map", description=__doc__.splitlines()[0])
    ap.add_argument("config", type=Path)
    ap.add_argument("-o", "--out", type=Path, default=Path("build/control-study"))
    ap.add_argument("--quick", action="store_true", help="3 gains × 2 latencies × 2 error levels")
    a = ap.parse_args(argv)
    from ..config import ControlConfig, load_config
    from ..errors import MricathError

    try:
        cfg, _ = load_config(ControlConfig, a.config, [])
    except MricathError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if cfg.target is None:
        print(f"error: {a.config}: target: the study maps the tip's tracking (a position-mode config, not contact:)",
              file=sys.stderr)
        return 2
    g, l, lv = QUICK if a.quick else (GAINS, LATENCIES_S, ERROR_LEVELS)
    n = len(g) * len(l) * len(lv)
    done = [0]

    def tick():
        done[0] += 1
        if done[0] % max(1, n // 10) == 0 or done[0] == n:
            print(f"control study: {done[0]}/{n} runs", file=sys.stderr, flush=True)

    rows = run_study(a.config, g, l, lv, on_run=tick)
    a.out.mkdir(parents=True, exist_ok=True)
    from ..artifacts import atomic_path

    with atomic_path(a.out / "control_study.csv") as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    fig = map_figure(rows, a.out / "control_study.png", cfg.measurement.imaging_rate_hz, cfg.plant.lag_tau_s)
    md = section_markdown(rows, fig, cfg.measurement.imaging_rate_hz)
    with atomic_path(a.out / "control_study.md") as tmp:
        tmp.write_text(md)
    print(md)
    print(f"wrote {a.out / 'control_study.csv'}, {fig}, {a.out / 'control_study.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
