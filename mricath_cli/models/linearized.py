"""Linearized (Gauss–Newton) uncertainty of a least-squares fit: the covariance from the Jacobian at the
optimum, flat directions, frame-clustered sandwich and jackknife, correlated pairs (used by ``identify``
and by the calibration intervals; see docs/identify.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LOAD_TOL = 0.05
"""A parameter whose unit vector has a component above this in a flat direction is non-identifiable."""


def linear_uncertainty(J: np.ndarray, r: np.ndarray, names: list[str], scales: np.ndarray, x_hat: np.ndarray,
                       theta_hat: np.ndarray, rcond: float = 1e-3, max_correlation: float = 0.98,
                       level: float = 0.95, clusters: np.ndarray | None = None, n_nuisance: int = 0,
                       jackknife: bool = False, common: np.ndarray | None = None,
                       common_sd: float = 0.0) -> Uncertainty:
    """Gauss–Newton covariance σ̂² (JᵀJ)⁻¹ through the SVD of the scaled Jacobian, flat and strongly
    correlated directions, and the identifiable combinations (module doc).

    ``clusters`` (N,) (the frame of each residual) switches to the cluster-robust sandwich
    c (JᵀJ)⁻¹ (Σ_t g_t g_tᵀ) (JᵀJ)⁻¹, g_t = J_tᵀ r_t, c = T/(T − 1) · (N − 1)/(N − p) (CR1), with
    Student's t on T − 1 degrees of freedom: it holds when the errors are correlated within a frame
    (a reconstruction's smooth errors along the curve), which the plain σ̂² (JᵀJ)⁻¹ assumes away.
    ``n_nuisance`` unknowns already profiled out of ``r`` and ``J`` (identify's common offsets) are taken
    off the degrees of freedom, N − p − n_nuisance.

    ``common`` (N, m): the modes M of an error shared by all frames (identify's frame-common error field),
    marginalized as a random effect e = M z + ε, z ~ N(0, σ_c² I): σ_c is the larger of the prior ``common_sd``
    and its estimate from the residuals by moments (:func:`common_variance`), and its spread
    σ_c² A JᵀM MᵀJ A (A = (JᵀJ)⁺) is added to the covariance: the part of the shared error that the
    parameters absorb, which no residual shows, bounded by the prior."""
    from scipy.stats import t as student

    N, F = J.shape
    dof = N - F - n_nuisance
    sigma = float(np.sqrt(r @ r / dof)) if dof > 0 else float("nan")
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    S0 = S[0] if S.size and S[0] > 0 else 1.0
    flat = S <= rcond * S0
    inv2 = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, S) ** 2)
    cov = sigma**2 * (Vt.T * inv2) @ Vt
    notes: list[str] = []
    method = "points"
    if clusters is not None:
        cov, dof, method = _frame_sandwich(J, r, clusters, Vt, inv2, cov, dof, names, notes, jackknife)
    sigma_common = common_est = float("nan")
    if common is not None:
        est, G = common_variance(J, r, common, Vt, inv2, S, flat, dof_plain=N - F - n_nuisance)
        sigma_common = max(est, float(common_sd))
        cov = cov + sigma_common**2 * G @ G.T
        method += " + common error"
        common_est = est
    cov_sub = cov.copy()
    ident = ~((np.abs(Vt[flat]) > LOAD_TOL).any(axis=0)) if flat.any() else np.ones(F, bool)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    std[~ident] = np.inf
    cov[~ident, :] = np.nan
    cov[:, ~ident] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    np.fill_diagonal(corr, np.where(ident, 1.0, np.nan))
    tq = float(student.ppf(0.5 + level / 2, dof)) if dof > 0 else float("inf")
    cond = float(S[0] / S[-1]) if S.size and S[-1] > 0 else float("inf")
    u = Uncertainty(sigma, dof, cov, std, corr, S, Vt, cond, ident, tq, flat=flat, covariance_subspace=cov_sub,
                    method=method, notes=notes, sigma_common=sigma_common, sigma_common_estimate=common_est)
    u.combinations = _flat_combinations(J, S, Vt, flat, names, scales, theta_hat, sigma, inv2)
    u.combinations += _correlated_pairs(u, names, scales, theta_hat, max_correlation,
                                        {n for c in u.combinations for n in c.parameters})
    for c in u.combinations:  # correlated ones keep their (wide, honest) intervals but are listed
        u.identifiable[[names.index(n) for n in c.parameters]] = False
    return u


# ---------------------------------------------------------------------------------------
# linearized uncertainty and identifiability
# ---------------------------------------------------------------------------------------
@dataclass
class Combination:
    """A non-identifiable set of parameters and the combination of them that the data fix."""

    kind: str  # "flat" or "correlated"
    parameters: list[str]
    coefficients: np.ndarray  # (len(parameters),) of the identifiable combination, per scaled parameter
    text: str  # the combination Σ c_j θ_j / scale_j, readable
    estimate: float
    std: float
    note: str


@dataclass
class Uncertainty:
    """Linearized uncertainty of the free parameters (scaled units unless named otherwise)."""

    sigma: float  # residual-based σ̂ (mm, weighted)
    dof: int
    covariance: np.ndarray  # (F, F) scaled; NaN rows/cols for non-identifiable parameters
    std: np.ndarray  # (F,) scaled; inf where non-identifiable
    correlation: np.ndarray  # (F, F)
    singular_values: np.ndarray  # (F,)
    singular_vectors: np.ndarray  # (F, F) rows: right singular vectors
    condition_number: float
    identifiable: np.ndarray  # (F,) bool
    t_quantile: float
    combinations: list[Combination] = field(default_factory=list)
    flat: np.ndarray | None = None  # (F,) bool per singular direction
    covariance_subspace: np.ndarray | None = None  # (F, F) the covariance on the non-flat directions (no NaN)
    method: str = "points"  # the covariance reported: points | frames | points (frames refused)
    notes: list[str] = field(default_factory=list)  # why the covariance differs from what was asked
    sigma_common: float = float("nan")  # σ_c of the marginalized frame-common error field (mm); NaN: none
    sigma_common_estimate: float = float("nan")  # its estimate from the residuals (σ_c is the larger of it and the prior)

    def combination_std(self, g: np.ndarray) -> float:
        """Standard error of the linear combination g·x (scaled units); inf when g loads a flat direction."""
        g = np.asarray(g, float)
        proj = self.singular_vectors @ g
        flat = np.zeros(proj.size, bool) if self.flat is None else self.flat
        if np.any(np.abs(proj[flat]) > LOAD_TOL * np.linalg.norm(g)):
            return float("inf")
        return float(np.sqrt(max(float(g @ self.covariance_subspace @ g), 0.0)))


def _combo_text(names, coef, scales) -> str:
    return " ".join(f"{'+' if c >= 0 else '−'}{abs(c):.3f}·{n}/{s:.4g}" for n, c, s in zip(names, coef, scales))


def _frame_sandwich(J, r, clusters, Vt, inv2, plain, dof, names, notes, jackknife=False):
    """The cluster-robust sandwich over frames (CR1, Student's t on T − 1), or the plain covariance when it
    cannot be trusted: with T ≤ F frames the sandwich has rank ≤ T − 1 < F and shrinks by construction
    (refused: the plain covariance is reported, and a note says so). A sandwich variance below the plain one
    is raised to it (the rows and columns rescaled, the correlations kept), and a note names the parameters:
    the sandwich is then only noise about the plain value, and its smaller value would be no reason to narrow."""
    labels = np.unique(clusters)
    T, (N, F) = labels.size, J.shape
    if T <= F:
        notes.append(f"fit.covariance frames needs more frames than free parameters ({T} ≤ {F}): "
                     "the plain (points) covariance is reported")
        return plain, dof, "points (frames refused)"
    A = (Vt.T * inv2) @ Vt
    if jackknife:  # CR3: each frame's score with its own leverage removed, (I − H_tt)⁻¹ r_t (Bell & McCaffrey 2002)
        g = []
        for c in labels:
            Jt, rt = J[clusters == c], r[clusters == c]
            M = np.eye(rt.size) - Jt @ A @ Jt.T
            g.append(Jt.T @ np.linalg.lstsq(M, rt, rcond=1e-10)[0])
        g = np.array(g)
        cov = ((T - 1) / T) * A @ (g.T @ g) @ A
    else:
        g = np.array([J[clusters == c].T @ r[clusters == c] for c in labels])  # (T, F)
        cov = (T / (T - 1)) * ((N - 1) / max(dof, 1)) * A @ (g.T @ g) @ A
    sd, sp = np.sqrt(np.clip(np.diag(cov), 0, None)), np.sqrt(np.clip(np.diag(plain), 0, None))
    low = (sd < sp) & (sp > 0)
    if low.any():
        k = np.where(low, sp / np.where(sd > 0, sd, 1.0), 1.0)
        cov = cov * np.outer(k, k)
        cov[np.ix_(low & (sd == 0), low & (sd == 0))] = plain[np.ix_(low & (sd == 0), low & (sd == 0))]
        notes.append("frame sandwich below the plain standard error for " + ", ".join(np.asarray(names)[low])
                     + ": raised to the plain one (a sandwich never narrows an interval)")
    return cov, T - 1, "frames_cr3" if jackknife else "frames"


def common_variance(J, r, M, Vt, inv2, S, flat, dof_plain: int) -> tuple[float, np.ndarray]:
    """(σ̂_c, G = A JᵀM) of a shared error e = M c + ε, c ~ N(0, σ_c² I), ε ~ N(0, σ² I): the estimates move by
    G c, so the error adds σ_c² G Gᵀ to their covariance.

    Method of moments on the residuals r = (I − H) e of the fit (H = J A Jᵀ its hat matrix): with
    K = Mᵀ(I − H)M, E‖r‖² = σ_c² tr K + σ² (N − p) and E‖Mᵀr‖² = σ_c² tr K² + σ² tr K — two linear equations
    in (σ_c², σ²), exact for this model whatever J and M are; σ_c² is clipped at 0. Only the part of M c that
    the parameters cannot absorb shows in r; the model (c isotropic in the modes) carries the estimate over to
    the part they absorb, which is what biases them."""
    M = np.asarray(M, float)
    U = J @ (Vt[~flat].T / S[~flat])  # the left singular vectors of the non-flat directions
    UM = U.T @ M
    K = M.T @ M - UM.T @ UM
    a1, a2 = float(np.trace(K)), float(np.sum(K * K))
    rr, m2 = float(r @ r), float(np.sum((M.T @ r) ** 2))
    n0 = max(dof_plain, 1)
    den = a2 - a1 * a1 / n0
    s2c = max((m2 - a1 * rr / n0) / den, 0.0) if den > 0 else 0.0
    A = (Vt.T * inv2) @ Vt
    return float(np.sqrt(s2c)), A @ (J.T @ M)


def _flat_combinations(J, S, Vt, flat, names, scales, theta_hat, sigma, inv2) -> list[Combination]:
    out = []
    for k in np.flatnonzero(flat):
        inv = np.flatnonzero(np.abs(Vt[k]) > LOAD_TOL)
        pn = [names[j] for j in inv]
        if inv.size == 1:
            out.append(Combination("flat", pn, np.ones(1), "", float("nan"), float("inf"),
                                   f"{pn[0]}: the shapes do not depend on it (relative singular value "
                                   f"{S[k] / max(S[0], 1e-300):.2g})"))
            continue
        _, s_sub, vt_sub = np.linalg.svd(J[:, inv], full_matrices=False)
        c = vt_sub[0] * np.sign(vt_sub[0][np.argmax(np.abs(vt_sub[0]))])
        full = np.zeros(Vt.shape[1])
        full[inv] = c
        proj = Vt @ full
        std = float("inf") if np.any(np.abs(proj[flat]) > LOAD_TOL) else float(sigma * np.sqrt((proj**2 * inv2).sum()))
        est = float(np.sum(c * theta_hat[inv] / scales[inv]))
        out.append(Combination("flat", pn, c, _combo_text(pn, c, scales[inv]), est, std,
                               f"only a combination of {', '.join(pn)} is seen (flat direction "
                               f"{_combo_text(pn, Vt[k][inv], scales[inv])})"))
    return out


def _correlated_pairs(u: Uncertainty, names, scales, theta_hat, max_corr, seen) -> list[Combination]:
    out = []
    F = len(names)
    for i in range(F):
        for j in range(i + 1, F):
            rho = u.correlation[i, j]
            if not (np.isfinite(rho) and abs(rho) > max_corr) or names[i] in seen or names[j] in seen:
                continue
            C = u.covariance[np.ix_([i, j], [i, j])]
            w, V = np.linalg.eigh(C)
            c = V[:, 0] * np.sign(V[np.argmax(np.abs(V[:, 0])), 0])
            pn = [names[i], names[j]]
            sc = scales[[i, j]]
            out.append(Combination("correlated", pn, c, _combo_text(pn, c, sc),
                                   float(np.sum(c * theta_hat[[i, j]] / sc)), float(np.sqrt(max(w[0], 0.0))),
                                   f"{pn[0]} and {pn[1]} are strongly correlated (ρ = {rho:+.3f}); "
                                   "each alone is poorly determined"))
    return out
