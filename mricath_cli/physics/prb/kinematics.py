"""Pseudo-rigid-body (PRB) model with spherical 3-DOF joints (paper Sec. III-A, III-B).

n spherical joints join n+1 rigid links of lengths r_0..r_n (Σ r = L). Joint i sits
at p_i = (0, 0, r_0 + … + r_{i−1}) in the straight configuration; its rotation is
R(θ_i) = exp(θ̂_i) with θ_i ∈ R³ in exponential coordinates.

Functions are batched: ``lengths`` is ``(B, n+1)``, ``theta`` is ``(B, n, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._series import rodrigues_coeffs
from .._so3 import exp_and_left_jacobian, hat
from ..catheter import Catheter, Sections, Tube

_I3 = np.eye(3)
Lengths = np.ndarray  # (B, n+1) link lengths r_0..r_n in mm
Theta = np.ndarray  # (B, n, 3) joint exponential coordinates in rad
Stiffness = np.ndarray  # (B, n, 3) per-joint (k_bend_x, k_bend_y, k_twist) in N·mm/rad


@dataclass(frozen=True)
class PRBModel:
    """PRB parameters, optionally batched over leading axes.

    ``lengths_mm``: (..., n+1) link lengths r_0..r_n. ``stiffness_nmm_per_rad``:
    (..., n, 3) per joint (bending about body x, bending about body y, twist).
    """

    lengths_mm: np.ndarray
    stiffness_nmm_per_rad: np.ndarray
    name: str = "prb"

    def __post_init__(self):
        lengths = np.asarray(self.lengths_mm, dtype=float)
        n = lengths.shape[-1] - 1
        k = np.asarray(self.stiffness_nmm_per_rad, dtype=float)
        # scalar → all joints and axes; (3,) → (k_bx, k_by, k_tw) for every joint; (n, 3) per joint
        k = np.broadcast_to(k, lengths.shape[:-1] + (n, 3))
        object.__setattr__(self, "lengths_mm", lengths)
        object.__setattr__(self, "stiffness_nmm_per_rad", np.array(k, dtype=float))

    @property
    def n_joints(self) -> int:
        return self.lengths_mm.shape[-1] - 1

    @property
    def total_length_mm(self) -> np.ndarray:
        return self.lengths_mm.sum(axis=-1)

    @property
    def joint_s_mm(self) -> np.ndarray:
        """(..., n) arc length of each joint, z_i = r_0 + … + r_{i−1}."""
        return np.cumsum(self.lengths_mm, axis=-1)[..., :-1]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.lengths_mm.shape[:-1]

    def broadcast(self, batch: int) -> "PRBModel":
        """Flatten/broadcast to a (batch,) leading axis."""
        n = self.n_joints
        if self.lengths_mm.shape == (batch, n + 1) and self.stiffness_nmm_per_rad.shape == (batch, n, 3):
            return self
        nb = self.lengths_mm.size // (n + 1)
        if nb not in (1, batch):
            raise ValueError(f"PRB parameter batch {self.batch_shape} does not broadcast to {batch}")
        lengths = np.broadcast_to(self.lengths_mm.reshape(-1, n + 1), (batch, n + 1))
        k = np.broadcast_to(self.stiffness_nmm_per_rad.reshape(-1, n, 3), (batch, n, 3))
        return PRBModel(np.ascontiguousarray(lengths), np.ascontiguousarray(k), self.name)

    # ---- layouts -------------------------------------------------------------------
    @classmethod
    def uniform(cls, tube: Tube, n: int) -> "PRBModel":
        """The paper's uniform nR model: n+1 equal links l = L/(n+1), k_b = EI/l, k_t = GJ/l."""
        l = tube.length_mm / (n + 1)
        k = np.tile([tube.bending_rigidity_nmm2 / l, tube.bending_rigidity_nmm2 / l, tube.torsional_rigidity_nmm2 / l], (n, 1))
        return cls(np.full(n + 1, l), k, name=f"{n}R")

    @classmethod
    def centered(cls, tube: Tube, n: int) -> "PRBModel":
        """Centred layout: joints at the centres of n equal segments (half-length end links),
        k_b = EI·n/L and k_t = GJ·n/L. Each joint carries exactly the compliance of its segment."""
        L = tube.length_mm
        r = np.full(n + 1, L / n)
        r[0] = r[-1] = L / (2 * n)
        k = np.tile([tube.bending_rigidity_nmm2 * n / L, tube.bending_rigidity_nmm2 * n / L, tube.torsional_rigidity_nmm2 * n / L], (n, 1))
        return cls(r, k, name=f"{n}R-centered")

    @classmethod
    def from_pairs(cls, lengths_mm, k_pairs, name: str = "prb") -> "PRBModel":
        """From the paper's Table II reading: k = [k_b1, k_t1, k_b2, k_t2, …] (bend, twist) per joint."""
        kp = np.asarray(k_pairs, dtype=float).reshape(-1, 2)
        k = np.stack([kp[:, 0], kp[:, 0], kp[:, 1]], axis=-1)
        return cls(np.asarray(lengths_mm, dtype=float), k, name=name)


