"""Uncertainty of the comparison metrics: is one model really better than another on these frames?

- :func:`bootstrap_ci`: expanded percentile bootstrap over frames (seeded) of a statistic of each
  model's per-frame errors, batched over all resamples at once.
- :func:`error_interval`: the interval of a model's *true* mean error: the bootstrap interval widened by the
  measurement's own tip uncertainty u and clipped at 0 (errors are norms), so an exact model's interval can
  contain its true error 0.
- :func:`sign_flip_test`: paired differences of two models on the same frames; the sign-flip permutation
  test of a zero mean difference (exact enumeration for ≤ 16 frames, else seeded Monte Carlo), with a
  bootstrap interval of the mean difference. A ranking is significant only when that interval lies beyond
  the practical margin (default 2u: a systematic measurement error c shared by all frames moves each
  frame's difference of tip errors by at most 2|c|, by the triangle inequality, which pairing cannot remove).

Frames are the unit of resampling: each measured frame is one experiment condition, and its random
reconstruction noise is what the bootstrap intervals carry; the frame-common part is carried by u and the
margin. Maxima get no interval (a bootstrap of a maximum never exceeds the sample maximum: it cannot cover).
Measured coverage (tests/test_uncertainty.py, test_compare_uncertainty.py): docs/identify.md, "compare".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATS = {"mean": lambda x, axis: np.mean(x, axis=axis), "max": lambda x, axis: np.max(x, axis=axis)}


def resample_indices(n: int, n_boot: int, seed: int) -> np.ndarray:
    """(n_boot, n) frame indices drawn with replacement."""
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


def bootstrap_ci(x: np.ndarray, stat: str = "mean", n_boot: int = 2000, seed: int = 0,
                 level: float = 0.95) -> tuple[float, float]:
    """Expanded percentile bootstrap interval of ``stat`` over the finite values of ``x``; NaNs if fewer than 2.

    The plain percentile interval is too narrow for the few frames of an experiment (it
    uses the n-divisor variance and normal rather than t quantiles: ~89 % coverage at
    n = 30 for a nominal 95 %). The expanded percentile interval (Hesterberg, 2015) takes
    the bootstrap quantiles at α′ = Φ(√(n/(n−1)) · t_{α/2, n−1}) instead. Measured coverage of
    a nominal 95 % interval of a mean (1000 seeded repetitions, 1000 resamples; issue 28):
    normal errors 92.1 / 95.3 / 93.5 % at n = 8 / 16 / 30; skewed (gamma, shape 2) 90.9 / 93.3 /
    92.0 %; the audit of issue 28 measured 88.7–91.3 % for skewed errors. It does not restore
    nominal coverage, and it assumes frames independent (frame-common errors: :func:`error_interval`,
    the margin). Below ``MIN_BOOTSTRAP_FRAMES`` frames :func:`small_sample_warnings` warns.
    """
    from scipy.stats import norm
    from scipy.stats import t as student_t

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    n = x.size
    if n < 2:
        return float("nan"), float("nan")
    b = STATS[stat](x[resample_indices(n, n_boot, seed)], axis=1)
    a = norm.cdf(np.sqrt(n / (n - 1)) * student_t.ppf((1 - level) / 2, n - 1))
    lo, hi = np.quantile(b, [a, 1 - a])
    return float(lo), float(hi)


MIN_BOOTSTRAP_FRAMES = 10
"""Fewer frames than this: a bootstrap interval is reported with a warning (its coverage falls short)."""
DEFAULT_TIP_UNCERTAINTY_MM = 0.06
"""The measurement's tip uncertainty u when the shape set carries no per-point covariance: reconstruct's
largest tip error against the truth on the synthetic sample experiment (0.062 mm; docs/identify.md, compare)."""
CHI3_95 = 2.7955
"""sqrt of the 95 % quantile of χ² with 3 degrees of freedom: a 3-D Gaussian error's 95 % radius in σ."""


