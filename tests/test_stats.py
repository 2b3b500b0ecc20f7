"""The statistics of correlated series (splitcell.stats) against AR(1) series, whose
autocorrelation rho(k) = phi^k and integrated autocorrelation time tau_int = (1 + phi) / (2 (1 - phi))
are known: tau_int within its own error, the standard error of the mean covering the true mean
(0) in 68.3% of independent realisations (binomial bound), the fixed 10-block error under-covering
for a long correlation. Seeded; numpy and scipy only."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from splitcell.stats import (
    autocorr_time,
    autocorrelation,
    block_count,
    block_error,
    block_error_tau,
    contiguous_blocks,
    ratio_of_means,
    sem_tau,
)

P1 = math.erf(1 / math.sqrt(2))  # 0.6827: a +-1 sigma interval of a normal estimate


def ar1(rng, phi: float, n: int, m: int = 1) -> np.ndarray:
    """m stationary AR(1) series x_t = phi x_{t-1} + e_t (unit innovations), mean 0."""
    e = rng.standard_normal((m, n))
    e[:, 0] /= math.sqrt(1 - phi**2)
    return lfilter([1.0], [1.0, -phi], e, axis=1)


def tau_true(phi: float) -> float:
    return (1 + phi) / (2 * (1 - phi))


def binomial_band(p: float, m: int, k: float = 3.0) -> tuple[float, float]:
    s = math.sqrt(p * (1 - p) / m)
    return p - k * s, p + k * s


def test_autocorrelation_of_ar1_is_phi_to_the_k():
    """rho(k) within 4 of Bartlett's standard errors of phi^k (AR(1): var rho(k) =
    [(1 + phi^2)(1 - phi^2k) / (1 - phi^2) - 2k phi^2k] / N)."""
    phi, n = 0.8, 200_000
    x = ar1(np.random.default_rng(1), phi, n)[0]
    rho = autocorrelation(x)
    assert rho[0] == pytest.approx(1.0)
    for k in range(1, 15):
        var = ((1 + phi**2) * (1 - phi ** (2 * k)) / (1 - phi**2) - 2 * k * phi ** (2 * k)) / n
        assert abs(rho[k] - phi**k) < 4 * math.sqrt(var), (k, rho[k], phi**k)


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9, 0.97])
def test_tau_int_of_ar1_within_its_error(phi):
    """20 series of 20000 samples: the mean tau_int within 3 standard errors (tau_err / sqrt(20))
    of (1 + phi) / (2 (1 - phi)); the scatter between series matches the reported tau_err within
    a factor 1.5 (Madras-Sokal's formula is an approximation)."""
    m, n = 20, 20_000
    X = ar1(np.random.default_rng(int(phi * 100) + 2), phi, n, m)
    res = [autocorr_time(x) for x in X]
    taus = np.array([r.tau_int for r in res])
    errs = np.array([r.tau_err for r in res])
    t = tau_true(phi)
    assert all(r.converged for r in res), [r.note for r in res if not r.converged]
    assert abs(taus.mean() - t) < 3 * errs.mean() / math.sqrt(m), (taus.mean(), t, errs.mean())
    ratio = taus.std(ddof=1) / errs.mean()
    assert 1 / 1.5 < ratio < 1.5, (ratio, taus.std(ddof=1), errs.mean())
    # the window is Sokal's: the smallest W >= 5 tau_int(W)
    r = res[0]
    assert r.window >= 5 * 0.9 * r.tau_int


def test_standard_error_covers_the_mean_and_ten_blocks_do_not():
    """4000 AR(1) series, phi = 0.97 (tau_int = 32.8 samples), 2000 samples each (61 tau_int):
    |mean| < se in 68.3% of them within the 3-sigma binomial band for sqrt(sigma^2 2 tau_int / N);
    the fixed 10-block error (blocks of 200 samples, 6 tau_int) falls below the band: its block
    means are correlated, its variance low by ~ tau_int / block."""
    m, n = 4000, 2000
    X = ar1(np.random.default_rng(11), 0.97, n, m)
    mean = X.mean(axis=1)
    se_tau = np.array([sem_tau(x) for x in X])
    se_10 = np.array([block_error(x) for x in X])
    cov_tau = float(np.mean(np.abs(mean) < se_tau))
    cov_10 = float(np.mean(np.abs(mean) < se_10))
    lo, hi = binomial_band(P1, m)
    assert lo < cov_tau < hi, f"tau_int standard error covers {cov_tau:.3f}, expected {P1:.3f} in ({lo:.3f}, {hi:.3f})"
    assert cov_10 < lo, f"10-block error covers {cov_10:.3f}: not below the band ({lo:.3f})"


def test_standard_error_coverage_short_correlation():
    """The same coverage for phi = 0.5 (tau_int 1.5), 4000 series of 500 samples."""
    m = 4000
    X = ar1(np.random.default_rng(12), 0.5, 500, m)
    cov = float(np.mean(np.abs(X.mean(axis=1)) < np.array([sem_tau(x) for x in X])))
    lo, hi = binomial_band(P1, m)
    assert lo < cov < hi, (cov, lo, hi)


def test_block_error_tau_refuses_short_series():
    """Fewer than 5 blocks of 10 tau_int fit: no number, and the note says so."""
    x = ar1(np.random.default_rng(3), 0.97, 1000)[0]  # 30 tau_int: 3 blocks of 10 tau_int at most
    b = block_error_tau(x, tau_int=tau_true(0.97))
    assert b.se is None and b.blocks < 5 and "fewer than 5" in b.note
    b = block_error_tau(np.arange(5.0))
    assert b.se is None and "too few" in b.note


def test_block_error_tau_longer_blocks_cover_better():
    """Blocks sized by tau (>= 10 tau_int, at most 20 blocks) cover the mean better than
    blocks of 2 tau_int (100+ of them), whose means are correlated: the difference of the two
    coverages exceeds 3 of its binomial standard errors. With the true tau_int given."""
    m, n, phi = 2000, 8000, 0.9
    X = ar1(np.random.default_rng(5), phi, n, m)
    mean = X.mean(axis=1)
    t = tau_true(phi)
    a = [block_error_tau(x, t) for x in X]
    b = [block_error_tau(x, t, min_block_tau=2.0, max_blocks=10_000) for x in X]
    assert all(r.se is not None and r.blocks == 20 for r in a)
    assert all(r.blocks > 100 for r in b)
    ca = np.mean([abs(u) < r.se for u, r in zip(mean, a)])
    cb = np.mean([abs(u) < r.se for u, r in zip(mean, b)])
    assert ca - cb > 3 * math.sqrt(2 * P1 * (1 - P1) / m), (ca, cb)


def test_block_error_tau_agrees_with_the_tau_error():
    """On one long series the two estimators agree within their errors (the block error's own
    relative error sqrt(1 / (2 (blocks - 1))))."""
    x = ar1(np.random.default_rng(8), 0.9, 100_000)[0]
    a = autocorr_time(x)
    b = block_error_tau(x, a.tau_int)
    rel = math.sqrt(1 / (2 * b.dof))
    assert abs(b.se - a.se) < 3 * math.hypot(a.se_err, rel * b.se), (a.se, a.se_err, b.se, rel)


def test_white_noise_and_units():
    """White noise: tau_int = 1/2, se = sigma / sqrt(N); tau in strain units by the spacing."""
    x = np.random.default_rng(4).standard_normal(50_000)
    a = autocorr_time(x)
    assert abs(a.tau_int - 0.5) < 3 * a.tau_err
    assert a.se == pytest.approx(x.std() / math.sqrt(len(x)), rel=3 * a.se_err / a.se)
    tau_s, err_s = a.in_units(0.002)
    assert tau_s == pytest.approx(a.tau_int * 0.002) and err_s == pytest.approx(a.tau_err * 0.002)
    with pytest.raises(ValueError, match="spacing"):
        a.in_units(0.0)


def test_unconverged_is_flagged():
    """A series of 10 tau_int: not converged, and the note says why."""
    a = autocorr_time(ar1(np.random.default_rng(9), 0.97, 330)[0])
    assert not a.converged and a.note


def test_bad_series_raise_clear_errors():
    with pytest.raises(ValueError, match="non-finite"):
        autocorr_time(np.array([1.0, 2.0, np.nan] * 5))
    with pytest.raises(ValueError, match="at least 8"):
        autocorr_time(np.ones(5))
    with pytest.raises(ValueError, match="trend_terms"):
        autocorr_time(np.ones(20), trend_terms=0)
    c = autocorr_time(np.ones(20))  # constant: no variance, no error
    assert c.se == 0.0


# stats.ratio_of_means: the one mu_wall estimator (summary.json and results.json), checked against
# an exact ratio and against the scatter of independent realisations of a correlated series.


def test_exact_ratio_has_zero_error():
    """tau = mu sigma row by row: R = mu, and every block residual a_b - R c_b vanishes."""
    rng = np.random.default_rng(1)
    sig = 100.0 + 10.0 * rng.standard_normal(200)
    R, e = ratio_of_means(0.37 * sig, sig, contiguous_blocks(len(sig)))
    assert math.isclose(R, 0.37, rel_tol=1e-14)
    assert e < 1e-14


def test_error_matches_the_scatter_of_realisations():
    """AR(1) series (phi = 0.5, integrated autocorrelation time (1 + phi)/(1 - phi) = 3 rows) of
    sigma and of an independent shear-stress noise, tau = mu sigma + noise, 200 rows in 10 blocks
    of 20. Over 400 realisations the mean of the estimated error equals the standard deviation of
    R within 15%: the standard deviation itself is known to 1/sqrt(2 x 400) = 3.5%, and blocks of
    20 rows against a correlation time of 3 rows underestimate the variance by about 3/20 at most
    (neighbouring block means correlate), so 15% is 3 standard deviations plus that bias."""
    rng = np.random.default_rng(7)
    n, phi, mu = 200, 0.5, 0.4

    def ar1(scale):
        x = np.zeros(n)
        e = rng.standard_normal(n) * scale * math.sqrt(1 - phi**2)
        for i in range(1, n):
            x[i] = phi * x[i - 1] + e[i]
        return x

    blocks = contiguous_blocks(n)
    assert len(blocks) == block_count(n) == 10
    Rs, errs = [], []
    for _ in range(400):
        sig = 1000.0 + ar1(50.0)
        tau = mu * sig + ar1(20.0)
        R, e = ratio_of_means(tau, sig, blocks)
        Rs.append(R)
        errs.append(e)
    sd = float(np.std(Rs, ddof=1))
    assert abs(np.mean(Rs) - mu) < 4 * sd / math.sqrt(len(Rs))
    assert 0.85 < np.mean(errs) / sd < 1.15, (np.mean(errs), sd)


def test_one_block_has_no_error_and_zero_denominator_no_value():
    R, e = ratio_of_means([1.0, 2.0], [1.0, 1.0], [np.arange(2)])
    assert R == 1.5 and e is None
    R, e = ratio_of_means([1.0, 2.0], [1.0, -1.0], [np.arange(2)])
    assert math.isnan(R) and e is None


def test_anticorrelated_error_floored_at_independent_samples():
    """An alternating series (rho(1) = -1): tau_int's estimate falls below 1/2 (here 0), but the
    error is floored at tau_int = 1/2, the independent-sample sigma / sqrt(N), not 0; the note says so."""
    x = np.array([1.0, -1.0] * 50) + 3.0
    a = autocorr_time(x)
    assert a.tau_int < 0.5
    assert a.se == pytest.approx(np.std(x, ddof=1) / math.sqrt(len(x)), rel=1e-12)
    assert math.isfinite(a.se_err) and a.se_err > 0
    assert "anticorrelated" in a.note and "floored at tau_int = 1/2" in a.note
