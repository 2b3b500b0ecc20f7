"""stats.ratio_of_means: the one mu_wall estimator (summary.json and results.json), checked against
an exact ratio and against the scatter of independent realisations of a correlated series."""

import math

import numpy as np

from splitcell.stats import block_count, contiguous_blocks, ratio_of_means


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
