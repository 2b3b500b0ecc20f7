"""The torque-transient mathematics (splitcell.transient) on synthetic curves with known answers:
the drift test and the plateau (flat, decaying, drifting curves with AR(1) noise), the paper's
exponential fit of the excess over a reference (amplitude and gamma_trans recovered within the
reported errors, 68% coverage over seeds, chi2_red), the orientational relaxation of S from the
isotropic start (gamma_align recovered with the coverage its errors claim; its refusals and
bounds), the inertial correction on a rigid body with a known torque, and seed ensembles.
Seeded; numpy and scipy only."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import t as student_t

from splitcell.transient import (alignment_from_transient, drift_test, ensemble_curve, ensemble_value, find_plateau,
                                 fit_alignment, fit_transient, inertial_correction, running_mean, with_grain_bootstrap)

P1 = math.erf(1 / math.sqrt(2))


def ar1(rng, phi: float, n: int, sd: float) -> np.ndarray:
    """A stationary AR(1) series of standard deviation sd (tau_int = (1 + phi) / (2 (1 - phi)))."""
    e = rng.standard_normal(n) * sd * math.sqrt(1 - phi**2)
    e[0] /= math.sqrt(1 - phi**2)
    return lfilter([1.0], [1.0, -phi], e)


def band(p: float, m: int) -> tuple[float, float]:
    s = math.sqrt(p * (1 - p) / m)
    return p - 3 * s, p + 3 * s


# --------------------------------------------------------------------------- drift and plateau

def test_drift_test_error_covers_zero_drift():
    """Flat AR(1) windows (phi 0.8, 2000 samples): the fitted drift is within +-change_err of 0
    in 68% of 300 seeds (binomial 3-sigma band), and the 3-sigma test passes nearly all."""
    g = np.arange(2000) * 0.01
    rng = np.random.default_rng(21)
    d = [drift_test(g, 1.0 + ar1(rng, 0.8, len(g), 0.03)) for _ in range(300)]
    cov = np.mean([abs(x.change) < x.change_err for x in d])
    lo, hi = band(P1, 300)
    assert lo < cov < hi, cov
    assert np.mean([x.passes for x in d]) > 0.95


def test_drift_test_finds_a_known_slope():
    """y = 1 + 0.02 gamma + noise over 20 strain: slope within 3 errors of 0.02, and the test
    fails (drift 0.4 across the window); with a tolerance of 10% of the mean (1.2: 0.12 allowed)
    it still fails, with 50% (0.6 allowed) it passes as within the tolerance."""
    g = np.arange(2000) * 0.01
    y = 1.0 + 0.02 * g + ar1(np.random.default_rng(22), 0.8, len(g), 0.03)
    d = drift_test(g, y)
    assert abs(d.slope - 0.02) < 3 * d.slope_err
    assert not d.passes and "larger than the tolerance" in d.reason
    assert not drift_test(g, y, rel_tol=0.1).passes
    ok = drift_test(g, y, rel_tol=0.5)
    assert ok.passes and "within the tolerance" in ok.reason


def test_plateau_of_a_flat_curve_reaches_the_start():
    """Flat curves (phi 0.8, 20 strain at 0.01, min_length 5 = 110 tau_int): the plateau reaches
    back to the first sample in at least 80% of 40 seeds (every window at 3 sigma with a noisy
    tau_int: measured 89% over 100 seeds, docs/statistics.md) and is found in all but 2."""
    g = np.arange(0, 20, 0.01)
    rng = np.random.default_rng(23)
    p = [find_plateau(g, 1.0 + ar1(rng, 0.8, len(g), 0.03), 5.0) for _ in range(40)]
    assert np.mean([x.found and x.start == g[0] for x in p]) >= 0.8
    assert sum(not x.found for x in p) <= 2


def test_plateau_after_an_exponential_transient():
    """y = 1 + 0.5 exp(-gamma / 0.8) + noise: the plateau starts after gamma_trans in every seed
    (there the excess, 0.18, is 60 mean errors), and in at least 90% of the seeds the excess left
    in the plateau biases its mean by less than 3 of the plateau's mean errors."""
    g = np.arange(0, 20, 0.01)
    rng = np.random.default_rng(24)
    ok = []
    for _ in range(40):
        y = 1.0 + 0.5 * np.exp(-g / 0.8) + ar1(rng, 0.8, len(g), 0.03)
        p = find_plateau(g, y, 5.0)
        if not p.found:
            ok.append(False)
            continue
        assert p.start > 0.8, p.reason
        sel = g >= p.start
        bias = float(np.mean(0.5 * np.exp(-g[sel] / 0.8)))
        ok.append(bias < 3 * p.drift.mean_err)
    assert np.mean(ok) >= 0.9, np.mean(ok)


