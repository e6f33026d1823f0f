"""Uncertainty of the comparison metrics: is one model really better than another on these frames?

- :func:`bootstrap_ci`: percentile bootstrap over frames (seeded) of a statistic of each
  model's per-frame errors (mean, max), batched over all resamples at once.
- :func:`sign_flip_test`: paired differences of two models on the same frames; the
  sign-flip permutation test of a zero mean difference (exact enumeration for ≤ 16
  frames, else seeded Monte Carlo), with a bootstrap interval of the mean difference.

Frames are the unit of resampling: each measured frame is one experiment condition, and
its reconstruction noise is what the intervals carry.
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
    the bootstrap quantiles at α′ = Φ(√(n/(n−1)) · t_{α/2, n−1}) instead, which restores
    nominal coverage for means (tested).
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


@dataclass
class PairedTest:
    """Model a against model b on their common frames: mean of (a − b), its interval, the p-value."""

    a: str
    b: str
    n_frames: int
    mean_diff: float
    ci: tuple[float, float]
    p_value: float

    @property
    def significant(self) -> bool:
        return bool(self.p_value < 0.05 and np.isfinite(self.ci[0]) and (self.ci[0] > 0 or self.ci[1] < 0))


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
                   seed: int = 0, level: float = 0.95) -> PairedTest:
    """:class:`PairedTest` of per-frame errors ``ea`` against ``eb`` on the frames where both are finite."""
    ok = np.isfinite(ea) & np.isfinite(eb)
    d = np.asarray(ea, float)[ok] - np.asarray(eb, float)[ok]
    return PairedTest(a_label, b_label, int(d.size), float(d.mean()) if d.size else float("nan"),
                      bootstrap_ci(d, "mean", n_boot, seed, level), sign_flip_pvalue(d, seed=seed))
