"""Statistics of correlated samples (docs/statistics.md): the fixed-count block error, the
standard error and the jackknife error of block estimates, the integrated autocorrelation time
(Sokal windowing) with the standard error of the mean from it, and blocks sized by tau."""

from __future__ import annotations

import math
from dataclasses import dataclass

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


# --------------------------------------------------------------------------- autocorrelation time

SOKAL_C = 5.0  # window constant c of Sokal's automatic windowing (W >= c tau_int(W))


def autocorrelation(x) -> np.ndarray:
    """Normalised autocorrelation rho(k), k = 0..N-1, of a series about its sample mean, by FFT
    (zero-padded to at least 2N, so no wrap-around). Lag k is normalised by its N - k products
    (unbiased for a known mean); rho(0) = 1. A constant series gives rho = [1, 0, 0, ...]."""
    x = np.asarray(x, float)
    n = len(x)
    if n < 2:
        raise ValueError(f"autocorrelation needs at least 2 samples, got {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError("autocorrelation: the series has non-finite values (NaN or inf); drop them first")
    y = x - x.mean()
    m = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(y, m)
    c = np.fft.irfft(f * np.conj(f), m)[:n] / (n - np.arange(n))
    if c[0] <= 0:
        out = np.zeros(n)
        out[0] = 1.0
        return out
    return c / c[0]


@dataclass(frozen=True)
class AutocorrTime:
    """Integrated autocorrelation time of a series, in SAMPLES (multiply by the sample spacing,
    e.g. the strain between rows, for strain units: `in_units`).

    tau_int = 1/2 + sum_{k=1..W} rho(k) (white noise: 1/2, so that the variance of the mean of N
    samples is sigma^2 2 tau_int / N). W: Sokal's window, the smallest W >= c tau_int(W).
    tau_err: the Madras-Sokal estimate sqrt(2 (2W + 1) / N) tau_int. converged: such a W was
    found below N / 4 and N >= 50 tau_int (else note says why and the numbers are rough).
    se: standard error of the mean, sqrt(S_hat / (N - 2W - 1)) with S_hat = C(0) + 2 sum_{1..W} C(k)
    (-> sigma^2 2 tau_int): about the sample mean each C(k) is low by var(mean) = S / N, and the
    N - 2W - 1 undoes that to first order; tau_int is corrected alike (S / 2 (C(0) + S / N)).
    se_err: its error (half tau's relative error)."""

    tau_int: float
    tau_err: float
    window: int
    n: int
    variance: float
    se: float
    se_err: float
    converged: bool
    note: str | None = None

    def in_units(self, spacing: float) -> tuple[float, float]:
        """(tau_int, tau_err) in the units of `spacing` (the step between samples, e.g. strain)."""
        if not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"in_units: the sample spacing must be a finite number > 0, got {spacing!r}")
        return self.tau_int * spacing, self.tau_err * spacing


def autocorr_time(x, c: float = SOKAL_C, trend_terms: int = 1) -> AutocorrTime:
    """Integrated autocorrelation time of `x` (samples) by Sokal's automatic windowing with an
    FFT autocorrelation; see AutocorrTime. Needs at least 8 finite samples. trend_terms: how many
    slowly varying terms were fitted out of x before (1: its mean, done here; 2: the residuals
    of a straight-line fit): each lowers the autocovariances by about S / N, undone the same way."""
    x = np.asarray(x, float)
    n = len(x)
    if n < 8:
        raise ValueError(f"autocorr_time needs at least 8 samples, got {n}")
    if not (math.isfinite(c) and c > 0):
        raise ValueError(f"autocorr_time: the window constant c must be > 0 (Sokal: 4 to 10), got {c!r}")
    if trend_terms not in (1, 2, 3):
        raise ValueError(f"autocorr_time: trend_terms must be 1 (the mean), 2 (a line) or 3 (a parabola), got {trend_terms!r}")
    rho = autocorrelation(x)
    var = float(np.var(x))
    taus = 0.5 + np.cumsum(rho[1:])  # taus[W - 1] = tau_int(W)
    w_all = np.arange(1, n)
    ok = w_all >= c * taus
    notes = []
    if np.any(ok):
        w = int(w_all[np.argmax(ok)])
    else:
        w = n - 1
    tau = float(taus[w - 1])
    dof = n - trend_terms * (2 * w + 1)
    if dof > 0:  # about the sample mean each C(k) is low by var(mean) = S / N: S_hat = S (1 - (2W + 1) / N)
        S = max(var * 2.0 * tau, 0.0) * n / dof
        se = math.sqrt(S / n)
        tau = S / (2.0 * (var + trend_terms * S / n)) if var > 0 else tau  # and C(0) low by S / N
    else:
        se = math.nan
    tau_err = math.sqrt(2.0 * (2 * w + 1) / n) * abs(tau)
    converged = bool(np.any(ok)) and w < n / 4 and n >= 50 * tau
    if not np.any(ok):
        notes.append(f"no window W >= {c:g} tau_int(W) below N = {n}: the series is shorter than its correlation")
    elif w >= n / 4:
        notes.append(f"the window W = {w} is not below N/4 = {n / 4:g}: the series is too short for its correlation")
    if tau < 0.5:
        # anticorrelated: tau_int keeps its estimate, but the error is floored at tau_int = 1/2, the
        # independent-sample error sigma / sqrt(N) (an alternating series would otherwise give se = 0,
        # a known sigma of 0 in any test downstream)
        se_ind = math.sqrt(var / (n - trend_terms)) if var > 0 else 0.0
        if math.isfinite(se) and se < se_ind:
            se = se_ind
        notes.append(f"tau_int = {tau:.3g} < 1/2: anticorrelated samples; the error is floored at tau_int = 1/2 "
                     "(the independent-sample error sigma / sqrt(N))")
    if n < 50 * max(tau, 0.5) and np.any(ok):
        notes.append(f"N = {n} is fewer than 50 tau_int = {50 * max(tau, 0.5):.0f} samples: tau_int and the error are rough")
    se_err = 0.5 * se * math.sqrt(2.0 * (2 * w + 1) / n)  # half tau's relative error (also where tau is floored)
    return AutocorrTime(tau, tau_err, w, n, var, se, se_err, converged, "; ".join(notes) or None)


