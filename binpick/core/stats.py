"""The intervals every figure carries, defined once: Student t over episodes, and for a proportion pooled over the
trials of many episodes, an interval that takes the episodes as the units (`pooled`), never narrower than Wilson's."""

from __future__ import annotations

import math

from scipy import stats

Z95 = 1.959963984540054


def mean_ci(values: list[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and the half-width of its t confidence interval; the half-width is nan below 2 values."""
    n = len(values)
    if n == 0:
        return math.nan, math.nan
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return mean, float(stats.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float, float]:
    """A proportion and its Wilson score interval (lo, hi); nan for n = 0."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, centre - half, centre + half


def pooled(successes: list[int], trials: list[int], level: float = 0.95) -> tuple[float, float, float]:
    """A proportion pooled over groups' trials (an episode's attempts) and its interval with the groups as the
    units: the ratio estimator's linearised variance (Cochran, Sampling Techniques, 1977, ch. 6) with Student t
    on n - 1 degrees of freedom, widened to Wilson's over the pooled trials where that is wider (the trials' own
    chance, the floor where a few groups happen to agree). One episode's attempts share its pile, so Wilson's
    interval alone, which takes them as independent, is too narrow: on the headline's five seeds, [0.737, 0.857]
    against [0.710, 0.897]. nan for no trials."""
    n, total = len(trials), sum(trials)
    if total == 0:
        return math.nan, math.nan, math.nan
    p, lo, hi = wilson(sum(successes), total)
    if n < 2:
        return p, lo, hi
    residual = sum((s - p * t) ** 2 for s, t in zip(successes, trials))
    se = math.sqrt(n / (n - 1) * residual) / total
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * se
    return p, max(0.0, min(lo, p - half)), min(1.0, max(hi, p + half))
