"""``mricath identify``: physical parameters of the rod model from a measured shape set.

Weighted nonlinear least squares (``scipy.optimize.least_squares``, trust-region
reflective with bounds) on the shape residuals of the valid frames,

    r_{t,q} = w_t (T_base p_rod(s_q; θ, I_t) − p̄_{t,q}),      w_t = median(ρ) / ρ_t,

where p_rod is the Cosserat rod (docs/rod.md) under the measured currents I_t, T_base
the rigid base-registration offset, p̄ the measured centreline and ρ_t the
reconstruction's per-frame residual RMS (``reconstruct/rms_px``), so frames the
reconstruction fitted worse count less. The parameters θ (each free or fixed, with
bounds) are the physical ones of the catheter: E and G (per flexible segment), the
intrinsic curvature, coil-axis tilts, the B0 direction (two angles) and magnitude, the
coil-set positions and the base offset (rotation, translation); see docs/identify.md.

Uncertainty (linearized, Gauss–Newton): with J the Jacobian in scaled units
(x = (θ − θ0)/scale), σ̂² = ‖r‖²/(N − p) and Cov = σ̂² (JᵀJ)⁻¹ taken through the SVD
J = U S Vᵀ. A direction with S_k ≤ rcond · S_1 is flat (the data do not see it): every
parameter that loads on it is reported non-identifiable with an infinite interval, and
the best-determined combination of the parameters involved is given instead. Pairs
with |ρ_ij| > max_correlation are reported as strongly correlated, with the combination
that the data do fix. The 95 % intervals use Student's t with N − p degrees of freedom.
A profile likelihood (refit with one parameter held at each grid value) gives, on
request, an interval that does not assume linearity (Bates & Watts 1988, ch. 6).

The Jacobian is by forward differences over the parameters: each column is one rod
solve batched over all frames; columns of the base offset need no solve at all (the
offset moves the solved shapes rigidly).

The reconstruction's systematic modes (issue 28) are estimated with the physics (self-calibration):
its strain p̄ = (I + ε)(R_b p + t_b), ε symmetric (``recon_scale_*_pct``: a lateral scale per view —
the direct view's lateral axis is x, the mirror's y — and along z; ``recon_shear_*_pct``), and, with
``fit.common_offsets``, a frame-common error c_q of every fitted point, profiled out in closed form
(3Q unknowns off the degrees of freedom), or, with ``fit.common_error``, the same field marginalized as a
random effect (a Gaussian process along the arc; its variance the larger of a prior and its moments estimate
from the residuals, its spread added to the covariance: models/linearized.common_variance). A per-point covariance in the shape set
(``uncertainty/position_cov_mm2``) whitens the residuals instead of the frame weights. With
``fit.covariance: frames`` and no more frames than free parameters the plain covariance is reported
(the sandwich has rank ≤ T − 1 and would shrink by construction); a sandwich variance below the plain
one is raised to it. Both say so in ``Uncertainty.notes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics._so3 import exp_so3
from ..physics.catheter import Catheter
from ..models.linearized import Combination, Uncertainty, linear_uncertainty
from ..physics.rod import RodParams, solve_rod

PENALTY_MM = 1e3
"""Residual of a coordinate whose model solve returned no shape (NaN)."""


# ---------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------
@dataclass
class Param:
    """One physical parameter: its name (unit suffix), what it sets, nominal value, scale and bounds."""

    name: str
    unit: str
    kind: str  # E, G, curvature, coil_tilt, b0_tilt, b0_magnitude, coil_s, base_rotation, base_translation
    target: tuple  # what it sets (segment index, (set, coil, axis), component …)
    nominal: float
    scale: float
    lower: float
    upper: float
    description: str
    free: bool = False
    initial: float = float("nan")


def perpendicular_basis(u) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors e_a, e_b with (e_a, e_b, û) right-handed: the axes a tilt of û turns about.

    e_a = unit(û × e_z) (or unit(û × e_x) when û ∥ e_z), e_b = û × e_a."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    a = np.cross(u, [0.0, 0.0, 1.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(u, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    return a, np.cross(u, a)


def tilt(u, a_deg: float, b_deg: float) -> np.ndarray:
    """û turned by the rotation vector (a e_a + b e_b) (degrees; :func:`perpendicular_basis`)."""
    ea, eb = perpendicular_basis(u)
    u = np.asarray(u, float) / np.linalg.norm(u)
    return exp_so3(np.radians(a_deg) * ea + np.radians(b_deg) * eb) @ u


def _moduli(cat: Catheter, rod: RodParams):
    """(label, index, E, G) of every flexible section; index None for a uniform tube."""
    if cat.uniform:
        t = cat.tube
        return [("", None, t.youngs_modulus_mpa * rod.youngs_scale, t.shear_modulus_mpa * rod.shear_scale)]
    out = []
    for i, sg in enumerate(cat.segments):
        if not sg.rigid:
            out.append((sg.name or f"s{i}", i, sg.youngs_modulus_mpa * rod.youngs_scale, sg.shear_modulus_mpa * rod.shear_scale))
    return out


def catalogue(cat: Catheter, rod: RodParams, curvature: bool = True) -> list[Param]:
    """Every parameter ``identify`` can fit on this catheter, at its nominal value with its default bounds
    (``curvature``: the model has an intrinsic curvature — the rod, not the PRB)."""
    P: list[Param] = []
    for label, i, E, G in _moduli(cat, rod):
        tag = f"_{label}" if label else ""
        where = f" of segment {label}" if label else ""
        P.append(Param(f"E{tag}_mpa", "MPa", "E", (i,), E, E, 0.2 * E, 5.0 * E, f"Young's modulus{where}"))
        P.append(Param(f"G{tag}_mpa", "MPa", "G", (i,), G, G, 0.2 * G, 5.0 * G, f"shear modulus{where}"))
    rigid = any(sg.rigid for sg in cat.segments)  # the rod takes no intrinsic curvature with rigid segments
    for k, ax in enumerate("xy" if curvature and not rigid else ""):
        v = float(rod.intrinsic_curvature_per_mm[k])
        P.append(Param(f"curvature_{ax}_per_mm", "1/mm", "curvature", (k,), v, 1e-3, v - 0.05, v + 0.05,
                       f"intrinsic curvature κ_{ax} (body frame)"))
    for si, cs in enumerate(cat.coil_sets):
        for ci, c in enumerate(cs.coils):
            for k, ax in enumerate("ab"):
                P.append(Param(f"tilt_{c.name}_{ax}_deg", "deg", "coil_tilt", (si, ci, k), 0.0, 1.0, -20.0, 20.0,
                               f"tilt of coil {c.name}'s axis about e_{ax} (docs/identify.md)"))
    b = float(np.linalg.norm(cat.b0))
    if b > 0:
        for k, ax in enumerate("ab"):
            P.append(Param(f"b0_tilt_{ax}_deg", "deg", "b0_tilt", (k,), 0.0, 1.0, -20.0, 20.0,
                           f"tilt of the B0 direction about e_{ax} (docs/identify.md)"))
        P.append(Param("b0_magnitude_t", "T", "b0_magnitude", (), b, b, 0.5 * b, 1.5 * b, "B0 magnitude"))
    L = cat.length_mm
    for si, cs in enumerate(cat.coil_sets):
        lo, hi = cs.length_mm / 2, L - cs.length_mm / 2
        P.append(Param(f"s_{cs.name}_mm", "mm", "coil_s", (si,), float(cs.s_mm), 1.0, lo, hi,
                       f"arc length of coil set {cs.name}'s centre"))
    for k, ax in enumerate("xyz"):
        P.append(Param(f"base_r{ax}_deg", "deg", "base_rotation", (k,), 0.0, 1.0, -10.0, 10.0,
                       f"base-registration rotation, component {ax} of the rotation vector"))
    for k, ax in enumerate("xyz"):
        P.append(Param(f"base_{ax}_mm", "mm", "base_translation", (k,), 0.0, 1.0, -10.0, 10.0,
                       f"base-registration offset along {ax}"))
    for i, j in STRAIN:
        what = f"scale of the reconstruction along {'xyz'[i]}" if i == j else f"shear {'xyz'[i]}{'xyz'[j]} of the reconstruction"
        P.append(Param(f"recon_{'scale' if i == j else 'shear'}_{'xyz'[i]}{'' if i == j else 'xyz'[j]}_pct", "%",
                       "recon_strain", (i, j), 0.0, 1.0, -5.0, 5.0, f"{what} (nuisance: self-calibration, docs/identify.md)"))
    return P


STRAIN = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
"""Components (i, j) of the reconstruction's symmetric strain ε (catheter frame): scales, then shears."""
_RIGID = ("base_rotation", "base_translation")
_NO_SOLVE = _RIGID + ("recon_strain",)
"""Kinds that act on the solved shapes (the registration offset, the reconstruction's strain): no rod solve."""