def detrended_autocorr_time(y, x=None, degree: int = 1) -> tuple[AutocorrTime, np.ndarray]:
    """autocorr_time of y less its least-squares polynomial of `degree` in x (default: the sample
    index), with trend_terms = degree + 1; returns it and the residuals."""
    y = np.asarray(y, float)
    x = np.arange(len(y), dtype=float) if x is None else np.asarray(x, float)
    resid = y - np.polyval(np.polyfit(x, y, degree), x)
    return autocorr_time(resid, trend_terms=degree + 1), resid


def sem_tau(x, c: float = SOKAL_C) -> float:
    """Standard error of the mean of a correlated series, sqrt(sigma^2 2 tau_int / N) (autocorr_time)."""
    return autocorr_time(x, c).se


# --------------------------------------------------------------------------- blocks sized by tau

MIN_BLOCK_TAU = 10.0  # block length in tau_int: the block variance is low by ~ tau / b (docs/statistics.md)
MIN_BLOCKS = 5


@dataclass(frozen=True)
class BlockError:
    """Standard error of the mean from contiguous block means, blocks of >= min_block_tau tau_int
    samples. se is None (with note) when fewer than min_blocks such blocks fit. dof = blocks - 1:
    with few blocks, +-se is a Student-t interval of that many degrees of freedom."""

    se: float | None
    blocks: int
    block_length: int
    tau_int: float
    note: str | None = None

    @property
    def dof(self) -> int:
        return max(self.blocks - 1, 0)


def block_error_tau(x, tau_int: float | None = None, *, min_block_tau: float = MIN_BLOCK_TAU,
                    min_blocks: int = MIN_BLOCKS, max_blocks: int = 20) -> BlockError:
    """Block standard error with the block count chosen from tau_int (samples; measured by
    autocorr_time when not given): blocks = min(max_blocks, N // ceil(min_block_tau * max(tau, 1/2))).
    Returns se None, and says so, when fewer than min_blocks blocks fit (rather than the
    misleading number fixed-count blocks give for a series shorter than its correlation)."""
    x = np.asarray(x, float)
    n = len(x)
    if not np.all(np.isfinite(x)):
        raise ValueError("block_error_tau: the series has non-finite values (NaN or inf); drop them first")
    if min_block_tau <= 0 or min_blocks < 2 or max_blocks < min_blocks:
        raise ValueError(f"block_error_tau: need min_block_tau > 0, min_blocks >= 2, max_blocks >= min_blocks "
                         f"(got {min_block_tau}, {min_blocks}, {max_blocks})")
    if tau_int is None:
        if n < 8:
            return BlockError(None, 0, 0, math.nan, f"{n} samples: too few to measure tau_int (at least 8)")
        tau_int = autocorr_time(x).tau_int
    if not math.isfinite(tau_int):
        return BlockError(None, 0, 0, tau_int, "tau_int is not finite")
    b = int(math.ceil(min_block_tau * max(tau_int, 0.5)))
    nb = min(max_blocks, n // b) if b > 0 else 0
    if nb < min_blocks:
        return BlockError(None, nb, b, tau_int,
                          f"only {nb} block(s) of {b} samples (>= {min_block_tau:g} tau_int, tau_int = {tau_int:.3g}) "
                          f"fit in {n} samples, fewer than {min_blocks}: no block error (run longer)")
    used = nb * (n // nb)  # equal blocks from the end (the steady part), the first n % nb samples unused
    m = x[n - used:].reshape(nb, -1).mean(axis=1)
    return BlockError(float(m.std(ddof=1) / math.sqrt(nb)), nb, used // nb, tau_int)


def best_curve_fit(model, x, y, sigma, starts, bounds, maxfev: int):
    """scipy curve_fit (absolute_sigma) from each start p0 in `starts`; the fit of the smallest chi2.
    Returns (p, cov, chi2, None), or (None, None, None, the last error) when no start converged."""
    from scipy.optimize import curve_fit

    best, why = None, "no start converged"
    for p0 in starts:
        try:
            p, cov = curve_fit(model, x, y, p0=p0, sigma=sigma, absolute_sigma=True, bounds=bounds, maxfev=maxfev)
        except (RuntimeError, ValueError) as exc:
            why = str(exc)
            continue
        c2 = float(np.sum(((y - model(x, *p)) / sigma) ** 2))
        if best is None or c2 < best[2]:
            best = (p, cov, c2)
    return (*best, None) if best is not None else (None, None, None, why)
