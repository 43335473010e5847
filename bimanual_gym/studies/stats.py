"""Small-sample statistics of the simulated studies: Student's t distribution, confidence
intervals of a mean and the paired t test, in plain numpy (scipy is not a dependency).

Checked in tests/test_study_000.py against tabulated t quantiles and, where scipy is installed,
against ``scipy.stats``. Study 003's ANOVA
(``assistance_003.anova_p``) uses :func:`betai` too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (Lentz; Numerical Recipes §6.4)."""
    tiny, qab, qap, qam = 1e-300, a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        for aa in (
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-14:
            break
    return h


def betai(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta function I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """P(T <= t) of Student's t with ``df`` degrees of freedom."""
    if not df > 0:
        raise ValueError(f"df must be > 0, got {df}")
    tail = 0.5 * betai(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, df: float) -> float:
    """The t with P(T <= t) = ``p`` (bisection on :func:`t_cdf`, to 1e-10)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must lie in (0, 1), got {p}")
    lo, hi = -1.0, 1.0
    while t_cdf(lo, df) > p:
        lo *= 2.0
    while t_cdf(hi, df) < p:
        hi *= 2.0
    while hi - lo > 1e-10 * max(1.0, abs(hi)):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if t_cdf(mid, df) < p else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class MeanCI:
    """A sample mean with its two-sided t confidence interval (NaN bounds for n < 2)."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        if self.n == 0:
            return "–"
        if not math.isfinite(self.low):
            return f"{self.mean:.1f}"
        return f"{self.mean:.1f} [{self.low:.1f}, {self.high:.1f}]"


def mean_ci(values: Sequence[float], level: float = 0.95) -> MeanCI:
    """Mean of ``values`` and its ``level`` t interval (mean ± t_{(1+level)/2, n-1} s / √n)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return MeanCI(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if x.size < 2:
        return MeanCI(mean, math.nan, math.nan, 1)
    half = t_quantile(0.5 + level / 2.0, x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return MeanCI(mean, mean - half, mean + half, int(x.size))


@dataclass(frozen=True)
class PairedT:
    """Paired t test of a - b: the mean difference with its CI, t and the two-sided p."""

    difference: MeanCI
    t: float
    p: float


def paired_t(a: Sequence[float], b: Sequence[float], level: float = 0.95) -> PairedT:
    """Student's paired t test of the differences ``a - b`` (NaN t and p for fewer than two
    pairs; p = 0 or NaN when every difference is the same: t is infinite or undefined)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same shape, got {a.shape} and {b.shape}")
    d = a - b
    ci = mean_ci(d, level)
    if d.size < 2:
        return PairedT(ci, math.nan, math.nan)
    sd = float(d.std(ddof=1))
    if sd == 0.0:
        return PairedT(
            ci,
            math.copysign(math.inf, ci.mean) if ci.mean else math.nan,
            0.0 if ci.mean else math.nan,
        )
    t = ci.mean / (sd / math.sqrt(d.size))
    df = d.size - 1
    return PairedT(ci, t, betai(df / 2.0, 0.5, df / (df + t * t)))  # 2 P(T > |t|)