# ---- layouts of a segmented body ---------------------------------------------------------
def rigid_spans(catheter: Catheter) -> list[tuple[float, float]]:
    """Arc-length intervals [a, b] (mm) of the rigid sections, base to tip (adjacent ones merged)."""
    sec = catheter.sections()
    out: list[tuple[float, float]] = []
    for a, b, r in zip(sec.s0_mm, sec.s1_mm, sec.rigid):
        if r:
            if out and abs(out[-1][1] - a) <= 1e-12 * catheter.length_mm:
                out[-1] = (out[-1][0], float(b))
            else:
                out.append((float(a), float(b)))
    return out


def flex_to_arc(f_mm: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    """Arc length of flexible length f (the flexible material between the base and the point).

    A point at the flexible length where a rigid span begins maps to its proximal end."""
    f = np.asarray(f_mm, float)
    s = f.copy()
    skipped = 0.0
    for a, b in spans:
        s = s + np.where(f > a - skipped, b - a, 0.0)
        skipped += b - a
    return s


def arc_to_flex(s_mm: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    """Flexible length between the base and arc length s (inverse of :func:`flex_to_arc` off the spans)."""
    s = np.asarray(s_mm, float)
    f = s.copy()
    for a, b in spans:
        f = f - np.clip(s - a, 0.0, b - a)
    return f


def _runs(sec: Sections) -> list[tuple[float, float]]:
    """Maximal flexible arc-length intervals."""
    out: list[tuple[float, float]] = []
    for a, b, r in zip(sec.s0_mm, sec.s1_mm, sec.rigid):
        if r:
            continue
        if out and abs(out[-1][1] - a) <= 1e-12 * max(b, 1.0):
            out[-1] = (out[-1][0], float(b))
        else:
            out.append((float(a), float(b)))
    return out


def _apportion(n: int, weights: np.ndarray) -> np.ndarray:
    """n joints over runs of the given lengths: at least one each (n ≥ runs), largest remainders."""
    R = weights.size
    base = np.ones(R, int)
    extra = n - R
    q = extra * weights / weights.sum()
    k = np.floor(q).astype(int)
    rem = extra - k.sum()
    k[np.argsort(-(q - k), kind="stable")[:rem]] += 1
    return base + k


def _joints_from_pieces(sec: Sections, a: np.ndarray, b: np.ndarray, L: float, name: str) -> "PRBModel":
    """Joints at the compliance centroids of the pieces [a_i, b_i], each carrying the piece's compliance:
    k_b = 1 / ∫ ds/EI, k_t = 1 / ∫ ds/GJ, z_i = ∫ s/EI ds / ∫ ds/EI."""
    cb, ct = 1.0 / sec.ei_nmm2, 1.0 / sec.gj_nmm2
    Cb, Ct = sec.integral(cb, a, b), sec.integral(ct, a, b)
    z = sec.first_moment(cb, a, b) / Cb
    r = np.diff(np.concatenate([[0.0], z, [L]]))
    k = np.stack([1.0 / Cb, 1.0 / Cb, 1.0 / Ct], axis=-1)
    return PRBModel(r, k, name=name)


def layout(catheter: Catheter, n: int, kind: str) -> "PRBModel":
    """The ``uniform``, ``centered`` or ``coil_aware`` nR layout of a catheter, joints only in flexible material.

    A uniform tube gives exactly :meth:`PRBModel.uniform` / :meth:`PRBModel.centered`. A segmented
    body: ``centered`` splits every flexible run (between rigid sections) into pieces of equal
    length, the n joints apportioned to the runs by length (at least one each), and puts each
    joint at its piece's compliance centroid with the piece's compliance (so n → ∞ converges to
    the piecewise rod); ``uniform`` spaces the joints evenly in flexible length (n+1 equal
    flexible links, as the paper's nR) and gives each the compliance of the flexible length
    around it. ``coil_aware``: :func:`coil_aware`.
    """
    if kind == "coil_aware":
        return coil_aware(catheter, n)
    if catheter.uniform:
        return PRBModel.uniform(catheter.tube, n) if kind == "uniform" else PRBModel.centered(catheter.tube, n)
    sec = catheter.sections()
    L = catheter.length_mm
    spans = rigid_spans(catheter)
    if kind == "uniform":
        Lf = float(arc_to_flex(L, spans))
        l = Lf / (n + 1)
        f = l * np.arange(1, n + 1)
        a, b = flex_to_arc(f - l / 2, spans), flex_to_arc(f + l / 2, spans)
        m = _joints_from_pieces(sec, a, b, L, f"{n}R")
        # the joint itself sits at its even flexible spacing (the paper's layout), not at the centroid
        z = flex_to_arc(f, spans)
        return PRBModel(np.diff(np.concatenate([[0.0], z, [L]])), m.stiffness_nmm_per_rad, f"{n}R")
    runs = _runs(sec)
    if n < len(runs):
        raise ValueError(f"a centred layout needs at least one joint per flexible run: {len(runs)} runs, n = {n}")
    counts = _apportion(n, np.array([b - a for a, b in runs]))
    edges = [np.linspace(a, b, k + 1) for (a, b), k in zip(runs, counts)]
    a = np.concatenate([e[:-1] for e in edges])
    b = np.concatenate([e[1:] for e in edges])
    return _joints_from_pieces(sec, a, b, L, f"{n}R-centered")


def coil_aware_breaks(catheter: Catheter) -> np.ndarray:
    """Arc lengths (mm, sorted) where a coil-aware layout must have a piece boundary: every coil set's couple
    and weight point (its centre, or the ends of a spread set's span) and every section boundary, strictly
    inside the body."""
    L = catheter.length_mm
    pts = [float(s) for s in catheter.sections().s0_mm[1:]]
    for cs in catheter.coil_sets:
        pts += ([cs.s_mm - cs.length_mm / 2, cs.s_mm + cs.length_mm / 2] if cs.spread and cs.length_mm > 0
                else [float(cs.s_mm)])
    pts = np.unique(np.round(np.asarray(pts, float), 12))
    return pts[(pts > 1e-9 * L) & (pts < L * (1 - 1e-9))]


def _intervals(runs: list[tuple[float, float]], breaks: np.ndarray, n: int) -> list[tuple[float, float]]:
    """The flexible runs split at ``breaks``; while more than n, the shortest adjacent pair of one run is merged
    (a coil set's boundary is dropped where too few joints are left; run ends, at rigid sections, stay)."""
    out: list[list[tuple[float, float]]] = []
    for a, b in runs:
        cut = [a] + [float(x) for x in breaks if a + 1e-9 * b < x < b - 1e-9 * b] + [b]
        out.append(list(zip(cut[:-1], cut[1:])))
    while sum(len(r) for r in out) > n:
        best = None
        for i, r in enumerate(out):
            for j in range(len(r) - 1):
                w = r[j + 1][1] - r[j][0]
                if best is None or w < best[0]:
                    best = (w, i, j)
        if best is None:
            break
        _, i, j = best
        out[i][j:j + 2] = [(out[i][j][0], out[i][j + 1][1])]
    return [iv for r in out for iv in r]


def coil_aware(catheter: Catheter, n: int) -> "PRBModel":
    """The coil-aware centred nR layout: the centred layout with a piece boundary at every coil set and section
    boundary (:func:`coil_aware_breaks`).

    A couple at s_c bends the material [0, s_c]; with a boundary at s_c the joints proximal of it carry exactly
    that compliance, ∫₀^{s_c} ds/EI, and (the joints at their pieces' compliance centroids) the small-deflection
    tip displacement M ∫₀^{s_c} (L − s)/EI ds exactly. A joint whose piece straddles s_c instead lumps up to
    half a piece of material the couple does not bend: an O(1/n) error that changes sign with the joint's side
    of s_c (the centred layout's non-monotonic convergence under coil loads). The flexible runs are split at
    the boundaries into intervals, the n joints apportioned to the intervals by length (at least one each;
    with fewer joints than intervals, the shortest adjacent intervals are merged first) and each interval split
    into equal pieces, every joint at its piece's compliance centroid with its piece's compliance.
    """
    sec = catheter.sections()
    runs = _runs(sec)
    if n < len(runs):
        raise ValueError(f"a coil-aware layout needs at least one joint per flexible run: {len(runs)} runs, n = {n}")
    iv = _intervals(runs, coil_aware_breaks(catheter), n)
    counts = _apportion(n, np.array([b - a for a, b in iv]))
    edges = [np.linspace(a, b, k + 1) for (a, b), k in zip(iv, counts)]
    a = np.concatenate([e[:-1] for e in edges])
    b = np.concatenate([e[1:] for e in edges])
    return _joints_from_pieces(sec, a, b, catheter.length_mm, f"{n}R-coil-aware")


# ---- kinematics kernels ---------------------------------------------------------------
@dataclass
class Chain:
    """Per-joint kinematic quantities of a batch of configurations.

    R_joint (B,n,3,3): exp(θ̂_i). Jl (B,n,3,3): left Jacobians. R_cum (B,n+1,3,3):
    orientation of link j (R_1⋯R_j; R_cum[:,0] = I). P (B,n+1,3): world position of
    the start of link j (P[:,0] = base, P[:,i] = joint i). z (B,n+1): arc length of
    the start of link j. W (B,n,3,3): world angular-velocity basis of joint i,
    R_cum[i−1] J_l(θ_i) (the paper's ω_ix, ω_iy, ω_iz mapped to the world, eq. 5).
    """

    R_joint: np.ndarray
    Jl: np.ndarray
    R_cum: np.ndarray
    P: np.ndarray
    z: np.ndarray
    W: np.ndarray
    coeffs: tuple  # Rodrigues coefficients (A, B, C, B'/φ, C'/φ) of each joint, (B, n) each


def chain(lengths: Lengths, theta: Theta) -> Chain:
    """Product of exponentials along the chain (paper eq. 2), batched.

    e^{ξ̂_i φ_i} is a rotation R_i about the joint point p_i, so the link frames obey
    R_cum[j] = R_cum[j−1] R_j and P[j] = P[j−1] + R_cum[j−1] e_z r_{j−1}.
    """
    B, n = theta.shape[0], theta.shape[1]
    coeffs = rodrigues_coeffs((theta * theta).sum(-1))
    R, Jl = exp_and_left_jacobian(theta, coeffs)
    R_cum = np.empty((B, n + 1, 3, 3))
    P = np.empty((B, n + 1, 3))
    R_cum[:, 0] = _I3
    P[:, 0] = 0.0
    for i in range(1, n + 1):
        P[:, i] = P[:, i - 1] + R_cum[:, i - 1, :, 2] * lengths[:, i - 1, None]
        R_cum[:, i] = R_cum[:, i - 1] @ R[:, i - 1]
    z = np.zeros((B, n + 1))
    np.cumsum(lengths[:, :-1], axis=1, out=z[:, 1:])
    W = R_cum[:, :-1] @ Jl
    return Chain(R, Jl, R_cum, P, z, W, coeffs)


def link_index(z_joints: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Link holding arc length s: j = #{i : z_i ≤ s} (a point at a joint is distal).

    ``z_joints`` (B, n) joint arc lengths, ``s`` (B, S) → (B, S) ints in [0, n].
    """
    return (z_joints[:, None, :] <= s[:, :, None]).sum(axis=-1)


def frames_at(ch: Chain, s: np.ndarray):
    """World positions (B,S,3), rotations (B,S,3,3) and link indices (B,S) at arc lengths s (B,S)."""
    j = link_index(ch.z[:, 1:], s)
    b = np.arange(s.shape[0])[:, None]
    R = ch.R_cum[b, j]
    x = ch.P[b, j] + R[..., :, 2] * (s - ch.z[b, j])[..., None]
    return x, R, j


def forward_kinematics(model: PRBModel, theta: Theta, s_mm) -> tuple[np.ndarray, np.ndarray]:
    """Frames at arc lengths ``s_mm`` by the product of exponentials (eqs. 1–2).

    ``theta`` (B, n, 3) or (n, 3); ``s_mm`` (S,) or (B, S). Returns positions
    (B, S, 3) in mm and rotation matrices (B, S, 3, 3) (body → world).
    """
    theta = np.asarray(theta, dtype=float)
    theta = theta[None] if theta.ndim == 2 else theta
    B = theta.shape[0]
    m = model.broadcast(B)
    s = np.broadcast_to(np.atleast_2d(np.asarray(s_mm, dtype=float)), (B, np.shape(s_mm)[-1] if np.ndim(s_mm) else 1))
    ch = chain(m.lengths_mm, theta)
    x, R, _ = frames_at(ch, s)
    return x, R


def frame_quaternions(model: PRBModel, theta: Theta, s_mm) -> tuple[np.ndarray, np.ndarray]:
    """:func:`forward_kinematics` with the rotations as unit quaternions (w, x, y, z), w ≥ 0, compiled.

    Positions (B, S, 3) in mm and quaternions (B, S, 4), equal to ``forward_kinematics`` followed by
    ``matrix_to_quat`` to round-off (one compiled pass; the calibration objective's hot path).
    """
    from ._kernel import frames_kernel

    theta = np.asarray(theta, dtype=float)
    theta = theta[None] if theta.ndim == 2 else theta
    B = theta.shape[0]
    m = model.broadcast(B)
    s = np.broadcast_to(np.atleast_2d(np.asarray(s_mm, dtype=float)), (B, np.shape(s_mm)[-1] if np.ndim(s_mm) else 1))
    x, q = np.empty(s.shape + (3,)), np.empty(s.shape + (4,))
    frames_kernel(np.ascontiguousarray(m.lengths_mm), np.ascontiguousarray(theta), np.ascontiguousarray(s), x, q)
    return x, q


def body_jacobian(model: PRBModel, theta: Theta, s_mm) -> np.ndarray:
    """Body Jacobian J^b (B, S, 6, 3n) of the frames at ``s_mm`` (paper eqs. 3–6).

    Twist order [v; ω]. Column (i, a) for a joint i proximal of the frame is the body
    twist produced by θ̇_{i,a}: the joint turns everything distal about p_i with world
    angular velocity w = R_cum[i−1] J_l(θ_i) e_a (eq. 5), so
    v_b = Rᵀ (w × (x − P_i)), ω_b = Rᵀ w; equal to Ad⁻¹ ξ_i(θ_i) of eq. (4).
    Columns of distal joints are zero.
    """
    return frames_and_body_jacobian(model, theta, s_mm)[2]


def frames_and_body_jacobian(model: PRBModel, theta: Theta, s_mm, translational_only: bool = False):
    """:func:`forward_kinematics` and :func:`body_jacobian` from one product of exponentials (eqs. 2–6).

    Returns positions (B, S, 3), rotations (B, S, 3, 3) and J^b (B, S, 6, 3n), equal bit for bit to the two
    functions called apart (the same chain, the same operations; the contact solve's hot path).
    ``translational_only``: J^b's rows 0–2 (v_b) only, (B, S, 3, 3n), the same numbers as those rows.
    """
    theta = np.asarray(theta, dtype=float)
    theta = theta[None] if theta.ndim == 2 else theta
    B, n = theta.shape[:2]
    m = model.broadcast(B)
    s = np.broadcast_to(np.atleast_2d(np.asarray(s_mm, dtype=float)), (B, np.shape(s_mm)[-1] if np.ndim(s_mm) else 1))
    ch = chain(m.lengths_mm, theta)
    x, R, j = frames_at(ch, s)
    S = s.shape[1]
    # lever arm from each joint to each frame: (B, S, n, 3)
    r = x[:, :, None, :] - ch.P[:, None, 1:, :]
    Wl = ch.W[:, None]  # (B,1,n,3,3)
    v_w = -hat(r) @ Wl  # w × r = −r̂ w
    Rt = np.swapaxes(R, -1, -2)[:, :, None]  # (B,S,1,3,3)
    v_b = Rt @ v_w
    active = (np.arange(1, n + 1)[None, None, :] <= j[:, :, None])[..., None, None]
    if translational_only:
        return x, R, np.moveaxis(v_b * active, 2, 3).reshape(B, S, 3, 3 * n)
    w_b = Rt @ Wl
    J = np.concatenate([v_b, w_b], axis=-2) * active  # (B,S,n,6,3)
    return x, R, np.moveaxis(J, 2, 3).reshape(B, S, 6, 3 * n)


def joint_torques(model: PRBModel, theta: Theta, s_mm, wrench_body) -> np.ndarray:
    """τ = (J^b)ᵀ F (eq. 7) for body wrenches ``wrench_body`` (B, S, 6) [f; τ] at ``s_mm``.

    Returns (B, 3n): summed over the S frames.
    """
    J = body_jacobian(model, theta, s_mm)
    return np.einsum("bsij,bsi->bj", J, np.asarray(wrench_body, dtype=float).reshape(J.shape[0], J.shape[1], 6))

