"""The closed loop in time (issue 26): plant steps, frames, latency, noise, controller updates, slew limits.

Order within one step of the simulation clock t_n = n·dt (so that the loop is the textbook discrete loop):

1. the plant advances to t_n under the currents applied over (t_{n−1}, t_n] and gives its true tip x(t_n);
2. if t_n is a frame time (every 1/imaging_rate), the imaging takes y = x(t_n) + noise (seeded Gaussian,
   σ per axis); the frame becomes available at t_n + latency;
3. each frame that has become available updates the controller (error against the target at the frame's time);
4. the currents applied over (t_n, t_{n+1}] move toward the command by at most slew · dt per coil.

With a quasi-static plant without lag, a linear model and latency d frames this is
e_{k+1} = e_k − K e_{k−d}, characteristic z^{d+1} − z^d + K = 0: e_k = (1 − K)^k e_0 for d = 0, and stable for
0 < K < 2 sin(π / (2(2d + 1))) (:func:`.stability.delay_gain_limit`). At every update the loop is also
linearized (:mod:`.stability`): the plant's dx/du by differences, the controller's gain matrix, the spectral radius.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .controller import DLSController
from .plant import Plant
from .shape_noise import ShapeNoise
from .stability import frames_of_delay, spectral_radius


@dataclass(frozen=True)
class Timing:
    duration_s: float
    dt_s: float
    imaging_rate_hz: float
    latency_s: float = 0.0
    slew_a_per_s: float = math.inf

    @property
    def n_steps(self) -> int:
        return int(round(self.duration_s / self.dt_s)) + 1

    @property
    def frame_every(self) -> int:
        """Simulation steps per frame (1/(rate·dt), an integer: checked by the config)."""
        return max(1, int(round(1.0 / (self.imaging_rate_hz * self.dt_s))))

    @property
    def latency_steps(self) -> int:
        return int(round(self.latency_s / self.dt_s))


@dataclass
class LoopResult:
    """Time series of one run. N steps, F frames, U controller updates."""

    t_s: np.ndarray  # (N,)
    target_mm: np.ndarray  # (N, 3)
    true_tip_mm: np.ndarray  # (N, 3)
    currents_a: np.ndarray  # (N, nc) applied over (t_n, t_{n+1}]
    currents_eff_a: np.ndarray  # (N, nc) what the plant saw at t_n (after its lag)
    base_mm: np.ndarray  # (N, 3)
    plant_ok: np.ndarray  # (N,)
    frame_t_s: np.ndarray  # (F,)
    frame_arrival_s: np.ndarray  # (F,)
    measured_mm: np.ndarray  # (F, 3)
    update_t_s: np.ndarray  # (U,)
    command_a: np.ndarray  # (U, nc)
    feedforward_a: np.ndarray  # (U, nc)
    update_error_mm: np.ndarray  # (U, m)
    model_tip_mm: np.ndarray  # (U, 3)
    sigma_min: np.ndarray  # (U,)
    rank: np.ndarray  # (U,)
    broyden_norm: np.ndarray  # (U,)
    model_ok: np.ndarray  # (U,)
    saturated: np.ndarray  # (U,)
    step_time_s: np.ndarray  # (U,) wall time of each controller update (model solve + Jacobian + step)
    spectral_radius: np.ndarray  # (U,) of the loop linearized at the update (NaN: the plant has no dx/du)
    slew_limited: np.ndarray  # (N,) the slew limit held the applied currents back over (t_n, t_{n+1}]
    measured_shape_mm: np.ndarray | None = None  # (F, S, 3) the measured shape (shape_noise given), else None
    shape_s_mm: np.ndarray | None = None  # (S,) its arc lengths


def simulate_loop(plant: Plant, target: Callable[[float], np.ndarray], timing: Timing,
                  controller: DLSController | None = None, open_loop: Callable[[float], np.ndarray] | None = None,
                  noise_mm: float = 0.0, seed: int = 0, linearize: bool = True,
                  shape_noise: ShapeNoise | None = None) -> LoopResult:
    """Run the loop for ``timing.duration_s``: closed (``controller``) or open (``open_loop(t)`` currents).

    ``linearize``: the spectral radius of the loop linearized at every update (the plant's dx/du by differences).
    ``shape_noise``: each frame measures the plant's shape at ``shape_noise.s_mm`` (the last one the tip) with its
    reconstruction-like errors (:mod:`.shape_noise`; on top of ``noise_mm``), and the tip the controller sees is the
    measured shape's last point.
    """
    import time

    if (controller is None) == (open_loop is None):
        raise ValueError("give exactly one of controller or open_loop")
    rng = np.random.default_rng(seed)
    N, every, lat = timing.n_steps, timing.frame_every, timing.latency_steps
    nc = plant.n_coils
    plant.reset()
    if controller is not None:
        controller.reset(0.0)
    t = np.arange(N) * timing.dt_s
    rec = {k: [] for k in ("ft", "fa", "y", "ut", "cmd", "ff", "e", "xm", "smin", "rank", "bn", "mok", "sat", "wall",
                           "rho", "shape")}
    T = every * timing.dt_s
    d = frames_of_delay(lat * timing.dt_s, T)
    tau = getattr(plant, "tau_s", 0.0)
    a_lag = math.exp(-T / tau) if tau > 0 else 0.0
    X, R, Ueff, B = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, nc)), np.empty((N, 3))
    U, ok, slew = np.empty((N, nc)), np.empty(N, bool), np.zeros(N, bool)
    queue: deque = deque()
    u_app = np.zeros(nc) if controller is None else controller.u_cmd.copy()
    if open_loop is not None:
        u_app = np.asarray(open_loop(0.0), float)
    max_du = timing.slew_a_per_s * timing.dt_s
    for n in range(N):
        tn = float(t[n])
        smp = plant.step(tn, timing.dt_s, u_app)
        X[n], Ueff[n], B[n], ok[n] = smp.tip_mm, smp.currents_eff_a, smp.base_mm, smp.ok
        R[n] = target(tn)
        if n % every == 0:
            y = smp.tip_mm
            if shape_noise is not None:
                shp = plant.shape(shape_noise.s_mm) + shape_noise.draw(rng)
                rec["shape"].append(shp)
                y = shp[-1]
            y = y + (rng.normal(0.0, noise_mm, 3) if noise_mm > 0 else 0.0)
            queue.append((n + lat, tn, y, u_app.copy()))
            rec["ft"].append(tn), rec["fa"].append(tn + lat * timing.dt_s), rec["y"].append(y)
        if controller is not None:
            cmd = controller.feedforward_only(tn + timing.dt_s)  # applied over (t_n, t_{n+1}]
            while queue and queue[0][0] <= n:
                _, tf, y, uf = queue.popleft()
                w0 = time.perf_counter()
                up = controller.update(tn + timing.dt_s, target(tf), y, uf)
                rec["wall"].append(time.perf_counter() - w0)
                cmd = up.u_cmd_a
                rec["rho"].append(_linear_radius(plant, controller, up, tn, d, a_lag) if linearize else float("nan"))
                for k, v in (("ut", tn), ("cmd", up.u_cmd_a), ("ff", up.u_ff_a), ("e", up.error_mm),
                             ("xm", up.model_tip_mm), ("smin", up.sigma_min), ("rank", up.rank),
                             ("bn", up.broyden_norm), ("mok", up.model_ok), ("sat", up.saturated)):
                    rec[k].append(v)
        else:
            cmd = np.asarray(open_loop(tn + timing.dt_s), float)
        u_app, slew[n] = slew_step(u_app, cmd, max_du)
        U[n] = u_app
    m = controller.basis.shape[0] if controller is not None else 3
    arr = lambda k, shape: np.asarray(rec[k], float).reshape(shape)  # noqa: E731
    nu = len(rec["ut"])
    return LoopResult(t, R, X, U, Ueff, B, ok, arr("ft", (-1,)), arr("fa", (-1,)), arr("y", (-1, 3)),
                      arr("ut", (-1,)), arr("cmd", (nu, nc)), arr("ff", (nu, nc)), arr("e", (nu, m)),
                      arr("xm", (nu, 3)), arr("smin", (-1,)), np.asarray(rec["rank"], int).reshape(-1),
                      arr("bn", (-1,)), np.asarray(rec["mok"], bool).reshape(-1),
                      np.asarray(rec["sat"], bool).reshape(-1), arr("wall", (-1,)), arr("rho", (-1,)), slew,
                      None if shape_noise is None else arr("shape", (-1, shape_noise.n_points, 3)),
                      None if shape_noise is None else shape_noise.s_mm.copy())


def slew_step(u_app: np.ndarray, cmd, max_du: float) -> tuple[np.ndarray, bool]:
    """The applied currents moved toward ``cmd`` by at most ``max_du`` per coil (inf: at once); (currents, held back?)."""
    if not math.isfinite(max_du):
        return np.asarray(cmd, float).copy(), False
    du = np.asarray(cmd, float) - u_app
    return u_app + np.clip(du, -max_du, max_du), bool(np.any(np.abs(du) > max_du))


def _linear_radius(plant, controller: DLSController, up, t_s: float, d: int, a_lag: float) -> float:
    """The spectral radius of the loop linearized at this update: μ = eig(E J_plant G) (NaN: no plant dx/du)."""
    jac = getattr(plant, "jacobian", None)
    if jac is None or up.gain_matrix is None:
        return float("nan")
    Jp = jac(t_s)
    if Jp is None or not np.all(np.isfinite(Jp)):
        return float("nan")
    mu = np.linalg.eigvals(controller.basis @ Jp @ up.gain_matrix)
    return spectral_radius(mu, controller.options.gain, d, a_lag)