def tip_uncertainty(cov_mm2: np.ndarray | None, valid: np.ndarray | None = None) -> tuple[float, str]:
    """(u, where it comes from): a 95 % bound of the measured tip's 3-D error, u = 2.80 · median_t sqrt(tr C_t / 3)
    from the shape set's per-point covariance at the tip (T, S, 3, 3), never below DEFAULT_TIP_UNCERTAINTY_MM
    (the covariance is a lower bound at the tip: it does not hold the end search's systematic error, docs/vision.md),
    and that floor without a covariance."""
    if cov_mm2 is None:
        return DEFAULT_TIP_UNCERTAINTY_MM, ("reconstruct's tip-error floor on synthetic rigs (the shape set has no "
                                            "per-point covariance)")
    C = np.asarray(cov_mm2, float)[:, -1]
    if valid is not None:
        C = C[np.asarray(valid, bool)]
    sig = np.sqrt(np.clip(np.trace(C, axis1=-2, axis2=-1), 0, None) / 3.0)
    sig = sig[np.isfinite(sig)]
    if not sig.size:
        return DEFAULT_TIP_UNCERTAINTY_MM, "reconstruct's tip-error floor (no finite tip covariance)"
    u = float(CHI3_95 * np.median(sig))
    if u < DEFAULT_TIP_UNCERTAINTY_MM:
        return DEFAULT_TIP_UNCERTAINTY_MM, (f"reconstruct's tip-error floor on synthetic rigs (above the per-point "
                                            f"covariance's 95 % radius at the tip, {u:.3g} mm: a lower bound there)")
    return u, "the shape set's per-point covariance at the tip (95 % radius)"


def error_interval(x: np.ndarray, u: float, n_boot: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """Interval of a model's true mean error from its measured per-frame errors ``x`` ≥ 0 and the measurement's
    error bound ``u``: the true error of a frame lies within ±|n_t| ≤ u of the measured one (triangle
    inequality), so [max(0, lo − u), hi + u] with [lo, hi] the bootstrap interval of the measured mean."""
    lo, hi = bootstrap_ci(x, "mean", n_boot, seed, level)
    return (max(0.0, lo - u), hi + u) if np.isfinite(lo) else (lo, hi)


def small_sample_warnings(n: int, what: str) -> list[str]:
    """Warnings when ``n`` frames are too few for the bootstrap or for the sign-flip test to reach p < 0.05."""
    out = []
    if 0 < n < MIN_BOOTSTRAP_FRAMES:
        out.append(f"{what}: bootstrap over {n} frames (< {MIN_BOOTSTRAP_FRAMES}): the intervals fall short of their "
                   "nominal coverage")
    if 0 < n <= 5:
        out.append(f"{what}: {n} frames: the sign-flip test cannot reach p < 0.05 (smallest p = {2 / 2**n:.3g})")
    return out


@dataclass
class PairedTest:
    """Model a against model b on their common frames: mean of (a − b), its interval, the p-value, and the
    practical margin the interval must clear for the ranking to count (mm)."""

    a: str
    b: str
    n_frames: int
    mean_diff: float
    ci: tuple[float, float]
    p_value: float
    margin: float = 0.0

    @property
    def significant(self) -> bool:
        """p < 0.05 and the interval of the mean difference entirely beyond ±margin."""
        m = self.margin
        return bool(self.p_value < 0.05 and np.isfinite(self.ci[0]) and (self.ci[0] > m or self.ci[1] < -m))


def sign_flip_pvalue(d: np.ndarray, n_perm: int = 20000, seed: int = 0) -> float:
    """Two-sided p-value of H0: the paired differences ``d`` are symmetric about 0.

    Under H0 every sign pattern is equally likely; the p-value is the share of sign
    patterns whose |mean| reaches the observed one (all 2ⁿ patterns for n ≤ 16, else
    ``n_perm`` seeded random ones, counting the observed pattern).
    """
    d = np.asarray(d, float)
    n = d.size
    if n == 0:
        return float("nan")
    obs = abs(d.mean())
    tol = 1e-12 * max(1.0, np.abs(d).max())
    if n <= 16:
        signs = 1 - 2 * ((np.arange(2**n)[:, None] >> np.arange(n)) & 1)
        return float(np.mean(np.abs(signs @ d / n) >= obs - tol))
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(n_perm, n))
    return float((1 + np.sum(np.abs(signs @ d / n) >= obs - tol)) / (n_perm + 1))


def sign_flip_test(a_label: str, b_label: str, ea: np.ndarray, eb: np.ndarray, n_boot: int = 2000,
                   seed: int = 0, level: float = 0.95, margin: float = 0.0) -> PairedTest:
    """:class:`PairedTest` of per-frame errors ``ea`` against ``eb`` on the frames where both are finite
    (paired by frame), significant only beyond ``margin`` (mm)."""
    ok = np.isfinite(ea) & np.isfinite(eb)
    d = np.asarray(ea, float)[ok] - np.asarray(eb, float)[ok]
    return PairedTest(a_label, b_label, int(d.size), float(d.mean()) if d.size else float("nan"),
                      bootstrap_ci(d, "mean", n_boot, seed, level), sign_flip_pvalue(d, seed=seed), float(margin))
