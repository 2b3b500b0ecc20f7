"""Statistics of correlated samples: one block error for time series, the standard error and
the jackknife error of block estimates."""

from __future__ import annotations

import math

import numpy as np


def block_error(x: np.ndarray, blocks: int = 10) -> float:
    """Standard error of the mean from `blocks` contiguous block means (correlated samples)."""
    x = np.asarray(x, float)
    if len(x) < 2 * blocks:
        blocks = max(2, len(x) // 2)
    if len(x) < 4:
        return float("nan")
    m = np.array([b.mean() for b in np.array_split(x, blocks)])
    return float(m.std(ddof=1) / math.sqrt(len(m)))


def se(values) -> float | None:
    """Standard error of the mean of block values (finite ones; None with fewer than 2)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if len(v) < 2:
        return None
    return float(np.std(v, ddof=1) / math.sqrt(len(v)))


def jackknife(values) -> float | None:
    """Leave-one-block-out jackknife error sqrt((k-1)/k sum (v_i - mean)^2) of k estimates."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    k = len(v)
    if k < 2:
        return None
    return float(math.sqrt((k - 1) / k * np.sum((v - v.mean()) ** 2)))


def max_err(*errs) -> float | None:
    """The largest of the given errors that are known."""
    e = [x for x in errs if x is not None and np.isfinite(x)]
    return max(e) if e else None