def measurement_map(params: list[Param], theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, R, t) of p̄ = A (R p + t): the base-registration offset (R, t) and the reconstruction's
    systematic strain A = I + ε (ε symmetric, from the ``recon_*_pct`` parameters; I when none is given)."""
    rv, tv, eps = np.zeros(3), np.zeros(3), np.zeros((3, 3))
    for p, v in zip(params, np.asarray(theta, float)):
        if p.kind == "base_rotation":
            rv[p.target[0]] = np.radians(float(v))
        elif p.kind == "base_translation":
            tv[p.target[0]] = float(v)
        elif p.kind == "recon_strain":
            i, j = p.target
            eps[i, j] = eps[j, i] = float(v) / 100.0
    return np.eye(3) + eps, exp_so3(rv), tv


def apply(cat: Catheter, rod: RodParams, params: list[Param], theta) -> tuple[Catheter, RodParams, np.ndarray, np.ndarray]:
    """The catheter, rod options and base offset (R, t) of the full parameter vector ``theta``."""
    tube, segs, sets = cat.tube, list(cat.segments), [list(cs.coils) for cs in cat.coil_sets]
    s_of = [cs.s_mm for cs in cat.coil_sets]
    kappa = list(rod.intrinsic_curvature_per_mm)
    tilts: dict[tuple, list[float]] = {}
    btilt, bmag = [0.0, 0.0], float(np.linalg.norm(cat.b0))
    rv, tv = np.zeros(3), np.zeros(3)
    for p, v in zip(params, np.asarray(theta, float)):
        v = float(v)
        if p.kind in ("E", "G"):
            key = "youngs_modulus_mpa" if p.kind == "E" else "shear_modulus_mpa"
            if p.target[0] is None:
                tube = replace(tube, **{key: v})
            else:
                segs[p.target[0]] = replace(segs[p.target[0]], **{key: v})
        elif p.kind == "curvature":
            kappa[p.target[0]] = v
        elif p.kind == "coil_tilt":
            tilts.setdefault(p.target[:2], [0.0, 0.0])[p.target[2]] = v
        elif p.kind == "b0_tilt":
            btilt[p.target[0]] = v
        elif p.kind == "b0_magnitude":
            bmag = v
        elif p.kind == "coil_s":
            s_of[p.target[0]] = v
        elif p.kind == "base_rotation":
            rv[p.target[0]] = np.radians(v)
        elif p.kind == "base_translation":
            tv[p.target[0]] = v
    for (si, ci), (a, b) in tilts.items():
        c = sets[si][ci]
        sets[si][ci] = replace(c, axis_body=tuple(float(x) for x in tilt(c.axis_body, a, b)))
    if segs:
        first = next(sg for sg in segs if not sg.rigid)
        tube = replace(tube, youngs_modulus_mpa=first.youngs_modulus_mpa, shear_modulus_mpa=first.shear_modulus_mpa)
    b0 = cat.b0
    if np.linalg.norm(b0) > 0:
        b0 = bmag * tilt(b0, *btilt)
    coil_sets = tuple(replace(cs, s_mm=float(s), coils=tuple(cl)) for cs, s, cl in zip(cat.coil_sets, s_of, sets))
    out = replace(cat, tube=tube, segments=tuple(segs), coil_sets=coil_sets, b0_t=tuple(float(x) for x in b0))
    r = replace(rod, youngs_scale=1.0, shear_scale=1.0, intrinsic_curvature_per_mm=(kappa[0], kappa[1], rod.intrinsic_curvature_per_mm[2]))
    return out, r, exp_so3(rv), tv


# ---------------------------------------------------------------------------------------
# the forward model and the residual
# ---------------------------------------------------------------------------------------
@dataclass
class _Solved:
    positions_mm: np.ndarray
    converged: np.ndarray
    stable: np.ndarray


@dataclass
class Problem:
    """The least-squares problem: nominal physics, parameters, the measured frames and their weights."""

    catheter: Catheter
    rod: RodParams
    params: list[Param]
    currents_a: np.ndarray  # (T, K) of the fitted frames
    s_mm: np.ndarray  # (Q,) fitted arc lengths
    measured_mm: np.ndarray  # (T, Q, 3)
    weights: np.ndarray  # (T,) residual weights w_t
    prb: object = None  # a PRB ModelConfig to solve instead of the rod (stiffness from E, G when a layout)
    prb_options: object = None  # its SolverOptions
    whiten: np.ndarray | None = None  # (T, Q, 3, 3) s_ref · L⁻¹ of each point's covariance C = L Lᵀ (whitening_matrices)
    common_offsets: bool = False  # estimate a frame-common error of every fitted point (3Q nuisance offsets)
    n_solves: int = 0
    on_solve: object = None  # callable(n_solves) after every rod solve (progress)
    _cache: dict = field(default_factory=dict)

    @property
    def free(self) -> np.ndarray:
        return np.array([p.free for p in self.params], bool)

    def theta(self, x) -> np.ndarray:
        """The full parameter vector from the scaled free vector x (θ = θ0 + scale · x)."""
        th = np.array([p.initial for p in self.params], float)
        f = self.free
        th[f] = th[f] + np.array([p.scale for p in self.params])[f] * np.asarray(x, float)
        return th

    def scales(self) -> np.ndarray:
        return np.array([p.scale for p in self.params])[self.free]

    def shapes(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """Rod positions (T, Q, 3) before the base offset, and converged (T,), for ``theta`` (cached)."""
        solve = np.array([p.kind not in _NO_SOLVE for p in self.params])
        key = np.asarray(theta, float)[solve].tobytes()
        if key not in self._cache:
            cat, rod, _, _ = apply(self.catheter, self.rod, self.params, theta)
            if self.prb is not None:
                from ..models.shapes import shapes_for_model

                sh, _ = shapes_for_model(self.prb, cat, self.currents_a, None, self.s_mm, self.prb_options, False)
                sol = _Solved(sh.positions_mm, sh.valid_mask(), np.ones(sh.n_cases, bool))
            else:
                try:
                    sol = solve_rod(cat, self.currents_a, None, self.s_mm, rod)
                except ValueError as e:  # a parameter value the rod model does not take
                    raise InputError("identify", "parameters", f"values the rod model takes ({e})") from None
            self.n_solves += 1
            if self.on_solve is not None:
                self.on_solve(self.n_solves)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = (sol.positions_mm, sol.converged & sol.stable)
        return self._cache[key]

    def predict(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """Predicted measured positions (T, Q, 3) (base offset applied) and converged (T,)."""
        X, conv = self.shapes(theta)
        A, R, t = measurement_map(self.params, theta)
        return (X @ R.T + t) @ A.T, conv

    def weigh(self, d: np.ndarray) -> np.ndarray:
        """Weighted residuals (T·Q·3,) of differences d (T, Q, 3): whitened by the per-point covariance
        when the shape set has one (``whiten``), else scaled by the frame weights; with ``common_offsets``
        the frame-common error c_q of each point is profiled out (its weighted least-squares value)."""
        if self.whiten is not None:
            r = np.einsum("tqij,tqj->tqi", self.whiten, d)
            if self.common_offsets:
                M = np.einsum("tqki,tqkj->qij", self.whiten, self.whiten)
                c = np.linalg.solve(M, np.einsum("tqki,tqk->qi", self.whiten, r)[..., None])[..., 0]
                r = r - np.einsum("tqij,qj->tqi", self.whiten, c)
            return r.ravel()
        r = d * self.weights[:, None, None]
        if self.common_offsets:
            w = self.weights[:, None, None]
            r = r - w * (r * w).sum(0) / (w**2).sum()
        return r.ravel()

    def common_modes(self, length_mm: float) -> np.ndarray:
        """M (T·Q·3, Q·3): how a frame-common error field c (mm) of the fitted points enters the weighted
        residuals, c = (L_R ⊗ I₃) z with z ~ N(0, I) and R_qq' = exp(−(s_q − s_q')²/(2 ℓ²)) (= L_R L_Rᵀ) its
        correlation along the arc (``length_mm`` ℓ): the residual of c is W_tq c_q (W the whitening matrix or the
        frame weight), so e = M σ_c z for a field of σ_c mm per coordinate."""
        T, Q = self.measured_mm.shape[:2]
        W = self.whiten if self.whiten is not None else self.weights[:, None, None, None] * np.eye(3)[None, None]
        W = np.broadcast_to(W, (T, Q, 3, 3))
        M = np.zeros((T, Q, 3, Q, 3))
        M[:, np.arange(Q), :, np.arange(Q), :] = W.transpose(1, 0, 2, 3)
        ds = self.s_mm[:, None] - self.s_mm[None, :]
        L = np.linalg.cholesky(np.exp(-0.5 * (ds / length_mm) ** 2) + 1e-9 * np.eye(Q))
        return M.reshape(T * Q * 3, Q * 3) @ np.kron(L, np.eye(3))

    @property
    def n_nuisance(self) -> int:
        """Unknowns profiled out of the residuals in closed form (the 3Q common offsets), for the dof."""
        return 3 * self.s_mm.size if self.common_offsets else 0

    def residual_theta(self, theta) -> np.ndarray:
        """Weighted residuals (T·Q·3,); a frame whose solve gave no shape costs PENALTY_MM per coordinate
        (finite, so the trust region steps back; the fit is flagged if it stays so at the estimate)."""
        X, _ = self.predict(theta)
        return self.weigh(np.where(np.isfinite(X), X - self.measured_mm, PENALTY_MM))

    def residual(self, x) -> np.ndarray:
        return self.residual_theta(self.theta(x))

    def jacobian(self, x, step: float) -> np.ndarray:
        """Forward differences over the free parameters, step ``step`` in scaled units (toward the inside
        of the bounds); one rod solve (batched over the frames) per column, none for the base offset."""
        x = np.asarray(x, float)
        r0 = self.residual(x)
        lo, hi = self.bounds()
        J = np.empty((r0.size, x.size))
        for j in range(x.size):
            h = step if x[j] + step <= hi[j] else -step
            xj = x.copy()
            xj[j] += h
            J[:, j] = (self.residual(xj) - r0) / h
        return J

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        f = [p for p in self.params if p.free]
        return (np.array([(p.lower - p.initial) / p.scale for p in f]), np.array([(p.upper - p.initial) / p.scale for p in f]))


# ---------------------------------------------------------------------------------------
# the stage
# ---------------------------------------------------------------------------------------
@dataclass
class Profile:
    """Profile likelihood of one parameter: grid values, the refitted RSS, and its interval."""

    name: str
    values: np.ndarray  # (G,)
    rss: np.ndarray  # (G,) weighted residual sum of squares with the others refitted (mm²)
    threshold: float  # RSS level of the interval: RSS_min (1 + t² / dof)
    ci: tuple[float, float]  # ±inf where the profile does not rise to the threshold inside the grid
    linear_ci: tuple[float, float]


@dataclass
class IdentifyResult:
    """Estimates, intervals and identifiability of a fit, and what it was fitted to."""

    params: list[Param]
    estimate: np.ndarray  # (P,) every parameter, physical units
    std: np.ndarray  # (P,) NaN for fixed, inf for non-identifiable
    ci: np.ndarray  # (P, 2)
    identifiable: np.ndarray  # (P,) bool (True for fixed)
    truth: np.ndarray | None  # (P,) or None
    unc: Uncertainty
    frames: np.ndarray  # (T,) time indices fitted
    weights: np.ndarray  # (T,)
    s_mm: np.ndarray  # (Q,)
    frame_rms_mm: np.ndarray  # (T,) after the fit, unweighted
    initial_rms_mm: float
    final_rms_mm: float
    n_residuals: int
    rss: float
    status: int
    message: str
    converged: bool  # every frame's rod solve converged at the estimate
    failed: bool
    n_solves: int
    n_evaluations: int
    profiles: list[Profile]
    catheter: Catheter
    rod: RodParams
    catheter_config: object = None  # the nominal CatheterConfig (the identified YAML is written from it)
    prb: object = None  # the PRB ModelConfig identified with (None: the rod)
    level: float = 0.95
    inputs: list[Path] = field(default_factory=list)

    @property
    def free_names(self) -> list[str]:
        return [p.name for p in self.params if p.free]

    def nonidentifiable(self) -> list[Combination]:
        return self.unc.combinations


def _configure(cat: Catheter, rod: RodParams, cfg, source: str) -> list[Param]:
    params = catalogue(cat, rod, curvature=cfg.prb is None)
    by = {p.name: p for p in params}
    for name, pc in cfg.parameters.items():
        if name not in by:
            raise InputError(source, f"parameters.{name}", f"a parameter of this catheter: {', '.join(by)}")
        p = by[name]
        if pc.bounds is not None:
            p.lower, p.upper = map(float, pc.bounds)
        p.free = bool(pc.free)
        p.initial = p.nominal if pc.initial is None else float(pc.initial)
        if not (p.lower <= p.initial <= p.upper):
            raise InputError(source, f"parameters.{name}", f"initial value {p.initial:.6g} {p.unit} inside the bounds "
                             f"[{p.lower:.6g}, {p.upper:.6g}]")
    for p in params:
        if not math.isfinite(p.initial):
            p.initial = p.nominal
    if not any(p.free for p in params):
        raise InputError(source, "parameters", "at least one free parameter")
    return params


def frame_weights(rms_px, n: int, mode: str) -> np.ndarray:
    """w_t = median(ρ)/ρ_t from the reconstruction's per-frame residual RMS ρ_t (mean over views); ones otherwise."""
    if mode == "uniform" or rms_px is None:
        return np.ones(n)
    rho = np.asarray(rms_px, float).reshape(n, -1).mean(axis=1)
    if not np.all(np.isfinite(rho) & (rho > 0)):
        return np.ones(n)
    return float(np.median(rho)) / rho


