"""The two intervals every figure carries, defined once: Student t over episodes, Wilson over pooled trials."""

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