def test_no_plateau_for_a_drifting_curve():
    """y = 1 + 0.03 gamma: the last 5 of strain drift by 0.15, 20 of their errors: no plateau in
    any seed, and the reason says so."""
    g = np.arange(0, 20, 0.01)
    rng = np.random.default_rng(25)
    for _ in range(10):
        p = find_plateau(g, 1.0 + 0.03 * g + ar1(rng, 0.8, len(g), 0.03), 5.0)
        assert not p.found and "no plateau" in p.reason and "drift" in p.reason


def test_plateau_refusals():
    g = np.arange(0, 3, 0.01)
    y = np.ones_like(g)
    p = find_plateau(g, y, 5.0)
    assert not p.found and "shorter than" in p.reason
    # phi 0.97 in 5 strain of 0.01: 500 samples, 15 tau_int: tau_int cannot be measured there
    g = np.arange(0, 20, 0.01)
    p = find_plateau(g, ar1(np.random.default_rng(26), 0.97, len(g), 0.03), 5.0)
    assert not p.found and "pass tau_int" in p.reason
    with pytest.raises(ValueError, match="min_length"):
        find_plateau(g, y[:1] * np.ones_like(g), 0.0)


# --------------------------------------------------------------------------- the paper's fit

A_TRUE, GT_TRUE, M_INF, REF_M_INF = 0.5, 0.8, 2.0, 3.0


def synthetic(rng, gmax=36.0):
    """A sample and a reference (its own fast startup transient 0.2 exp(-gamma/0.1), on another
    strain grid), the sample's excess A exp(-gamma/GT) over it, AR(1) noise on both."""
    g = np.arange(0, gmax, 0.01)
    gr = np.arange(0, gmax + 0.5, 0.0137)
    ref = REF_M_INF * (1 + 0.2 * np.exp(-gr / 0.1) + ar1(rng, 0.8, len(gr), 0.03))
    M = M_INF * (1 + 0.2 * np.exp(-g / 0.1) + A_TRUE * np.exp(-g / GT_TRUE) + ar1(rng, 0.9, len(g), 0.03))
    return g, M, gr, ref


def fit(g, M, gr, ref, **kw):
    return fit_transient(g, M, M_inf=M_INF, plateau_from=6.0, fit_from=0.3, ref_strain=gr, ref_M=ref,
                         ref_M_inf=REF_M_INF, ref_plateau_from=6.0, **kw)


def test_fit_recovers_a_known_transient_over_seeds():
    """200 seeds: amplitude and gamma_trans within +-1 reported error of the truth in 68% of
    them (binomial 3-sigma band), chi2_red about 1 (mean within 10%: dof = (points - 2) / 2 tau_int
    is an approximation) and M~_max = 1 + amplitude."""
    rng = np.random.default_rng(31)
    fits = [fit(*synthetic(rng)) for _ in range(200)]
    assert all(f.ok for f in fits), [f.reason for f in fits if not f.ok]
    cg = np.mean([abs(f.gamma_trans - GT_TRUE) < f.gamma_trans_err for f in fits])
    ca = np.mean([abs(f.amplitude - A_TRUE) < f.amplitude_err for f in fits])
    lo, hi = band(P1, 200)
    assert lo < cg < hi, cg
    assert lo < ca < hi, ca
    assert abs(np.mean([f.chi2_red for f in fits]) - 1) < 0.1
    f = fits[0]
    assert f.M_max_fit == pytest.approx(1 + f.amplitude) and f.M_max_fit_err == f.amplitude_err


def test_fit_chi2_flags_a_wrong_model():
    """A stretched-exponential excess 0.5 exp(-sqrt(gamma / 0.3)) is not the paper's model: with
    a point noise of 0.003 the misfit shows, chi2_red > 2."""
    rng = np.random.default_rng(32)
    g = np.arange(0, 36, 0.01)
    M = M_INF * (1 + 0.5 * np.exp(-np.sqrt(g / 0.3)) + ar1(rng, 0.9, len(g), 0.003))
    f = fit_transient(g, M, M_inf=M_INF, plateau_from=10.0, fit_from=0.0)
    assert f.ok and f.chi2_red > 2, f.chi2_red
    assert any("no reference" in n for n in f.notes)