def whitening_matrices(cov_mm2: np.ndarray) -> np.ndarray:
    """s_ref · L⁻¹ for each point covariance C = L Lᵀ (..., 3, 3), s_ref the median of sqrt(tr C / 3): the
    whitened residual s_ref L⁻¹ d has unit covariance in units of a typical point's σ (mm), so σ̂ stays in mm.
    C is regularized by 10⁻⁶ s_ref² I (a PSD covariance may be singular, e.g. along the tangent)."""
    C = np.asarray(cov_mm2, float)
    s_ref = float(np.median(np.sqrt(np.clip(np.trace(C, axis1=-2, axis2=-1), 0.0, None) / 3.0)))
    if not s_ref > 0:
        raise InputError("measured", "uncertainty/position_cov_mm2", "a covariance with a positive typical variance")
    L = np.linalg.cholesky(C + 1e-6 * s_ref**2 * np.eye(3))
    return s_ref * np.linalg.inv(L)


def _measured(cfg, cat: Catheter, source: str):
    from ..artifacts import open_artifact, read_shape_set

    shapes = read_shape_set(cfg.measured, ("shape_set", "truth"))
    with open_artifact(cfg.measured, ("shape_set", "truth")) as art:
        rms = art.read("reconstruct/rms_px", optional=True)
        kind = art.kind
    if list(shapes.coil_names) != list(cat.coil_names):
        raise InputError(cfg.measured, "currents_a", f"columns for the coils {', '.join(cat.coil_names)} of the catheter, "
                         f"found {', '.join(shapes.coil_names) or 'none'}")
    L = cat.length_mm
    if abs(shapes.s_mm[-1] - L) > 0.01 * L:
        raise InputError(cfg.measured, "s_mm", f"shapes of the catheter's length {L:.6g} mm, found {shapes.s_mm[-1]:.6g} mm")
    valid = shapes.valid_mask()
    idx = np.flatnonzero(valid)
    if cfg.fit.frames is not None:
        bad = [t for t in cfg.fit.frames if t >= shapes.n_cases or not valid[t]]
        if bad:
            raise InputError(source, "fit.frames", f"valid time indices of {cfg.measured} (0–{shapes.n_cases - 1}); "
                             f"{bad[0]} is {'out of range' if bad[0] >= shapes.n_cases else 'flagged invalid'}")
        idx = np.array(sorted(set(cfg.fit.frames)), int)
    if idx.size == 0:
        raise InputError(cfg.measured, "valid", "at least one valid frame to fit")
    cfg.limits.check(idx.size, "max_cases", source, "fit.frames", "frames")
    S = shapes.s_mm.size
    q = np.unique(np.round(np.linspace(0, S - 1, cfg.fit.points + 1)[1:]).astype(int))
    w = frame_weights(None if rms is None else rms[idx], idx.size, cfg.fit.weights)
    cov = shapes.position_cov_mm2
    whiten = None if cov is None or cfg.fit.weights == "uniform" else whitening_matrices(cov[idx][:, q])
    return shapes, idx, q, w, kind, whiten


