"""The physical catheter: tube section, densities, coil sets (paper Table III).

Pure data with derived properties; built from the config by the stages.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

G_MPS2 = 9.80665
"""Standard gravity in m/s² (kg · m/s² = N)."""

RHO_COPPER_KG_PER_MM3 = 8.96e-6
SPREAD_POINTS = 16
"""Points a spread coil set is split into on the PRB (midpoint rule; exact where the set lies on one link)."""
AWG38_DIAMETER_MM = 0.1007
"""Bare diameter of 38-gauge (AWG) copper wire."""


@dataclass(frozen=True)
class Coil:
    """One coil: N turns of area A (mm²) with its axis u in the body frame of its link."""

    name: str
    turns: int
    area_mm2: float
    axis_body: tuple[float, float, float]

    @property
    def moment_per_amp_amm2(self) -> np.ndarray:
        """N·A·u: magnetic moment per ampere (A·mm² / A), body frame."""
        u = np.asarray(self.axis_body, dtype=float)
        return self.turns * self.area_mm2 * u / np.linalg.norm(u)

    def wire_length_mm(self) -> float:
        """Wire length estimate: turns × perimeter of a circle of the coil's area."""
        return self.turns * 2.0 * np.sqrt(np.pi * self.area_mm2)


@dataclass(frozen=True)
class CoilSet:
    """A set of coils centred at arc length ``s_mm`` (e.g. one axial + two side coils)."""

    name: str
    s_mm: float
    coils: tuple[Coil, ...]
    length_mm: float = 0.0
    mass_kg: float | None = None
    """Given mass, or ``None`` to estimate it from the wire (see :meth:`mass_estimate_kg`)."""
    wire_diameter_mm: float = AWG38_DIAMETER_MM
    spread: bool = False
    """True: the couple and weight are spread uniformly over ``length_mm`` (the coils wound along it);
    False: they act at ``s_mm``."""

    def sub_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths (K,) and weights (K,) of the points the set's couple and weight act at: the centre
        (K = 1), or, spread, the midpoints of K = SPREAD_POINTS equal parts of its length, 1/K each."""
        if not self.spread or self.length_mm <= 0:
            return np.array([float(self.s_mm)]), np.ones(1)
        k = SPREAD_POINTS
        return self.s_mm + self.length_mm * ((np.arange(k) + 0.5) / k - 0.5), np.full(k, 1.0 / k)

    def mass_estimate_kg(self) -> float:
        """Copper mass: Σ turns·perimeter × wire cross-section × ρ_Cu (38 AWG by default)."""
        wire_area = np.pi * self.wire_diameter_mm**2 / 4.0
        length = sum(c.wire_length_mm() for c in self.coils)
        return float(length * wire_area * RHO_COPPER_KG_PER_MM3)

    @property
    def mass(self) -> float:
        return self.mass_estimate_kg() if self.mass_kg is None else float(self.mass_kg)

    @property
    def moment_matrix_amm2_per_a(self) -> np.ndarray:
        """(3, n_coils): column k is the body-frame moment per ampere of coil k."""
        return np.stack([c.moment_per_amp_amm2 for c in self.coils], axis=1)


class _HollowSection:
    """Area and second moment of a hollow circular section (``outer_diameter_mm``, ``inner_diameter_mm``)."""

    outer_diameter_mm: float
    inner_diameter_mm: float

    @property
    def area_mm2(self) -> float:
        return float(np.pi / 4.0 * (self.outer_diameter_mm**2 - self.inner_diameter_mm**2))

    @property
    def second_moment_mm4(self) -> float:
        """I = π (D⁴ − d⁴) / 64."""
        return float(np.pi / 64.0 * (self.outer_diameter_mm**4 - self.inner_diameter_mm**4))


@dataclass(frozen=True)
class Tube(_HollowSection):
    """Hollow circular tube."""

    outer_diameter_mm: float
    inner_diameter_mm: float
    length_mm: float
    youngs_modulus_mpa: float
    shear_modulus_mpa: float

    @property
    def polar_moment_mm4(self) -> float:
        """J = π (D⁴ − d⁴) / 32 (= 2I for a circular tube)."""
        return 2.0 * self.second_moment_mm4

    @property
    def bending_rigidity_nmm2(self) -> float:
        """EI in N·mm²."""
        return self.youngs_modulus_mpa * self.second_moment_mm4

    @property
    def torsional_rigidity_nmm2(self) -> float:
        """GJ in N·mm²."""
        return self.shear_modulus_mpa * self.polar_moment_mm4


@dataclass(frozen=True)
class Segment(_HollowSection):
    """An axial segment of a segmented body: hollow circular section, density, and E and G
    (both ``None``: a rigid segment, e.g. a coil former)."""

    length_mm: float
    outer_diameter_mm: float
    inner_diameter_mm: float
    density_kg_per_mm3: float
    youngs_modulus_mpa: float | None = None
    shear_modulus_mpa: float | None = None
    name: str = ""

    @property
    def rigid(self) -> bool:
        return self.youngs_modulus_mpa is None

    @property
    def bending_rigidity_nmm2(self) -> float:
        """EI in N·mm² (inf when rigid)."""
        return np.inf if self.rigid else self.youngs_modulus_mpa * self.second_moment_mm4

    @property
    def torsional_rigidity_nmm2(self) -> float:
        """GJ in N·mm² (inf when rigid)."""
        return np.inf if self.rigid else self.shear_modulus_mpa * 2.0 * self.second_moment_mm4


@dataclass(frozen=True)
class Sections:
    """The body as K axial sections: [s0, s1) in mm, EI and GJ (N·mm², inf: rigid), net weight per mm (N/mm)."""

    s0_mm: np.ndarray
    s1_mm: np.ndarray
    ei_nmm2: np.ndarray
    gj_nmm2: np.ndarray
    weight_n_per_mm: np.ndarray

    @property
    def rigid(self) -> np.ndarray:
        return ~np.isfinite(self.ei_nmm2)

    def index(self, s_mm) -> np.ndarray:
        """Section holding arc length s (a point on a boundary belongs to the distal section; s = L to the last)."""
        return np.clip(np.searchsorted(self.s0_mm, np.asarray(s_mm, float), side="right") - 1, 0, self.s0_mm.size - 1)

    def integral(self, f_per_mm: np.ndarray, a, b) -> np.ndarray:
        """∫_a^b f ds for a piecewise-constant f (K,) and arrays of bounds a ≤ b (broadcast)."""
        a = np.asarray(a, float)[..., None]
        b = np.asarray(b, float)[..., None]
        lo = np.maximum(a, self.s0_mm)
        hi = np.minimum(b, self.s1_mm)
        return (np.clip(hi - lo, 0.0, None) * f_per_mm).sum(-1)

    def first_moment(self, f_per_mm: np.ndarray, a, b) -> np.ndarray:
        """∫_a^b s f ds for a piecewise-constant f (K,)."""
        a = np.asarray(a, float)[..., None]
        b = np.asarray(b, float)[..., None]
        lo = np.maximum(a, self.s0_mm)
        hi = np.maximum(np.minimum(b, self.s1_mm), lo)
        return (0.5 * (hi**2 - lo**2) * f_per_mm).sum(-1)


@dataclass(frozen=True)
class Catheter:
    """Catheter + environment: tube, coil sets, field B0, gravity and buoyancy."""

    tube: Tube
    coil_sets: tuple[CoilSet, ...] = ()
    b0_t: tuple[float, float, float] = (0.0, 3.0, 0.0)
    gravity_dir: tuple[float, float, float] = (0.0, 0.0, 1.0)
    gravity_mps2: float = G_MPS2
    tube_density_kg_per_mm3: float = 1.12e-6
    fluid_density_kg_per_mm3: float = 1.0e-6
    gravity_on: bool = True
    segments: tuple[Segment, ...] = ()
    """Empty: the uniform ``tube``. Otherwise the body, base to tip (``tube`` is then nominal: the
    first flexible segment's section and material over the whole length)."""
    coil_names: tuple[str, ...] = field(init=False, default=())

    def __post_init__(self):
        object.__setattr__(self, "coil_names", tuple(c.name for cs in self.coil_sets for c in cs.coils))

    @property
    def length_mm(self) -> float:
        return float(sum(sg.length_mm for sg in self.segments)) if self.segments else self.tube.length_mm

    @property
    def n_coils(self) -> int:
        return len(self.coil_names)

    @property
    def b0(self) -> np.ndarray:
        return np.asarray(self.b0_t, dtype=float)

    @property
    def uniform(self) -> bool:
        """True for a uniform tube (no segments)."""
        return not self.segments

    @property
    def weight_per_length_n_per_mm(self) -> float:
        """Net (weight − buoyancy) of the tube wall per mm, in N/mm (lumen assumed flooded); uniform tubes only."""
        if self.segments:
            raise ValueError("a segmented catheter has a weight per length per section: use sections()")
        if not self.gravity_on:
            return 0.0
        rho = self.tube_density_kg_per_mm3 - self.fluid_density_kg_per_mm3
        return float(rho * self.tube.area_mm2 * self.gravity_mps2)

    def sections(self) -> Sections:
        """The body as axial sections (one for a uniform tube)."""
        if not self.segments:
            t = self.tube
            return Sections(np.array([0.0]), np.array([t.length_mm]), np.array([t.bending_rigidity_nmm2]),
                            np.array([t.torsional_rigidity_nmm2]), np.array([self.weight_per_length_n_per_mm]))
        L = np.array([sg.length_mm for sg in self.segments], float)
        s1 = np.cumsum(L)
        rho = np.array([sg.density_kg_per_mm3 for sg in self.segments]) - self.fluid_density_kg_per_mm3
        w = rho * np.array([sg.area_mm2 for sg in self.segments]) * self.gravity_mps2 if self.gravity_on else np.zeros(L.size)
        return Sections(s1 - L, s1, np.array([sg.bending_rigidity_nmm2 for sg in self.segments], float),
                        np.array([sg.torsional_rigidity_nmm2 for sg in self.segments], float), w)

    def coil_set_net_weight_n(self, cs: CoilSet) -> float:
        """Net weight of a coil set: m g (1 − ρ_fluid / ρ_Cu)."""
        if not self.gravity_on:
            return 0.0
        return float(cs.mass * self.gravity_mps2 * (1.0 - self.fluid_density_kg_per_mm3 / RHO_COPPER_KG_PER_MM3))

    @property
    def gravity_unit(self) -> np.ndarray:
        g = np.asarray(self.gravity_dir, dtype=float)
        return g / np.linalg.norm(g)

    def compliance_integrals(self, s_mm: float) -> tuple[float, float, float]:
        """Cantilever compliances of a load at arc length ``s_mm`` (small deflections, Euler–Bernoulli):

        (∫₀ˢ (s − x)/EI dx, ∫₀ˢ dx/EI, ∫₀ˢ dx/GJ) in 1/N, 1/(N·mm), 1/(N·mm): the slope at s per unit
        force (s²/2EI for a uniform tube), per unit bending moment (s/EI), the twist per unit torque (s/GJ).
        """
        s = float(s_mm)
        if not self.segments:
            t = self.tube
            return s * s / (2.0 * t.bending_rigidity_nmm2), s / t.bending_rigidity_nmm2, s / t.torsional_rigidity_nmm2
        sec = self.sections()
        cb, ct = 1.0 / sec.ei_nmm2, 1.0 / sec.gj_nmm2
        return (float(s * sec.integral(cb, 0.0, s) - sec.first_moment(cb, 0.0, s)), float(sec.integral(cb, 0.0, s)),
                float(sec.integral(ct, 0.0, s)))

    def coil_moments_body_amm2(self, currents_a: np.ndarray) -> np.ndarray:
        """Body-frame magnetic moment of each coil set: (..., n_sets, 3) from (..., n_coils) currents.

        μ_body = Σ_k N_k A_k I_k u_k (paper Sec. III-C, μ_i(θ, u_i) before rotation).
        """
        currents_a = np.asarray(currents_a, dtype=float)
        out = []
        k = 0
        for cs in self.coil_sets:
            nc = len(cs.coils)
            out.append(currents_a[..., k : k + nc] @ cs.moment_matrix_amm2_per_a.T)
            k += nc
        if not out:
            return np.zeros(currents_a.shape[:-1] + (0, 3))
        return np.stack(out, axis=-2)


# The paper's prototype (Table III): tube and coil set, for the reference figures that only apply to it
_PAPER_TUBE = (3.18, 1.98, 101.35, 5.05, 1.87)
_PAPER_COILS = ((100, 15.55, (0.0, 0.0, 1.0)), (30, 48.02, (1.0, 0.0, 0.0)), (30, 48.02, (0.0, 1.0, 0.0)))
_PAPER_COIL_S_MM = 72.9


def is_paper_prototype(catheter: Catheter, rtol: float = 1e-9) -> bool:
    """True when ``catheter`` is the paper's prototype (Table III: tube, one coil set at 72.9 mm, its
    three coils) in a 3 T field. Reference numbers of the paper (e.g. its solve times) apply only then."""
    t = catheter.tube
    tube = (t.outer_diameter_mm, t.inner_diameter_mm, t.length_mm, t.youngs_modulus_mpa, t.shear_modulus_mpa)
    if catheter.segments or not np.allclose(tube, _PAPER_TUBE, rtol=rtol, atol=0.0) or len(catheter.coil_sets) != 1:
        return False
    cs = catheter.coil_sets[0]
    coils = tuple((c.turns, c.area_mm2, tuple(np.asarray(c.axis_body, float) / np.linalg.norm(c.axis_body))) for c in cs.coils)
    same = len(coils) == 3 and all(a[0] == b[0] and np.isclose(a[1], b[1], rtol=rtol) and np.allclose(a[2], b[2])
                                   for a, b in zip(coils, _PAPER_COILS))
    return same and np.isclose(cs.s_mm, _PAPER_COIL_S_MM, rtol=rtol) and np.isclose(np.linalg.norm(catheter.b0), 3.0, rtol=rtol)