def test_measured_maximum_is_the_running_mean_at_the_start():
    """Without noise the excess decays from gamma = 0: the largest running mean (width w) is the
    half window at the start, mean of A exp(-g/GT) over [0, w/2] = A (2 GT / w)(1 - exp(-w / 2 GT));
    the fit gives M~_max = 1 + A to rounding."""
    g = np.arange(0, 36, 0.01)
    M = M_INF * (1 + A_TRUE * np.exp(-g / GT_TRUE))
    M[g > 10] += M_INF * 1e-6 * np.sin(g[g > 10] * 50)  # a tiny plateau noise, so a point error exists
    w = 0.2
    f = fit_transient(g, M, M_inf=M_INF, plateau_from=10.0, fit_from=0.0, smoothing=w)
    assert f.ok
    assert f.M_max_fit == pytest.approx(1 + A_TRUE, abs=1e-4)
    assert f.gamma_trans == pytest.approx(GT_TRUE, rel=1e-4)
    # the running mean at g = 0 uses the grid points in [0, w/2]
    pts = g[g <= w / 2 + 1e-12]
    expect = 1 + float(np.mean(A_TRUE * np.exp(-pts / GT_TRUE)))
    assert f.M_max_measured == pytest.approx(expect, rel=1e-9) and f.M_max_measured_at == 0.0
    assert f.M_max_measured == pytest.approx(1 + A_TRUE * (2 * GT_TRUE / w) * (1 - math.exp(-w / (2 * GT_TRUE))), abs=2e-3)


def test_reference_interpolated_onto_the_sample_grid():
    """The reference on another grid, shorter than the sample: the excess is sample - reference
    where both exist, NaN beyond, and a note says the points outside are not fitted."""
    g = np.arange(0, 20, 0.01)
    gr = np.arange(0, 15, 0.0137)
    ref = REF_M_INF * (1 + 0.3 * gr / 15)  # linear: interpolation exact
    M = M_INF * (1 + 0.3 * g / 15 + A_TRUE * np.exp(-g / GT_TRUE))
    M[g > 8] += M_INF * 1e-6 * np.cos(g[g > 8] * 40)
    f = fit_transient(g, M, M_inf=M_INF, plateau_from=8.0, fit_from=0.0, ref_strain=gr, ref_M=ref,
                      ref_M_inf=REF_M_INF)
    inside = g <= gr[-1]
    assert np.allclose(f.excess[inside], A_TRUE * np.exp(-g[inside] / GT_TRUE), atol=3e-6)
    assert np.all(np.isnan(f.excess[~inside]))
    assert any("reference covers" in n for n in f.notes)
    assert f.gamma_trans == pytest.approx(GT_TRUE, rel=1e-4)


def test_fit_refusals():
    g = np.arange(0, 20, 0.01)
    M = np.ones_like(g) + 1e-3 * np.sin(g * 30)
    with pytest.raises(ValueError, match="M_inf"):
        fit_transient(g, M, M_inf=0.0, plateau_from=5.0, fit_from=0.0)
    with pytest.raises(ValueError, match="ref_M_inf"):
        fit_transient(g, M, M_inf=1.0, plateau_from=5.0, fit_from=0.0, ref_strain=g, ref_M=M)
    f = fit_transient(g, M, M_inf=1.0, plateau_from=5.0, fit_from=19.97)
    assert not f.ok and "fewer than" in f.reason
    # a reference that ends before the plateau: no point error, said, not a traceback
    f = fit_transient(g, M, M_inf=1.0, plateau_from=5.0, fit_from=0.0, ref_strain=g[:300], ref_M=M[:300], ref_M_inf=1.0)
    assert not f.ok and "no point error" in f.reason
    with pytest.raises(ValueError, match="smoothing"):
        fit_transient(g, M, M_inf=1.0, plateau_from=5.0, fit_from=0.0, smoothing=-1.0)


# --------------------------------------------------------------------------- orientational relaxation

EDGES = np.linspace(0.0, 18.0, 21)  # the committed rice runs' strain bins: 20 of width 0.9
GA_TRUE, S0_TRUE, SINF_TRUE = 1.5, 0.05, 0.65


def relax_bins(ga, S0=S0_TRUE, Sinf=SINF_TRUE, edges=EDGES):
    """The model's mean over each strain bin, by averaging 2001 points of it (not the fit's closed form)."""
    return np.array([np.mean(Sinf - (Sinf - S0) * np.exp(-np.linspace(a, b, 2001) / ga))
                     for a, b in zip(edges[:-1], edges[1:])])