def truth_values(path: Path, params: list[Param], cat: Catheter, reconstructed: bool = False) -> np.ndarray:
    """The true value of every parameter from a synth config's truth model (relative tilts from the
    nominal catheter's axes). The base offset is 0 for synth's own shapes (in the catheter frame);
    for a reconstruction of them it is the reconstruction's registration error, unknown here (NaN)."""
    from ..config import SynthConfig, load_config
    from ..models.inputs import build_catheter
    from ..models.rod import rod_params

    scfg, _ = load_config(SynthConfig, path)
    if scfg.truth.model.type != "rod":
        raise InputError(path, "truth.model.type", "rod (identify compares with a rod truth)")
    tcat, _, _ = build_catheter(scfg.truth.catheter)
    trod = rod_params(scfg.truth.model.rod)
    tv = {p.name: p.nominal for p in catalogue(tcat, trod)}
    out = np.full(len(params), np.nan)
    for i, p in enumerate(params):
        if p.kind == "coil_tilt":
            si, ci, k = p.target
            out[i] = _tilt_angles(cat.coil_sets[si].coils[ci].axis_body, tcat.coil_sets[si].coils[ci].axis_body)[k]
        elif p.kind == "b0_tilt":
            out[i] = _tilt_angles(cat.b0, tcat.b0)[p.target[0]]
        elif p.kind in _NO_SOLVE:
            out[i] = np.nan if reconstructed else 0.0
        else:
            out[i] = tv.get(p.name, np.nan)
    return out


