"""Interval estimates the experiments' reports share (numpy)."""

import math

import numpy as np

Z95 = 1.959963984540054  # the standard normal 97.5 % quantile


def mean_ci(x: np.ndarray, *, z: float = Z95) -> tuple[float, float, float]:
    """Mean and its normal-approximation 95 % interval (mean - z se, mean + z se)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    se = x.std(ddof=1) / math.sqrt(x.size) if x.size > 1 else 0.0
    return float(x.mean()), float(x.mean() - z * se), float(x.mean() + z * se)


def wilson(k: int, n: int, *, z: float = Z95) -> tuple[float, float]:
    """Wilson score 95 % interval of a rate k / n (NaNs when n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # exactly 0 / 1 at k = 0 / n (where c -+ h round a few ulps inside), clipped elsewhere
    lo = 0.0 if k == 0 else max(0.0, c - h)
    hi = 1.0 if k == n else min(1.0, c + h)
    return lo, hi