def test_alignment_fit_of_exact_bins_returns_the_model():
    """Noise-free bin means of S = 0.65 - 0.6 exp(-gamma / 1.5): the fit gives the three parameters
    (to the accuracy of the 2001-point bin averages), chi2 about 0 and dof = 20 - 3. The first bin's
    mean (0.199) is far from S_0 = 0.05; the bin mean of an exponential is its value at the bin centre
    times (2 g / w) sinh(w / 2 g), so a model taken at the centres would return the same gamma_align
    but S_0 0.041."""
    f = fit_alignment(EDGES, relax_bins(GA_TRUE), np.full(20, 0.03))
    assert f.ok and f.bins == 20 and f.dof == 17 and f.chi2 < 1e-6
    assert f.gamma_align == pytest.approx(GA_TRUE, rel=1e-4)
    assert f.S_0 == pytest.approx(S0_TRUE, abs=1e-4) and f.S_inf == pytest.approx(SINF_TRUE, abs=1e-5)
    assert f.error_scale == 1.0 and f.strain_covered == 18.0 and f.first_bin_end == pytest.approx(0.9)
    q, details = f.record()
    assert q["value"] == f.gamma_align and q["error"] == f.gamma_align_err and q["unit"] == "1" and "curve_fit" in q["method"]
    assert details["S_inf"]["value"] == f.S_inf and details["dof"] == 17 and details["bins"] == 20


def test_alignment_fit_recovers_gamma_align_over_seeds():
    """200 seeds of the bin means plus Gaussian noise 0.03 (the committed runs' bins: 0.02-0.07):
    gamma_align within +-1 of its absolute-sigma error (the reported error / error_scale) of the
    truth in 68% of them, and within +-1 reported error (x sqrt(max(1, chi2/dof))) in the fraction
    that scaling implies for a chi2 of 17 degrees of freedom independent of the estimate (0.709,
    integrated below), both within binomial 3-sigma bands; chi2/dof averages 1 (3 of its standard
    errors sqrt(2/17/200))."""
    from scipy import integrate, stats

    rng = np.random.default_rng(41)
    mu, sig = relax_bins(GA_TRUE), 0.03
    fits = [fit_alignment(EDGES, mu + sig * rng.standard_normal(20), np.full(20, sig)) for _ in range(200)]
    assert all(f.ok for f in fits), [f.reason for f in fits if not f.ok]
    c_abs = np.mean([abs(f.gamma_align - GA_TRUE) < f.gamma_align_err / f.error_scale for f in fits])
    c_rep = np.mean([abs(f.gamma_align - GA_TRUE) < f.gamma_align_err for f in fits])
    c_inf = np.mean([abs(f.S_inf - SINF_TRUE) < f.S_inf_err / f.error_scale for f in fits])
    k = 17
    expect = integrate.quad(lambda x: (2 * stats.norm.cdf(math.sqrt(max(1.0, x / k))) - 1) * stats.chi2.pdf(x, k), 0, np.inf)[0]
    lo, hi = band(P1, 200)
    assert lo < c_abs < hi, c_abs
    assert lo < c_inf < hi, c_inf
    lo, hi = band(expect, 200)
    assert lo < c_rep < hi, (c_rep, expect)
    assert abs(np.mean([f.chi2_red for f in fits]) - 1) < 3 * math.sqrt(2 / k / 200)


def test_alignment_fit_of_a_slow_relaxation_is_never_laxer():
    """gamma_align = 60 over 18 strain units (S still far from its plateau at the end), noise 0.03, 200
    seeds: no seed ends without a bound (the one-neighbour fallback would qualify still-relaxing
    bands), none takes the first bin's end as its bound (the flat-plateau rule needs every bin on
    the plateau), and every bound or value used is at least 2 strain units; S_0 never negative."""
    rng = np.random.default_rng(7)
    mu, sig = relax_bins(60.0), 0.03
    for _ in range(200):
        f = fit_alignment(EDGES, mu + sig * rng.standard_normal(20), np.full(20, sig))
        used = f.gamma_align if f.ok else (f.upper_bound if f.upper_bound is not None else f.lower_bound)
        assert used is not None, f.reason
        assert f.upper_bound != pytest.approx(EDGES[1]), f.reason
        assert used >= 2.0, f.reason
        assert f.S_0 is None or f.S_0 >= 0.0


def test_alignment_fit_errors_absolute_or_scaled():
    """Where the model fits (exact bins, chi2 about 0), the errors are curve_fit's with the bin
    errors as absolute: doubling the bin errors doubles gamma_align's. Where it misses (an overshoot
    of S, 0.1 exp(-((gamma - 5) / 1.5)^2), like the committed rice runs' bump at strain 5, with bin
    errors of 0.005 and 0.01: chi2/dof > 1 with either), they are scaled by sqrt(chi2/dof), so the
    misfit, not the stated bin errors, sets them: the same error with either."""
    mu = relax_bins(GA_TRUE)
    a, b = fit_alignment(EDGES, mu, np.full(20, 0.03)), fit_alignment(EDGES, mu, np.full(20, 0.06))
    assert a.error_scale == b.error_scale == 1.0
    assert b.gamma_align_err / a.gamma_align_err == pytest.approx(2.0, rel=1e-3)
    c = 0.5 * (EDGES[1:] + EDGES[:-1])
    bump = mu + 0.1 * np.exp(-(((c - 5.0) / 1.5) ** 2))
    a, b = fit_alignment(EDGES, bump, np.full(20, 0.005)), fit_alignment(EDGES, bump, np.full(20, 0.01))
    assert a.ok and b.ok and b.chi2_red > 1 and a.chi2_red == pytest.approx(4 * b.chi2_red, rel=1e-3)
    assert a.gamma_align_err == pytest.approx(b.gamma_align_err, rel=1e-3)
    assert b.error_scale == pytest.approx(math.sqrt(b.chi2_red))