def _tilt_angles(u0, u1) -> tuple[float, float]:
    """(a, b) in degrees with tilt(u0, a, b) = û1 (the shortest rotation; its axis is ⟂ u0)."""
    u0 = np.asarray(u0, float) / np.linalg.norm(u0)
    u1 = np.asarray(u1, float) / np.linalg.norm(u1)
    c = np.cross(u0, u1)
    n = np.linalg.norm(c)
    if n < 1e-15:
        return 0.0, 0.0
    r = c / n * math.atan2(n, float(u0 @ u1))
    ea, eb = perpendicular_basis(u0)
    return float(np.degrees(r @ ea)), float(np.degrees(r @ eb))


def run_identify(cfg, source: str = "config", on_solve=None) -> IdentifyResult:
    """Fit the free parameters to the measured shapes; uncertainty, identifiability, profiles (module doc)."""
    from ..models.inputs import build_catheter
    from ..models.rod import rod_params

    cat, cat_cfg, cat_path = build_catheter(cfg.catheter)
    rod = rod_params(cfg.rod)
    params = _configure(cat, rod, cfg, source)
    opts = None
    if cfg.prb is not None:
        from ..models.shapes import solver_options

        if cfg.prb.type != "prb":
            raise InputError(source, "prb.type", "prb (the rod model is the default: leave prb null)")
        opts = solver_options(cfg.solver)
    for name in cfg.profile:
        if name not in [p.name for p in params if p.free]:
            raise InputError(source, "profile", f"names of free parameters; {name!r} is not one")
    shapes, idx, q, w, kind, whiten = _measured(cfg, cat, source)
    if whiten is not None:
        w = np.ones(idx.size)
    prob = Problem(cat, rod, params, shapes.currents_a[idx], shapes.s_mm[q], shapes.positions_mm[idx][:, q], w,
                   cfg.prb, opts, whiten=whiten, common_offsets=cfg.fit.common_offsets, on_solve=on_solve)
    truth = truth_values(cfg.truth, params, cat, kind != "truth") if cfg.truth is not None else None
    res = _fit(prob, cfg)
    theta = prob.theta(res.x)
    X, conv = prob.predict(theta)
    free = prob.free
    idn = cfg.identifiability
    clusters = np.repeat(np.arange(idx.size), q.size * 3) if cfg.fit.covariance != "points" else None
    unc = linear_uncertainty(np.asarray(res.jac), res.fun, [p.name for p in params if p.free], prob.scales(), res.x,
                             theta[free], idn.rcond, idn.max_correlation, idn.level, clusters, prob.n_nuisance,
                             cfg.fit.covariance == "frames_cr3", *_common(prob, cfg.fit.common_error))
    std, ci, ident = _intervals(theta, free, unc, prob.scales())
    frame_rms = np.sqrt(((X - prob.measured_mm) ** 2).sum(-1).mean(-1))  # (T,) mm, unweighted
    failed = bool(res.status <= 0 or not conv.all() or unc.dof <= 0)
    x0 = np.zeros(res.x.size)
    out = IdentifyResult(params, theta, std, ci, ident, truth, unc, idx, w, prob.s_mm, frame_rms,
                         _rms(prob.predict(prob.theta(x0))[0] - prob.measured_mm),
                         _rms(X - prob.measured_mm), int(res.fun.size), float(res.fun @ res.fun), int(res.status),
                         str(res.message), bool(conv.all()), failed, 0, int(res.nfev), [], cat, rod,
                         catheter_config=cat_cfg, prb=cfg.prb, level=idn.level,
                         inputs=[p for p in (cfg.measured, cat_path, cfg.truth, cfg.prb and cfg.prb.params) if p])
    out.profiles = [profile(prob, res.x, name, out, cfg) for name in cfg.profile]
    out.n_solves = prob.n_solves
    return out


