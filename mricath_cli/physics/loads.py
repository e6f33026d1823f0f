"""External loads: point wrenches, coil-set magnetic moments, gravity with buoyancy.

Every load acts at an arc length. For the batched solvers they are packed as
*load points* (:class:`PackedLoads`), the same layout for the PRB and rod models.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np

from .catheter import Catheter

Frame = Literal["world", "body"]


@dataclass(frozen=True)
class PointWrench:
    """A force (N) and torque (N·mm) at arc length ``s_mm``.

    ``frame='world'``: a dead load, constant in the catheter frame.
    ``frame='body'``: follows the body frame at ``s_mm``.
    """

    s_mm: float
    force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_nmm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: Frame = "world"


@dataclass(frozen=True)
class LoadSet:
    """One load case: a named set of point wrenches applied together."""

    wrenches: tuple[PointWrench, ...] = ()
    name: str = ""
    group: str = ""


@dataclass
class WrenchArrays:
    """A batch of load cases on a shared set of slots (arc length + frame).

    s_mm (W,), world (W,) bool, force_n (B, W, 3), torque_nmm (B, W, 3).
    """

    s_mm: np.ndarray
    world: np.ndarray
    force_n: np.ndarray
    torque_nmm: np.ndarray

    @property
    def batch(self) -> int:
        return self.force_n.shape[0]

    def take(self, idx) -> "WrenchArrays":
        return WrenchArrays(self.s_mm, self.world, self.force_n[idx], self.torque_nmm[idx])


def stack_load_sets(cases: Sequence[LoadSet]) -> WrenchArrays:
    """Pack load cases onto the union of their (s, frame) slots, zero where unused."""
    keys: list[tuple[float, bool]] = []
    for c in cases:
        for w in c.wrenches:
            k = (float(w.s_mm), w.frame == "world")
            if k not in keys:
                keys.append(k)
    B, W = len(cases), len(keys)
    f = np.zeros((B, W, 3))
    t = np.zeros((B, W, 3))
    for b, c in enumerate(cases):
        for w in c.wrenches:
            k = keys.index((float(w.s_mm), w.frame == "world"))
            f[b, k] += w.force_n
            t[b, k] += w.torque_nmm
    s = np.array([k[0] for k in keys], dtype=float)
    world = np.array([k[1] for k in keys], dtype=bool)
    return WrenchArrays(s, world, f, t)


@dataclass
class PackedLoads:
    """Load points for a batch of B cases (the solvers' input).

    Shapes: s_mm (B, L); f_world, f_body, tau_world, tau_body, mu_body (B, L, 3);
    b_field (B, 3) is B0 scaled by 1e-3 so that μ[A·mm²] × b_field gives N·mm.
    ``follower`` is True when any body-following force/torque is non-zero and
    ``conservative`` when the loads derive from a potential (no world-fixed or
    body-following torques, no follower forces): then eq. (8) is a minimization.
    """

    s_mm: np.ndarray
    f_world: np.ndarray
    f_body: np.ndarray
    tau_world: np.ndarray
    tau_body: np.ndarray
    mu_body: np.ndarray
    b_field: np.ndarray
    follower: bool = field(init=False)
    conservative: bool = field(init=False)

    def __post_init__(self):
        self.follower = bool(np.any(self.f_body) or np.any(self.tau_body))
        self.conservative = not (self.follower or np.any(self.tau_world))

    def take(self, idx) -> "PackedLoads":
        return PackedLoads(self.s_mm[idx], self.f_world[idx], self.f_body[idx], self.tau_world[idx],
                           self.tau_body[idx], self.mu_body[idx], self.b_field[idx])

    def scaled(self, factor: np.ndarray) -> "PackedLoads":
        """All loads multiplied by ``factor`` (B,) (load continuation)."""
        f3 = np.asarray(factor, dtype=float)[:, None, None]
        return PackedLoads(self.s_mm, self.f_world * f3, self.f_body * f3, self.tau_world * f3,
                           self.tau_body * f3, self.mu_body * f3, self.b_field)


def gravity_points(catheter: Catheter, link_lengths_mm: np.ndarray):
    """Net weight of each movable link at its centre (exact for a rigid uniform link).

    ``link_lengths_mm`` (B, n+1) → s (B, n), f (B, n, 3) for links 1..n.
    """
    lengths = np.asarray(link_lengths_mm, dtype=float)
    z0 = np.cumsum(lengths, axis=1)[:, :-1]  # start of links 1..n
    if not catheter.uniform:
        # a segmented body: each link's own weight ∫ w ds, at its centre of weight
        sec = catheter.sections()
        z1 = z0 + lengths[:, 1:]
        W = sec.integral(sec.weight_n_per_mm, z0, z1)
        mom = sec.first_moment(sec.weight_n_per_mm, z0, z1)
        s = np.where(W != 0, mom / np.where(W != 0, W, 1.0), 0.5 * (z0 + z1))
        return s, W[..., None] * catheter.gravity_unit
    s = z0 + 0.5 * lengths[:, 1:]
    f = (catheter.weight_per_length_n_per_mm * lengths[:, 1:])[..., None] * catheter.gravity_unit
    return s, f


def coil_points(catheter: Catheter, currents_a: np.ndarray | None, batch: int):
    """Coil-set load points: s (B, m), net weight (B, m, 3) and body moment μ (B, m, 3) in A·mm²."""
    m = len(catheter.coil_sets)
    s = np.broadcast_to(np.array([cs.s_mm for cs in catheter.coil_sets], dtype=float), (batch, m))
    w = np.array([catheter.coil_set_net_weight_n(cs) for cs in catheter.coil_sets], dtype=float)
    f = np.broadcast_to(w[:, None] * catheter.gravity_unit, (batch, m, 3))
    if currents_a is None:
        mu = np.zeros((batch, m, 3))
    else:
        cur = np.broadcast_to(np.asarray(currents_a, dtype=float), (batch, catheter.n_coils))
        mu = catheter.coil_moments_body_amm2(cur)
    return s, f, mu


def coil_sub_points(catheter: Catheter, currents_a: np.ndarray | None, batch: int):
    """:func:`coil_points` with every spread coil set split into its sub-points (:meth:`CoilSet.sub_points`),
    each carrying its share of the set's weight and moment (the PRB's view)."""
    s, f, mu = coil_points(catheter, currents_a, batch)
    if not any(cs.spread and cs.length_mm > 0 for cs in catheter.coil_sets):
        return s, f, mu
    subs = [cs.sub_points() for cs in catheter.coil_sets]
    idx = np.concatenate([np.full(p.size, i) for i, (p, _) in enumerate(subs)])
    w = np.concatenate([w for _, w in subs])[None, :, None]
    s_sub = np.broadcast_to(np.concatenate([p for p, _ in subs]), (batch, idx.size))
    return s_sub, f[:, idx] * w, mu[:, idx] * w


def pack_loads(catheter: Catheter, batch: int, currents_a=None, wrenches: WrenchArrays | None = None,
               link_lengths_mm: np.ndarray | None = None, gravity: bool = True) -> PackedLoads:
    """Pack coil moments, gravity (per link, if ``link_lengths_mm`` is given) and wrenches.

    The rod model passes ``link_lengths_mm=None`` and handles distributed weight itself.
    """
    parts_s, parts_fw, parts_fb, parts_tw, parts_tb, parts_mu = [], [], [], [], [], []

    def add(s, fw=None, fb=None, tw=None, tb=None, mu=None):
        shp = s.shape + (3,)
        z = np.zeros(shp)
        parts_s.append(s)
        for lst, v in ((parts_fw, fw), (parts_fb, fb), (parts_tw, tw), (parts_tb, tb), (parts_mu, mu)):
            lst.append(z if v is None else np.broadcast_to(v, shp))

    if catheter.coil_sets:
        s, f, mu = coil_sub_points(catheter, currents_a, batch)
        add(s, fw=f if gravity else None, mu=mu)
    heavy = (catheter.weight_per_length_n_per_mm != 0.0) if catheter.uniform else \
        (catheter.gravity_on and bool(np.any(catheter.sections().weight_n_per_mm != 0.0)))
    if gravity and link_lengths_mm is not None and heavy:
        s, f = gravity_points(catheter, np.broadcast_to(link_lengths_mm, (batch, np.shape(link_lengths_mm)[-1])))
        add(s, fw=f)
    if wrenches is not None and wrenches.s_mm.size:
        fwr = np.broadcast_to(wrenches.force_n, (batch,) + wrenches.force_n.shape[1:])
        twr = np.broadcast_to(wrenches.torque_nmm, (batch,) + wrenches.torque_nmm.shape[1:])
        wmask = wrenches.world[None, :, None]
        add(np.broadcast_to(wrenches.s_mm, (batch, wrenches.s_mm.size)), fw=fwr * wmask, fb=fwr * ~wmask,
            tw=twr * wmask, tb=twr * ~wmask)
    if not parts_s:
        add(np.zeros((batch, 0)))
    cat = lambda lst: np.ascontiguousarray(np.concatenate(lst, axis=1))  # noqa: E731
    return PackedLoads(cat(parts_s), cat(parts_fw), cat(parts_fb), cat(parts_tw), cat(parts_tb), cat(parts_mu),
                       np.broadcast_to(1e-3 * catheter.b0, (batch, 3)).copy())