def test_alignment_fit_refusals_say_why():
    sig = np.full(20, 0.01)
    # too few bins: three parameters need at least five
    f = fit_alignment(EDGES[:5], relax_bins(GA_TRUE)[:4], sig[:4])
    assert not f.ok and "at least 5" in f.reason and f.gamma_align is None and f.bins == 4
    # bins without S or error are dropped, not fitted
    v = list(relax_bins(GA_TRUE))
    v[7] = None
    e = list(sig)
    e[12] = 0.0
    f = fit_alignment(EDGES, v, e)
    assert f.ok and f.bins == 18 and f.dropped == 2 and f.gamma_align == pytest.approx(GA_TRUE, rel=1e-4)
    # S at its plateau from the first bin: relaxed within it (or no change): an upper bound, no value
    rng = np.random.default_rng(43)
    f = fit_alignment(EDGES, 0.6 + 0.01 * rng.standard_normal(20), sig)
    assert not f.ok and f.gamma_align is None and f.upper_bound == pytest.approx(0.9) and f.lower_bound is None
    assert "relaxes within the first bin" in f.reason
    # gamma_align 0.3 < the first bin's width 0.9: only that bin is off the plateau: an upper bound
    f = fit_alignment(EDGES, relax_bins(0.3), sig)
    assert not f.ok and f.upper_bound == pytest.approx(0.9) and f.lower_bound is None, f.reason
    # gamma_align 50 over a strain of 18: still relaxing at the end: a lower bound, the strain covered
    f = fit_alignment(EDGES, relax_bins(50.0), sig)
    assert not f.ok and f.lower_bound == 18.0 and f.upper_bound is None and "has not reached its plateau" in f.reason
    q, _ = f.record()
    assert q["value"] is None and q["lower_bound"] == 18.0 and q["note"] == f.reason
    with pytest.raises(ValueError, match="one per bin"):
        fit_alignment(EDGES, relax_bins(GA_TRUE)[:-1], sig[:-1])
    with pytest.raises(ValueError, match="strictly increasing"):
        fit_alignment(EDGES[::-1], relax_bins(GA_TRUE), sig)


def test_alignment_from_a_transient_record():
    """The results.json record (orientation_evolution: strain_edges, S as {value, error}) gives the
    same fit as the arrays; no S bins: None (no orientation transient)."""
    mu = relax_bins(GA_TRUE)
    oe = {"strain_edges": list(EDGES), "S": [{"value": float(x), "error": 0.02, "unit": "1"} for x in mu]}
    a, b = alignment_from_transient(oe), fit_alignment(EDGES, mu, np.full(20, 0.02))
    assert a.ok and a.gamma_align == b.gamma_align and a.gamma_align_err == b.gamma_align_err
    assert alignment_from_transient({"note": "not measured: no tracers in the zone"}) is None
    assert alignment_from_transient(None) is None



def _followed_grains(rng, n_grains=300, ga=2.0, n_samples=60, g_max=15.0, n_bins=15):
    """Tracer grains followed along the strain axis (each grain in every sample): grain g keeps an
    isotropic random axis until its own switching strain t_g = ga x Exp(1), then an axis aligned near
    the flow (theta 10 +- 12 deg, elevation 0 +- 8 deg) for good. The aligned fraction is
    1 - exp(-gamma / ga): the model of fit_alignment, with every bin's deviation shared by the later
    ones (the same t_g draws): bins are strongly correlated. Returns (axes, grain ids, bin of each,
    edges)."""
    v = rng.standard_normal((n_grains, 3))
    a = v / np.linalg.norm(v, axis=1, keepdims=True)
    phi, psi = np.radians(10 + 12 * rng.standard_normal(n_grains)), np.radians(8 * rng.standard_normal(n_grains))
    b = np.stack([np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)], 1)
    t_sw = ga * rng.exponential(1.0, n_grains)
    edges = np.linspace(0.0, g_max, n_bins + 1)
    g_s = g_max * (np.arange(n_samples) + 0.5) / n_samples
    L = np.concatenate([np.where((g > t_sw)[:, None], b, a) for g in g_s])
    return L, np.tile(np.arange(n_grains), n_samples), np.repeat(np.searchsorted(edges, g_s) - 1, n_grains), edges