def _common(prob: Problem, ce) -> tuple:
    """(modes, prior σ_c in mm) of ``fit.common_error`` for :func:`linear_uncertainty`; (None, 0) without one."""
    if ce is None:
        return None, 0.0
    return prob.common_modes(ce.length_mm), float(ce.sd_mm or 0.0)


def _fit(prob: Problem, cfg):
    """``least_squares`` (trust-region reflective, bounds) from the initial values, FD Jacobian by columns."""
    from scipy.optimize import least_squares

    lo, hi = prob.bounds()
    step = cfg.fit.fd_step
    return least_squares(prob.residual, np.zeros(lo.size), jac=lambda x: prob.jacobian(x, step), bounds=(lo, hi),
                         method="trf", x_scale=1.0, ftol=cfg.fit.ftol, xtol=1e-10, gtol=1e-10,
                         max_nfev=cfg.fit.max_evaluations)


def _intervals(theta, free, unc: Uncertainty, scales) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """std (P,) (NaN fixed, inf non-identifiable), intervals (P, 2) and identifiable (P,) in physical units."""
    P = theta.size
    std = np.full(P, np.nan)
    std[free] = unc.std * scales
    ci = np.column_stack([theta, theta])
    ci[free, 0] = theta[free] - unc.t_quantile * std[free]
    ci[free, 1] = theta[free] + unc.t_quantile * std[free]
    ident = np.ones(P, bool)
    ident[free] = unc.identifiable
    return std, ci, ident


