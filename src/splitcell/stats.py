"""Statistics of correlated samples: one block error for time series, the standard error and
the jackknife error of block estimates."""

from __future__ import annotations

import math

import numpy as np


def block_count(n: int, blocks: int = 10) -> int:
    """Blocks of a series of n samples: `blocks`, or n // 2 (at least 2) when n < 2 blocks."""
    return blocks if n >= 2 * blocks else max(2, n // 2)


def contiguous_blocks(n: int, blocks: int = 10) -> list[np.ndarray]:
    """Row indices of the block_count(n, blocks) contiguous blocks of n samples."""
    return np.array_split(np.arange(n), block_count(n, blocks))


def block_error(x: np.ndarray, blocks: int = 10) -> float:
    """Standard error of the mean from `blocks` contiguous block means (correlated samples)."""
    x = np.asarray(x, float)
    if len(x) < 4:
        return float("nan")
    m = np.array([b.mean() for b in np.array_split(x, block_count(len(x), blocks))])
    return float(m.std(ddof=1) / math.sqrt(len(m)))


def ratio_of_means(num, den, blocks) -> tuple[float, float | None]:
    """R = mean(num) / mean(den) over the rows of `blocks` (index arrays of consecutive rows) and
    its standard error propagated from the block means to first order, the covariance of
    numerator and denominator included: the standard error of the block residuals
    (a_b - R c_b) / C, a_b and c_b the block means, C the mean of den. (The error of a mean of
    per-row ratios, or of block ratios, belongs to another estimator.) Error None with fewer
    than 2 blocks; value NaN when mean(den) is 0."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    rows = np.concatenate([np.asarray(b, int) for b in blocks]) if len(blocks) else np.zeros(0, int)
    if len(rows) == 0:
        return math.nan, None
    A, C = float(np.mean(num[rows])), float(np.mean(den[rows]))
    if C == 0:
        return math.nan, None
    R = A / C
    resid = [(float(np.mean(num[b])) - R * float(np.mean(den[b]))) / C for b in blocks if len(b)]
    return R, se(resid)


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
