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
    :attr:`conservative_cases` is that flag per case (the solvers use it).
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

    @classmethod
    def _dead(cls, s_mm, f_world, f_body, tau_world, tau_body, mu_body, b_field) -> "PackedLoads":
        """Construct loads known to have no follower or world torque (skips the checks of ``__post_init__``)."""
        out = object.__new__(cls)
        out.s_mm, out.f_world, out.f_body, out.tau_world, out.tau_body = s_mm, f_world, f_body, tau_world, tau_body
        out.mu_body, out.b_field, out.follower, out.conservative = mu_body, b_field, False, True
        return out

    @property
    def conservative_cases(self) -> np.ndarray:
        """(B,) True for the cases whose own loads are conservative (see the class docstring)."""
        B = self.s_mm.shape[0]
        nz = lambda a: np.any(a.reshape(B, -1) != 0, axis=1)  # noqa: E731
        return ~(nz(self.f_body) | nz(self.tau_body) | nz(self.tau_world))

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
    layout = _sub_layout(catheter)
    if layout is None:
        return s, f, mu
    idx, w, s_sub = layout
    return np.broadcast_to(s_sub, (batch, idx.size)), f[:, idx] * w, mu[:, idx] * w


def _sub_layout(catheter: Catheter):
    """(set index (K,), share (1, K, 1), arc length (K,)) of every sub-point, or None when no set is spread."""
    if not any(cs.spread and cs.length_mm > 0 for cs in catheter.coil_sets):
        return None
    subs = [cs.sub_points() for cs in catheter.coil_sets]
    idx = np.concatenate([np.full(p.size, i) for i, (p, _) in enumerate(subs)])
    w = np.concatenate([w for _, w in subs])[None, :, None]
    return idx, w, np.concatenate([p for p, _ in subs])


_PACK_CACHE_SIZE = 8


def _pack_currents(catheter: Catheter, batch: int, currents_a, link_lengths_mm, gravity: bool) -> PackedLoads:
    """:func:`pack_loads` for currents only, the same arrays: the load points that do not depend on the
    currents (arc lengths, weights) are packed once per (batch, link lengths) and kept on the catheter
    (immutable), so that a call only computes the coil moments."""
    lengths = None if link_lengths_mm is None else np.asarray(link_lengths_mm, dtype=float)
    key = (batch, gravity) if lengths is None else (batch, gravity, lengths.shape, lengths.tobytes())
    cache = catheter.__dict__.setdefault("_pack_cache", {})
    hit = cache.get(key)
    if hit is None:
        if len(cache) >= _PACK_CACHE_SIZE:
            cache.clear()  # a bounded cache (clear() is atomic, safe from several threads)
        sets, k = [], 0
        for cs in catheter.coil_sets:  # Catheter.coil_moments_body_amm2, with the moment matrices kept
            sets.append((k, k + len(cs.coils), cs.moment_matrix_amm2_per_a.T))
            k += len(cs.coils)
        hit = cache[key] = (_pack(catheter, batch, None, None, lengths, gravity), _sub_layout(catheter), sets)
    tpl, layout, sets = hit
    cur = np.asarray(currents_a, dtype=float)
    if cur.shape != (batch, catheter.n_coils):
        cur = np.broadcast_to(cur, (batch, catheter.n_coils))
    shape = tpl.mu_body.shape
    mu_body = np.zeros(shape)
    if len(sets) == 1 and layout is None:  # one set at one point: the stack of one product
        a, b, mt = sets[0]
        mu_body[:, 0] = cur[..., a:b] @ mt
    else:
        mu = np.stack([cur[..., a:b] @ mt for a, b, mt in sets], axis=-2)
        if layout is not None:
            mu = mu[:, layout[0]] * layout[1]
        mu_body[:, : mu.shape[1]] = mu
    return PackedLoads._dead(tpl.s_mm.copy(), tpl.f_world.copy(), np.zeros(shape), np.zeros(shape), np.zeros(shape),
                             mu_body, tpl.b_field.copy())


def pack_loads(catheter: Catheter, batch: int, currents_a=None, wrenches: WrenchArrays | None = None,
               link_lengths_mm: np.ndarray | None = None, gravity: bool = True) -> PackedLoads:
    """Pack coil moments, gravity (per link, if ``link_lengths_mm`` is given) and wrenches.

    The rod model passes ``link_lengths_mm=None`` and handles distributed weight itself.
    Currents without wrenches take a fast path (:func:`_pack_currents`, the same result).
    """
    if wrenches is None and currents_a is not None and catheter.coil_sets:
        return _pack_currents(catheter, batch, currents_a, link_lengths_mm, gravity)
    return _pack(catheter, batch, currents_a, wrenches, link_lengths_mm, gravity)


def _pack(catheter: Catheter, batch: int, currents_a, wrenches: WrenchArrays | None, link_lengths_mm,
          gravity: bool) -> PackedLoads:
    """The general packing of :func:`pack_loads`."""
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