def _rms(d) -> float:
    """RMS point distance (mm) of position differences (..., 3)."""
    return float(np.sqrt((np.asarray(d) ** 2).sum(-1).mean()))


def profile(prob: Problem, x_hat: np.ndarray, name: str, res: IdentifyResult, cfg) -> Profile:
    """Profile likelihood of ``name``: RSS with the others refitted at each grid value, walking out
    from the estimate (warm starts); the interval is where (RSS − RSS_min)/σ̂² ≤ t² (Bates & Watts 6.1)."""
    from scipy.optimize import least_squares

    names = [p.name for p in prob.params if p.free]
    j = names.index(name)
    lo, hi = prob.bounds()
    sj = res.unc.std[j]
    half = cfg.profile_options.width * (sj if np.isfinite(sj) and sj > 0 else 1.0)
    n = cfg.profile_options.points
    grid = np.clip(x_hat[j] + np.linspace(-half, half, n), lo[j], hi[j])
    others = [k for k in range(x_hat.size) if k != j]
    rss = np.full(n, np.nan)
    mid = int(np.argmin(np.abs(grid - x_hat[j])))
    step = cfg.fit.fd_step

    def fit_at(v, start):
        def full(y):
            x = np.empty(x_hat.size)
            x[j], x[others] = v, y
            return x
        if not others:
            x = full(np.zeros(0))
            return float(np.sum(prob.residual(x) ** 2)), start
        rr = least_squares(lambda y: prob.residual(full(y)), start, jac=lambda y: prob.jacobian(full(y), step)[:, others],
                           bounds=(lo[others], hi[others]), method="trf", ftol=cfg.fit.ftol, xtol=1e-10,
                           max_nfev=cfg.fit.max_evaluations)
        return float(2.0 * rr.cost), rr.x

    for direction in (range(mid, n), range(mid - 1, -1, -1)):
        start = x_hat[others]
        for g in direction:
            rss[g], start = fit_at(grid[g], start)
    dof = res.unc.dof
    rmin = min(res.rss, float(np.nanmin(rss)))
    thr = rmin * (1.0 + res.unc.t_quantile**2 / dof)
    scale, th0 = prob.params[[p.name for p in prob.params].index(name)].scale, prob.theta(x_hat)
    values = th0[[p.name for p in prob.params].index(name)] + scale * (grid - x_hat[j])
    ci = (_crossing(values[: mid + 1][::-1], rss[: mid + 1][::-1], thr), _crossing(values[mid:], rss[mid:], thr))
    i = [p.name for p in prob.params].index(name)
    return Profile(name, values, rss, thr, (ci[0] if np.isfinite(ci[0]) else -np.inf, ci[1] if np.isfinite(ci[1]) else np.inf),
                   (float(res.ci[i, 0]), float(res.ci[i, 1])))