def test_binned_bootstrap_draws_the_grains_once_for_all_bins():
    """Grains with one fixed axis each, all seen in every bin: every bin holds the same axes, so a
    joint resample gives the same S in every bin (a bin-by-bin bootstrap would not); the point S
    per bin is the order of the bin's axes; a bin no resample can fill is NaN."""
    from splitcell.order import binned_S_bootstrap, order_from_axes

    rng = np.random.default_rng(3)
    ax = rng.standard_normal((40, 3)) * [3.0, 1.0, 0.5]
    L, G, K = np.tile(ax, (6, 1)), np.tile(np.arange(40), 6), np.repeat(np.arange(6) // 2, 40)  # 3 bins
    S, Sb, per_bin, n = binned_S_bootstrap(L, G, K, 4, 50, rng)  # a 4th bin without axes
    assert n == 40 and Sb.shape == (50, 4) and np.all(np.isnan(S[3])) and np.all(np.isnan(Sb[:, 3]))
    assert list(per_bin) == [40, 40, 40, 0]
    assert S[:3] == pytest.approx([order_from_axes(ax)["S"]] * 3, rel=1e-12)
    np.testing.assert_allclose(Sb[:, 1:3], Sb[:, :1].repeat(2, 1), rtol=1e-12)
    assert np.std(Sb[:, 0]) > 0
    # grains split between bins: a bin's resampled S uses only its own grains' axes
    S2, Sb2, _, _ = binned_S_bootstrap(ax, np.arange(40), np.arange(40) % 2, 2, 200, rng)
    assert S2 == pytest.approx([order_from_axes(ax[0::2])["S"], order_from_axes(ax[1::2])["S"]], rel=1e-12)
    assert abs(np.corrcoef(Sb2[:, 0], Sb2[:, 1])[0, 1]) < 0.3  # disjoint grains: resampled independently
    for bad in (dict(bin_index=np.arange(40) - 1), dict(bin_index=np.arange(40) % 3), dict(resamples=0),
                dict(grain=np.arange(39))):
        kw = dict(grain=np.arange(40), bin_index=np.arange(40) % 2, resamples=5) | bad
        with pytest.raises(ValueError, match="binned_S_bootstrap"):
            binned_S_bootstrap(ax, kw["grain"], kw["bin_index"], 2, kw["resamples"], rng)


def test_grain_bootstrap_error_covers_followed_grains():
    """Over 20 fills of the followed-grain model (300 grains): the fit's own error is widened (paired,
    mean widened / mean own > 1.15: the correlation the shared grains give is there and seen), and the
    widened error matches the spread of the fitted gamma_align over the fills within 0.7-1.4 (the sd
    of 20 values is known to +-16%, so this is a 2-sigma band about 1); the fit's own error is kept."""
    from splitcell.order import binned_S_bootstrap

    rng = np.random.default_rng(11)
    fits = []
    for _ in range(20):
        L, G, K, edges = _followed_grains(rng)
        S, Sb, *_ = binned_S_bootstrap(L, G, K, len(edges) - 1, 40, rng)
        err = np.nanstd(Sb, axis=0, ddof=1)
        f0 = fit_alignment(edges, S, err)
        f = with_grain_bootstrap(f0, edges, Sb, err)
        assert f.ok and f.gamma_align == f0.gamma_align and f.error_fit == f0.gamma_align_err
        assert f.bootstrap["resamples"] == 40 and f.bootstrap["resolved"] >= 32
        assert f.gamma_align_err >= max(f0.gamma_align_err, f.bootstrap["sd"], 0.5 * (f.bootstrap["p84"] - f.bootstrap["p16"]))
        fits.append(f)
    spread = np.std([f.gamma_align for f in fits], ddof=1)
    assert np.mean([f.gamma_align for f in fits]) == pytest.approx(2.0, abs=3 * spread / math.sqrt(20))
    assert np.mean([f.gamma_align_err for f in fits]) / np.mean([f.error_fit for f in fits]) > 1.15
    assert 0.7 < np.mean([f.gamma_align_err for f in fits]) / spread < 1.4


def _bootstrap_of(rows_a, rows_b, ga=GA_TRUE, err=0.02):
    """with_grain_bootstrap of the exact bins of ga (error err), resamples: rows_a exact bins of
    their own gamma_align, then the rows_b given as S arrays."""
    f0 = fit_alignment(EDGES, relax_bins(ga), np.full(20, err))
    assert f0.ok
    Sb = [relax_bins(g) for g in rows_a] + list(rows_b)
    return f0, with_grain_bootstrap(f0, EDGES, Sb, np.full(20, err))


def test_grain_bootstrap_counts_resamples_at_their_bounds():
    """Resamples the fit bounds count at their bounds: 25 resolved, 15 still rising at the end
    (beyond the strain covered): 25/40 < ALIGN_MIN_RESOLVED, so not resolved, the strain covered a
    lower bound (the note in the record); 15 flat from the first bin (an upper bound each) instead:
    not resolved, gamma_align + 2 widened errors an upper bound; 39 resolved and 1 beyond: resolved."""
    from splitcell.transient import ALIGN_MIN_RESOLVED

    rising = [np.linspace(0.05, 0.6, 20)] * 15  # no plateau: gamma_align beyond the strain covered
    f0, f = _bootstrap_of([GA_TRUE] * 25, rising)
    assert 25 / 40 < ALIGN_MIN_RESOLVED and not f.ok and f.gamma_align is None
    assert f.lower_bound == f0.strain_covered == 18.0 and f.upper_bound is None
    assert f.bootstrap["resolved"] == 25 and f.bootstrap["beyond_covered"] == 15 and f.error_fit == f0.gamma_align_err
    q, d = f.record()
    assert q["value"] is None and "25 of 40" in q["note"] and q["lower_bound"] == 18.0 and d["grain_bootstrap"]["resolved"] == 25
    flat = [np.full(20, 0.6)] * 15  # at the plateau from the first bin: an upper bound (the first bin's end)
    f0, f = _bootstrap_of([GA_TRUE] * 25, flat)
    assert not f.ok and f.lower_bound is None and f.bootstrap["below"] == 15
    assert f.upper_bound == pytest.approx(f0.gamma_align + 2 * 0.5 * (f.bootstrap["p84"] - f.bootstrap["p16"]))
    f0, f = _bootstrap_of([GA_TRUE] * 39, rising[:1])
    assert f.ok and f.bootstrap["beyond_covered"] == 1 and f.gamma_align_err == pytest.approx(f0.gamma_align_err)


def test_grain_bootstrap_widened_error_retested():
    """A gamma_align the widened error no longer resolves from 0 (resamples at 0.95 to 15) is not
    resolved: fit_alignment's test applied again, an upper bound gamma_align + 2 widened errors."""
    f0, f = _bootstrap_of(np.geomspace(0.95, 15.0, 40), [])
    assert f.bootstrap["resolved"] == 40 and f0.gamma_align < 2 * 0.5 * (f.bootstrap["p84"] - f.bootstrap["p16"])
    assert not f.ok and "widened by the grain bootstrap" in f.reason and f.upper_bound is not None
    assert f.upper_bound == pytest.approx(f0.gamma_align + 2 * max(f.bootstrap["sd"], 0.5 * (f.bootstrap["p84"] - f.bootstrap["p16"])))


def test_grain_bootstrap_leaves_a_bound_alone():
    """An unresolved fit (a bound) comes back unchanged: its bound is the data's, not a spread."""
    f = fit_alignment(EDGES, np.full(20, 0.5), np.full(20, 0.02))
    assert not f.ok
    assert with_grain_bootstrap(f, EDGES, np.full((10, 20), 0.5), np.full(20, 0.02)) is f


# --------------------------------------------------------------------------- inertial correction

I_GRAINS = 0.02  # kg m^2


def test_inertial_correction_interval_means_exact():
    """A rigid body spun up by a ramp then kept at Omega: L_z = I Omega(t). The motor's torque on
    the grains, as the series records it (the mean over each row's interval), is the walls' torque
    0.5 + 0.1 sin t plus I dOmega/dt; the correction returns the walls' interval mean exactly."""
    t = np.linspace(0, 4, 401)
    omega = 3.0 * np.minimum(t / 1.5, 1.0)  # rad/s, ramp over 1.5 s
    L = I_GRAINS * omega
    dt = np.diff(t)
    walls = np.full(len(t), np.nan)
    walls[1:] = 0.5 + 0.1 * (np.cos(t[:-1]) - np.cos(t[1:])) / dt  # interval mean of 0.5 + 0.1 sin t
    M = walls.copy()
    M[1:] += I_GRAINS * np.diff(omega) / dt
    M[0] = 0.5
    c = inertial_correction(t, M, L)
    assert np.isnan(c.corrected[0])
    assert np.allclose(c.corrected[1:], walls[1:], rtol=0, atol=1e-12)
    assert "backward difference" in c.method
    # during the ramp the grains take I alpha = 0.04 N m of the motor's torque
    assert np.allclose(c.dLdt[1:150], I_GRAINS * 3.0 / 1.5, atol=1e-12)


def test_inertial_correction_spin_up_without_walls_is_zero():
    """Sign: a frictionless spin-up (constant angular acceleration) takes all the motor's torque
    into L_z; the corrected torque is 0 with the Savitzky-Golay smoothing too (exact for a line)."""
    t = np.linspace(0, 1, 101)
    alpha = 5.0
    L = I_GRAINS * alpha * t**2 / 2 + I_GRAINS * 1.0 * t
    M = np.full(len(t), np.nan)
    M[1:] = np.diff(L) / np.diff(t)  # the interval mean of I dOmega/dt
    c = inertial_correction(t, M, L, window=11)
    assert np.all(M[1:] > 0)
    assert np.allclose(c.corrected[1:], 0.0, atol=1e-12)
    assert "window 11" in c.method


def test_inertial_correction_instantaneous_savgol():
    """M sampled at the rows: the Savitzky-Golay derivative (polyorder 2) is exact for a
    quadratic L_z; for L_z = 0.01 sin(3 t) it is the least-squares slope over the window, which
    is f'(t) sum_k k sin(3 k h) / (3 h sum_k k^2) exactly (k = -4..4): the residual matches."""
    t = np.linspace(0, 2, 201)
    L = 0.3 * t**2 - 0.1 * t
    M = 0.7 + (0.6 * t - 0.1)
    c = inertial_correction(t, M, L, interval_mean=False, window=9)
    assert np.allclose(c.corrected, 0.7, atol=1e-12)
    L2 = 0.01 * np.sin(3 * t)
    c2 = inertial_correction(t, 0.03 * np.cos(3 * t), L2, interval_mean=False, window=9)
    h, k = t[1] - t[0], np.arange(-4, 5)
    factor = np.sum(k * np.sin(3 * k * h)) / (3 * h * np.sum(k**2))
    assert 1e-3 < 1 - factor < 3e-3  # the smoothing's bias: a per mille here
    assert np.allclose(c2.corrected[4:-4], 0.03 * np.cos(3 * t[4:-4]) * (1 - factor), rtol=0, atol=1e-12)


def test_inertial_correction_refusals():
    t = np.linspace(0, 1, 20)
    with pytest.raises(ValueError, match="window"):
        inertial_correction(t, t, t, interval_mean=False)
    with pytest.raises(ValueError, match="odd"):
        inertial_correction(t, t, t, window=4)
    with pytest.raises(ValueError, match="increase"):
        inertial_correction(t[::-1], t, t)


# --------------------------------------------------------------------------- ensembles

def test_ensemble_curve_of_offset_lines_on_different_grids():
    """y_k = 2 gamma + c_k on grids of their own: mean 2 gamma + mean(c), se = sd(c) / sqrt(N)
    on the common range, n = N."""
    c = np.array([0.1, -0.2, 0.4, 0.0])
    curves = [(np.arange(0.0 + 0.01 * k, 5.0 - 0.02 * k, 0.013 + 0.001 * k), None) for k in range(4)]
    curves = [(x, 2 * x + ck) for (x, _), ck in zip(curves, c)]
    e = ensemble_curve(curves)
    assert e.strain[0] >= 0.03 and e.strain[-1] <= 5.0 - 0.06
    assert np.allclose(e.mean, 2 * e.strain + c.mean(), atol=1e-12)
    assert np.allclose(e.se, c.std(ddof=1) / 2, atol=1e-12)
    assert np.all(e.n == 4)


def test_ensemble_value_mean_se_n_and_student_coverage():
    """[1, 2, 3]: 2 +- 1/sqrt(3), N = 3; None and NaN dropped. Coverage: of 3000 ensembles of 5
    normal values, mean +- se covers the truth with the Student-t probability P(|t_4| < 1)
    (binomial 3-sigma band): the +-se of few seeds is not a 68% interval."""
    v = ensemble_value([1.0, None, 2.0, float("nan"), 3.0])
    assert (v.mean, v.n) == (2.0, 3) and v.se == pytest.approx(1 / math.sqrt(3))
    assert "N = 3" in v.describe("1")
    assert ensemble_value([4.0]).se is None and ensemble_value([]).mean is None
    rng = np.random.default_rng(41)
    hits = [abs(e.mean) < e.se for e in (ensemble_value(rng.standard_normal(5)) for _ in range(3000))]
    p = 2 * student_t.cdf(1.0, 4) - 1
    lo, hi = band(p, 3000)
    assert lo < np.mean(hits) < hi, (np.mean(hits), p)


def test_running_mean():
    g = np.arange(10.0)
    assert np.allclose(running_mean(g, g, 2.0)[1:-1], g[1:-1])
    assert running_mean(g, g, 2.0)[0] == pytest.approx(0.5)