def _crossing(v, r, thr) -> float:
    """First value along ``v`` (walking out from the estimate) where ``r`` rises through ``thr``
    (linear interpolation); inf when it never does inside the grid."""
    for k in range(1, v.size):
        if np.isfinite(r[k]) and r[k] >= thr > r[k - 1]:
            return float(v[k - 1] + (thr - r[k - 1]) / (r[k] - r[k - 1]) * (v[k] - v[k - 1]))
    return float("inf")


def identified_catheter(res: IdentifyResult) -> dict:
    """The nominal catheter config with the identified E, G, coil axes, coil-set positions and B0 (a dict
    that :class:`~mricath_cli.config.CatheterConfig` loads). G is written as shear_modulus_mpa (ν dropped),
    so a fixed G stays what it was when E moves."""
    cat, _, _, _ = apply(res.catheter, res.rod, res.params, res.estimate)
    d = res.catheter_config.model_dump(mode="json")
    d["name"] = f"{d.get('name', 'catheter')} (identified)"
    secs = [d["tube"]] if cat.uniform else d["segments"]
    phys = [cat.tube] if cat.uniform else list(cat.segments)
    for sd, sp in zip(secs, phys):
        if sd.get("rigid"):
            continue
        sd["youngs_modulus_mpa"] = float(sp.youngs_modulus_mpa)
        sd["shear_modulus_mpa"] = float(sp.shear_modulus_mpa)
        sd["poisson_ratio"] = None
    for csd, cs in zip(d["coil_sets"], cat.coil_sets):
        csd["s_mm"] = float(cs.s_mm)
        for cd, c in zip(csd["coils"], cs.coils):
            u = np.asarray(c.axis_body, float)
            cd["axis_body"] = [float(x) for x in u / np.linalg.norm(u)]
    d["field"]["b0_t"] = [float(x) for x in cat.b0]
    return d


def catheter_yaml_text(res: IdentifyResult, measured: Path) -> str:
    """The identified catheter as YAML, headed by the rod options and base offset it goes with."""
    import json

    import yaml

    est = {p.name: v for p, v in zip(res.params, res.estimate)}
    k = res.rod.intrinsic_curvature_per_mm
    kx, ky = est.get("curvature_x_per_mm", k[0]), est.get("curvature_y_per_mm", k[1])
    base = [est[f"base_r{a}_deg"] for a in "xyz"] + [est[f"base_{a}_mm"] for a in "xyz"]
    head = [f"# Catheter identified by mricath identify from {measured}",
            "# (estimates, intervals and identifiability: the identified.h5 written with this file).",
            "# With it, the model of the fit is:",
            (f"#   model: {{type: rod, rod: {{intrinsic_curvature_per_mm: [{kx:.6g}, {ky:.6g}, {k[2]:.6g}]}}}}"
             if res.prb is None else "#   model: " + json.dumps(res.prb.model_dump(mode="json", exclude={"rod"}))),
            "# and the measured shapes sit at the base-registration offset (rotation vector in deg, translation in mm):",
            "#   [" + ", ".join(f"{v:.6g}" for v in base) + "]"]
    return "\n".join(head) + "\n" + yaml.safe_dump(identified_catheter(res), sort_keys=False, allow_unicode=True)


def profile_figure(p: Profile, res: IdentifyResult, path: Path) -> Path:
    """Δ = (RSS − RSS_min)/σ̂² of the profile against the parameter, the linearized parabola, the t²
    threshold and both intervals."""
    from ..reporting.figures import pyplot, save_figure

    plt = pyplot()
    i = [q.name for q in res.params].index(p.name)
    s2 = res.unc.sigma**2
    rmin = min(res.rss, float(np.nanmin(p.rss)))
    fig, ax = plt.subplots(figsize=(4.6, 3.2))
    ax.plot(p.values, (p.rss - rmin) / s2, "o-", color="C0", label="profile (others refitted)")
    if np.isfinite(res.std[i]) and res.std[i] > 0:
        v = np.linspace(p.values.min(), p.values.max(), 200)
        ax.plot(v, ((v - res.estimate[i]) / res.std[i]) ** 2, "--", color="C1", label="linearized")
    t2 = res.unc.t_quantile**2
    ax.axhline(t2, color="0.4", lw=0.8, label=f"{int(100 * res.level)} % threshold t²")
    for x in p.ci:
        if np.isfinite(x):
            ax.axvline(x, color="C0", lw=0.8, ls=":")
    if res.truth is not None and np.isfinite(res.truth[i]):
        ax.axvline(res.truth[i], color="C3", lw=1.0, label="truth")
    ax.set_xlabel(f"{p.name} ({res.params[i].unit})")
    ax.set_ylabel("(RSS − RSS_min) / σ̂²")
    ax.set_title(f"profile likelihood of {p.name}")
    ax.legend()
    return save_figure(fig, path)
