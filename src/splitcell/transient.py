"""The torque transient of issue 15 as pure functions (docs/statistics.md): the drift test of a
plateau and the plateau itself, the paper's exponential fit of the excess torque over a
reference, the orientational relaxation of S from the isotropic start (fit_alignment: the
alignment strain gamma_align), the inertial correction M - dL_z/dt, and seed ensembles of
curves and of numbers.

Strain is whatever the caller passes (the paper: the local strain in the middle of the shear
zone); every strain-like input and output here is on that axis. Leaf module: numpy, scipy and
splitcell.stats only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import curve_fit
from scipy.signal import savgol_filter

from .stats import autocorr_time, best_curve_fit, detrended_autocorr_time


def _arr(name: str, v, n: int | None = None) -> np.ndarray:
    a = np.asarray(v, float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series, got shape {a.shape}")
    if n is not None and len(a) != n:
        raise ValueError(f"{name}: {len(a)} values, expected {n} (one per sample of the strain axis)")
    return a


def _grid_spacing(x: np.ndarray, name: str) -> float:
    d = np.diff(x)
    if len(d) == 0 or not np.all(d > 0):
        raise ValueError(f"{name}: the axis must increase strictly (sort the samples, drop repeated rows)")
    return float(np.median(d))


# --------------------------------------------------------------------------- drift and plateau

DRIFT_SIGMAS = 3.0  # a drift counts when |slope L| exceeds this many of its errors (and the tolerance)


@dataclass(frozen=True)
class Drift:
    """Linear trend of y against strain over one window.

    change = slope * length: the drift across the window, with change_err from the ordinary
    least-squares slope error inflated by sqrt(2 tau_int) of the residuals (tau_int in samples,
    the correlated-noise correction; valid for tau_int much shorter than the window).
    mean, mean_err: the window's mean and its standard error (autocorr_time of the residuals).
    tolerance: the drift allowed regardless of its significance, rel_tol |mean| when given, else
    the mean's error (a drift smaller than the mean's error does not matter to the mean).
    passes: not (|change| > sigmas * change_err and |change| > tolerance)."""

    start: float
    end: float
    samples: int
    slope: float
    slope_err: float
    change: float
    change_err: float
    mean: float
    mean_err: float
    tau_int: float
    tolerance: float
    passes: bool
    reason: str


def drift_test(strain, y, *, rel_tol: float | None = None, sigmas: float = DRIFT_SIGMAS,
               tau_int: float | None = None) -> Drift:
    """Is there a significant linear trend of y over this window of strain? See Drift. Needs
    at least 8 samples. tau_int (samples): the noise's autocorrelation time when known from a
    longer stretch (a window of fewer than ~50 tau_int underestimates its own); by default
    autocorr_time of the window's residuals."""
    g = _arr("strain", strain)
    v = _arr("y", y, len(g))
    if len(g) < 8:
        raise ValueError(f"drift_test: {len(g)} samples in the window, at least 8 are needed (a longer window)")
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(v))):
        raise ValueError("drift_test: non-finite strain or y in the window (drop NaN rows first)")
    if rel_tol is not None and not (math.isfinite(rel_tol) and rel_tol >= 0):
        raise ValueError(f"drift_test: rel_tol must be a number >= 0 (a fraction of the mean), got {rel_tol!r}")
    n = len(g)
    gc = g - g.mean()
    sxx = float(np.sum(gc**2))
    if sxx <= 0:
        raise ValueError("drift_test: all samples at the same strain")
    slope = float(np.sum(gc * (v - v.mean())) / sxx)
    res = v - v.mean() - slope * gc
    tau_used = autocorr_time(res, trend_terms=2).tau_int if tau_int is None else float(tau_int)
    tau = max(tau_used, 0.5)
    s2 = float(np.sum(res**2)) / (n - 2)
    slope_err = math.sqrt(s2 / sxx * 2.0 * tau)
    length = float(g[-1] - g[0])
    mean = float(v.mean())
    mean_err = math.sqrt(s2 * 2.0 * tau / n)
    change, change_err = slope * length, slope_err * length
    tol = rel_tol * abs(mean) if rel_tol is not None else mean_err
    significant = abs(change) > sigmas * change_err
    large = abs(change) > tol
    passes = not (significant and large)
    tol_txt = f"{rel_tol:g} |mean|" if rel_tol is not None else "the mean's error"
    if passes:
        why = ("no significant drift" if not significant else "a significant drift, but within the tolerance")
    else:
        why = "a significant drift larger than the tolerance"
    reason = (f"{why}: drift across the window {change:.3g} +- {change_err:.3g} ({sigmas:g} sigma), "
              f"tolerance {tol:.3g} ({tol_txt}), tau_int {tau_used:.3g} samples" + ("" if tau_int is None else " (given)"))
    return Drift(float(g[0]), float(g[-1]), n, slope, slope_err, change, change_err, mean, mean_err,
                 tau_used, tol, passes, reason)


@dataclass(frozen=True)
class Plateau:
    """The plateau [start, end] of a curve (find_plateau), or found False with the reason.
    tested: the drift tests from the latest start back to the first failure (or the first sample)."""

    found: bool
    start: float | None
    end: float | None
    reason: str
    drift: Drift | None = None
    tested: list = field(default_factory=list)


def find_plateau(strain, y, min_length: float, *, step: float | None = None, rel_tol: float | None = None,
                 sigmas: float = DRIFT_SIGMAS, tau_int: float | None = None) -> Plateau:
    """The plateau of y(strain), ending at the last sample.

    Windows [s, s + min_length] are drift-tested (drift_test) with s going back from
    end - min_length in steps of `step` (default min_length / 4, strain); the scan stops at the
    first window that fails (a transient shows as a trend within a window of fixed length, where
    a longer window would hide it in its residuals). The plateau is [s, end] for the earliest s
    reached, then tested as a whole and shortened by `step` from its start until it passes too
    (a slow drift that no single window resolves). When the latest-starting window, the last
    min_length of strain, fails, or the data are shorter than min_length, there is no plateau:
    found False and the reason say so. Plateau.drift is the whole plateau's test. Every window is
    tested with one tau_int (samples): the one given, else that of the latest window's residuals
    (the noise assumed stationary; a stretch of the transient would inflate it). When that
    estimate is not converged (autocorr_time: fewer than 50 tau_int samples or Sokal's window
    beyond N/4) nothing is tested (found False, the reason says so). Short windows give noisy
    tau_int and so more false drifts: min_length of ~100 tau_int (strain) or more, or tau_int
    from a longer steady stretch (docs/statistics.md has the measured rates)."""
    g = _arr("strain", strain)
    v = _arr("y", y, len(g))
    if not (math.isfinite(min_length) and min_length > 0):
        raise ValueError(f"find_plateau: min_length (strain) must be a number > 0, got {min_length!r}")
    step = min_length / 4.0 if step is None else step
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"find_plateau: step (strain) must be a number > 0, got {step!r}")
    ok = np.isfinite(g) & np.isfinite(v)
    g, v = g[ok], v[ok]
    if len(g) < 8:
        return Plateau(False, None, None, f"{len(g)} finite samples: too few for a drift test (at least 8)")
    _grid_spacing(g, "strain")
    end = float(g[-1])
    eps = 1e-9 * max(1.0, abs(end), min_length)
    if end - g[0] < min_length - eps:
        return Plateau(False, None, None, f"the curve spans {end - g[0]:.3g} in strain, shorter than the "
                                          f"plateau's minimum length {min_length:g}")

    def window(lo, hi):
        sel = (g >= lo - eps) & (g <= hi + eps)
        return g[sel], v[sel]

    if tau_int is None:
        wg, wv = window(end - min_length, end)
        if len(wg) >= 8:
            a, _ = detrended_autocorr_time(wv, wg)
            tau_int = a.tau_int
            if not a.converged:
                return Plateau(False, None, None, f"not tested: the last {min_length:g} of strain ({len(wg)} samples) are "
                                                  f"too short to measure the noise's tau_int ({a.note}); pass tau_int "
                                                  f"(samples) from a longer steady stretch or a longer min_length")
    tested: list[Drift] = []
    s = end - min_length
    first = None
    while True:
        if s < g[0] - eps:
            if first is not None and first > g[0] + eps:
                s = float(g[0])  # the first sample as the last candidate start
            else:
                break
        wg, wv = window(s, s + min_length)
        if len(wg) < 8:
            return Plateau(False, None, None, f"{len(wg)} samples in a window of {min_length:g} strain: too few "
                                              f"for a drift test (at least 8; a longer min_length)", None, tested)
        d = drift_test(wg, wv, rel_tol=rel_tol, sigmas=sigmas, tau_int=tau_int)
        tested.append(d)
        if not d.passes:
            break
        first = s
        s -= step
    if first is None:
        return Plateau(False, None, None, f"no plateau: the last {min_length:g} of strain drift ({tested[0].reason})"
                       , tested[0], tested)
    stop = (f"the window from {tested[-1].start:.4g} fails ({tested[-1].reason})" if not tested[-1].passes
            else "back to the first sample")
    while True:
        wg, wv = window(first, end)
        whole = drift_test(wg, wv, rel_tol=rel_tol, sigmas=sigmas, tau_int=tau_int)
        if whole.passes or first + step > end - min_length + eps:
            break
        stop += f"; the whole from {first:.4g} drifts ({whole.reason}): start moved by {step:g}"
        first += step
    if not whole.passes:
        return Plateau(False, None, None, f"no plateau: the last {min_length:g} of strain drift as a whole "
                                          f"({whole.reason})", whole, tested)
    why = f"windows of {min_length:g} pass from {whole.start:.4g} to {end:.4g}; {stop}"
    return Plateau(True, whole.start, end, why, whole, tested)


# --------------------------------------------------------------------------- the paper's fit


def _exp(g, a, gt):
    return a * np.exp(-g / gt)


@dataclass(frozen=True)
class Noise:
    """Point noise of a normalised curve on its plateau: sd sigma, tau_int (samples), sample
    spacing (strain) and S = sigma^2 2 tau_int spacing, the noise power at zero frequency in
    strain units (what carries over between grids of different spacing)."""

    sigma: float
    tau_int: float
    spacing: float

    @property
    def S(self) -> float:
        return self.sigma**2 * 2.0 * max(self.tau_int, 0.5) * self.spacing


def plateau_noise(strain, y, start: float) -> Noise:
    """The Noise of y over strain >= start (its linear trend removed)."""
    g = _arr("strain", strain)
    v = _arr("y", y, len(g))
    sel = (g >= start) & np.isfinite(g) & np.isfinite(v)
    if sel.sum() < 8:
        raise ValueError(f"plateau_noise: {int(sel.sum())} finite samples at strain >= {start:g}, at least 8 are needed")
    gs, vs = g[sel], v[sel]
    a, res = detrended_autocorr_time(vs, gs)
    return Noise(float(np.std(res, ddof=2)), a.tau_int, _grid_spacing(gs, "strain"))


def running_mean(strain, y, width: float) -> np.ndarray:
    """Centred running mean of y over a strain window of `width` (fewer points at the ends)."""
    g = _arr("strain", strain)
    v = _arr("y", y, len(g))
    lo = np.searchsorted(g, g - 0.5 * width, side="left")
    hi = np.searchsorted(g, g + 0.5 * width, side="right")
    c = np.concatenate([[0.0], np.cumsum(v)])
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


@dataclass(frozen=True)
class TransientFit:
    """M~ - M~_ref = (M~_max - 1) exp(-gamma / gamma_trans) fitted for gamma >= fit_from.

    M~ = M / M_inf. M_max_fit = 1 + amplitude (the fit at gamma = 0); M_max_measured: 1 + the
    largest running mean (width `smoothing`, strain) of the excess over gamma <= fit_from +
    gamma_trans (the ramp and the first decay length), at M_max_measured_at, with the running
    mean's noise as error (biased up by the noise: a maximum). point_sigma: the per-point error
    used in the fit, sqrt(S / spacing) = sigma sqrt(2 tau_int), S the noise power (Noise.S) of the
    excess itself on the plateau (from max(plateau_from, ref_plateau_from): both curves' noise,
    the reference's as interpolated), so that correlated points count as 1 / (2 tau_int)
    independent ones; noise: that Noise (assumed the same during the transient). chi2_red: chi2
    with those errors over dof = (points - 2) / (2 tau_int), about 1 for a right model (a chi2 of
    dof degrees of freedom). Errors: curve_fit's covariance with absolute point errors, not
    scaled by chi2_red; they carry the noise estimate's own uncertainty (noise.tau_int's)."""

    ok: bool
    reason: str
    amplitude: float | None = None
    amplitude_err: float | None = None
    gamma_trans: float | None = None
    gamma_trans_err: float | None = None
    M_max_fit: float | None = None
    M_max_fit_err: float | None = None
    M_max_measured: float | None = None
    M_max_measured_err: float | None = None
    M_max_measured_at: float | None = None
    smoothing: float | None = None
    chi2_red: float | None = None
    dof: float | None = None
    points: int = 0
    fit_from: float | None = None
    fit_to: float | None = None
    point_sigma: float | None = None
    covariance: np.ndarray | None = None
    noise: Noise | None = None
    excess: np.ndarray | None = None  # M~ - M~_ref on the sample's strain grid (NaN outside the reference)
    notes: tuple = ()


def fit_transient(strain, M, *, M_inf: float, plateau_from: float, fit_from: float,
                  ref_strain=None, ref_M=None, ref_M_inf: float | None = None, ref_plateau_from: float | None = None,
                  smoothing: float | None = None, min_points: int = 8) -> TransientFit:
    """The paper's fit of the excess torque (see TransientFit). strain: the sample's strain axis
    (the caller's: local strain in the middle of the shear zone); M (N m) and M_inf (its plateau
    value, N m); plateau_from: where its plateau starts (find_plateau), for the point noise;
    fit_from: the first strain fitted (the end of the drive ramp). The reference (the mustard
    seeds: ref_strain, ref_M, ref_M_inf, optional ref_plateau_from) is interpolated onto the sample's
    strain grid; without one the model is M~ - 1. smoothing (strain): width of the running mean
    for the measured M~_max, default a quarter of the fitted gamma_trans."""
    g = _arr("strain", strain)
    Mv = _arr("M", M, len(g))
    _grid_spacing(g, "strain")
    for name, val in (("M_inf", M_inf), ("plateau_from", plateau_from), ("fit_from", fit_from)):
        if val is None or not math.isfinite(val):
            raise ValueError(f"fit_transient: {name} must be a finite number, got {val!r}")
    if M_inf == 0:
        raise ValueError("fit_transient: M_inf is 0 N m: no plateau torque to normalise by")
    if smoothing is not None and not (math.isfinite(smoothing) and smoothing > 0):
        raise ValueError(f"fit_transient: smoothing must be a strain width > 0 (or None: gamma_trans / 4), got {smoothing!r}")
    Mt = Mv / M_inf
    notes = []
    have_ref = ref_strain is not None or ref_M is not None
    if have_ref:
        if ref_strain is None or ref_M is None or ref_M_inf is None:
            raise ValueError("fit_transient: the reference needs ref_strain, ref_M and ref_M_inf "
                             "(or none of them: fit M~ - 1)")
        rg = _arr("ref_strain", ref_strain)
        rM = _arr("ref_M", ref_M, len(rg))
        _grid_spacing(rg, "ref_strain")
        if ref_M_inf == 0 or not math.isfinite(ref_M_inf):
            raise ValueError(f"fit_transient: ref_M_inf must be a finite non-zero torque (N m), got {ref_M_inf!r}")
        base = np.interp(g, rg, rM / ref_M_inf, left=np.nan, right=np.nan)
        if np.any(np.isnan(base) & (g >= fit_from)):
            notes.append(f"the reference covers strain {rg[0]:.3g} to {rg[-1]:.3g}: the sample's points outside are not fitted")
        p_from = max(plateau_from, ref_plateau_from if ref_plateau_from is not None else plateau_from)
    else:
        base = np.ones_like(g)
        notes.append("no reference: the model is M~ - 1 = (M~_max - 1) exp(-gamma / gamma_trans)")
        p_from = plateau_from
    y = Mt - base
    try:  # the excess itself on the (common) plateau: both curves' noise
        noise = plateau_noise(g, y, p_from)
    except ValueError as exc:
        return TransientFit(False, f"no point error: {exc} (the plateau of the excess, both curves present)",
                            excess=y, notes=tuple(notes), fit_from=float(fit_from))
    S = noise.S
    sig = math.sqrt(S / noise.spacing)
    sel = np.isfinite(y) & (g >= fit_from)
    gf, yf = g[sel], y[sel]
    common = dict(point_sigma=sig, excess=y, notes=tuple(notes), fit_from=float(fit_from), noise=noise)
    if len(gf) < min_points:
        return TransientFit(False, f"{len(gf)} points at strain >= {fit_from:g} (fewer than {min_points})", **common)
    span = float(gf[-1] - gf[0])
    # starting values: log-linear fit over the points above three point errors
    a0, gt0 = float(yf[0]) if yf[0] != 0 else sig, 0.2 * span
    big = yf > 3 * sig if yf[0] > 0 else yf < -3 * sig
    if big.sum() >= 3:
        c = np.polyfit(gf[big], np.log(np.abs(yf[big])), 1)
        if c[0] < 0:
            gt0 = min(-1.0 / c[0], 10 * span)
            a0 = math.copysign(math.exp(c[1]), yf[0])
    try:
        p, cov = curve_fit(_exp, gf, yf, p0=(a0, gt0), sigma=np.full(len(gf), sig), absolute_sigma=True,
                           bounds=([-np.inf, 1e-6 * span], [np.inf, 1e3 * span]), maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        return TransientFit(False, f"curve_fit failed ({exc})", **common)
    e = np.sqrt(np.abs(np.diag(cov)))
    if not np.all(np.isfinite(e)):
        return TransientFit(False, "singular covariance: the excess does not decay within the fitted range", **common)
    if p[1] >= 0.99e3 * span or p[1] <= 2e-6 * span:
        return TransientFit(False, f"gamma_trans {p[1]:.3g} at the bound of the fit: the transient is not resolved", **common)
    tau_eff = max(noise.tau_int, 0.5)
    dof = (len(gf) - 2) / (2.0 * tau_eff)  # independent points: correlated ones count 1 / (2 tau_int)
    chi2 = float(np.sum(((yf - _exp(gf, *p)) / sig) ** 2))
    chi2_red = chi2 / dof
    if p[0] < 0:
        notes.append("the fitted excess is negative (M~_max < 1): a deficit, not the paper's excess")
    w = 0.25 * p[1] if smoothing is None else smoothing
    ys = running_mean(g[np.isfinite(y)], y[np.isfinite(y)], w)
    gs = g[np.isfinite(y)]
    near = gs <= fit_from + p[1]
    if near.any():
        k = int(np.argmax(np.where(near, ys * np.sign(p[0] or 1.0), -np.inf)))
        meas, at = 1.0 + float(ys[k]), float(gs[k])
        meas_err = math.sqrt(S / max(w, noise.spacing))
    else:
        meas = at = meas_err = None
    common["notes"] = tuple(notes)
    return TransientFit(True, "fitted", float(p[0]), float(e[0]), float(p[1]), float(e[1]), 1.0 + float(p[0]), float(e[0]),
                        meas, meas_err, at, float(w), chi2_red, dof, len(gf), fit_to=float(gf[-1]), covariance=cov,
                        **common)


# --------------------------------------------------------------------------- orientational relaxation

ALIGN_SIGMAS = 2.0  # resolution and "already at the plateau" tests of fit_alignment, in combined standard errors
ALIGN_MIN_BINS = 5  # three parameters and at least two degrees of freedom
P_FLAT = 0.05  # fit_alignment: the bins count as one plateau when their chi2 about it has p >= this
ALIGN_METHOD = ("weighted least squares (scipy curve_fit, absolute_sigma) of S(gamma) = S_inf - (S_inf - S_0) "
                "exp(-gamma / gamma_align), averaged over each strain bin, to the binned S of the orientation "
                "transient with their bootstrap errors; errors x sqrt(chi2/dof) where chi2/dof > 1 (transient.fit_alignment)")


def _relax_bins(lo: np.ndarray, hi: np.ndarray):
    """S_inf - (S_inf - S_0) exp(-gamma / gamma_align) averaged over each bin [lo, hi] (uniform in strain)."""
    w = hi - lo

    def model(_x, S0, Sinf, ga):
        avg = np.exp(-lo / ga) * -np.expm1(-w / ga) * ga / w
        return Sinf - (Sinf - S0) * avg

    return model


@dataclass(frozen=True)
class AlignmentFit:
    """The orientational relaxation from the isotropic start, S(gamma) = S_inf - (S_inf - S_0)
    exp(-gamma / gamma_align), fitted to the strain bins of the order parameter S (fit_alignment).

    ok: gamma_align resolved (value and error given). Otherwise reason says why ("not measured:
    ...") and, where the data bound it, upper_bound (the first bin already at the plateau:
    gamma_align below that bin's end strain) or lower_bound (S still relaxing at the end: gamma_align
    beyond the strain covered). Errors: curve_fit's covariance with the bins' errors taken as
    absolute, times error_scale = sqrt(max(1, chi2/dof)) (a model that misses the data by more than
    the errors, e.g. an overshoot of S, widens them). That error takes the bins as independent, while
    neighbouring bins share tracer grains: the analysis widens it with with_grain_bootstrap (error_fit
    keeps the fit's own, bootstrap the resamples' spread). bins: the bins fitted (those
    with a finite S and error > 0), dropped: the others; strain_covered: the end of the last bin
    fitted; first_bin_end, first_bin_width: the end and width of the first; plateau, plateau_err: the weighted mean of the last
    quarter of the bins (at least 2) and its error (the larger of the scatter and the own errors over
    sqrt(bins)), the model-free plateau of the "already at the plateau" test."""

    ok: bool
    reason: str
    gamma_align: float | None = None
    gamma_align_err: float | None = None
    S_0: float | None = None
    S_0_err: float | None = None
    S_inf: float | None = None
    S_inf_err: float | None = None
    chi2: float | None = None
    dof: int | None = None
    chi2_red: float | None = None
    p: float | None = None
    error_scale: float | None = None
    bins: int = 0
    dropped: int = 0
    strain_covered: float | None = None
    first_bin_end: float | None = None
    plateau: float | None = None
    plateau_err: float | None = None
    upper_bound: float | None = None
    lower_bound: float | None = None
    first_bin_width: float | None = None
    error_fit: float | None = None
    bootstrap: dict | None = None

    def record(self) -> tuple[dict, dict]:
        """(the results.json quantity orientation_evolution.alignment_strain, the fit's details
        orientation_evolution.alignment_fit): plain dicts, None for what is not there."""
        q = {"value": self.gamma_align if self.ok else None, "error": self.gamma_align_err if self.ok else None,
             "unit": "1", "method": ALIGN_METHOD}
        if not self.ok:
            q["note"] = self.reason
        q["upper_bound"], q["lower_bound"] = self.upper_bound, self.lower_bound  # always there: one key tree
        d = {"reason": self.reason, "model": "S(gamma) = S_inf - (S_inf - S_0) exp(-gamma / gamma_align), bin-averaged",
             "S_0": {"value": self.S_0, "error": self.S_0_err, "unit": "1"},
             "S_inf": {"value": self.S_inf, "error": self.S_inf_err, "unit": "1"},
             "chi2": self.chi2, "dof": self.dof, "chi2_red": self.chi2_red, "p": self.p, "error_scale": self.error_scale,
             "bins": self.bins, "bins_dropped": self.dropped, "strain_covered": self.strain_covered,
             "first_bin_end": self.first_bin_end, "plateau_S": {"value": self.plateau, "error": self.plateau_err, "unit": "1"},
             "sigmas": ALIGN_SIGMAS}
        if self.bootstrap is not None:
            q["method"] = ALIGN_METHOD + "; " + ALIGN_BOOTSTRAP_METHOD
            d["gamma_align_error_fit"] = self.error_fit
            d["grain_bootstrap"] = self.bootstrap
        return q, d


def fit_alignment(strain_edges, S, S_err, *, sigmas: float = ALIGN_SIGMAS, min_bins: int = ALIGN_MIN_BINS,
                  start: tuple | None = None) -> AlignmentFit:
    """gamma_align of the orientational relaxation from the isotropic start (see AlignmentFit).

    strain_edges: the n + 1 edges of the strain bins (the orientation transient's strain axis), S
    and S_err: the n bins' order parameter and its error (None / NaN / error <= 0: the bin is
    dropped). The model is averaged over each bin (the bins are wide next to gamma_align: a bin
    value is the order of all its tracer samples), so S_0 is the value at strain 0, not the first
    bin's. Refused (ok False, the reason):
    - fewer than min_bins bins;
    - the first bin already at the plateau: every bin consistent with the mean of the last quarter
      of the bins (chi2 p >= P_FLAT) and the first within `sigmas` combined errors of it. The
      relaxation then happens inside the first bin (or S does not change at all) and no fit can
      separate S_0 from gamma_align; upper_bound = the first bin's
      end strain (gamma_align is smaller: for an isotropic start S_0 ~ 0, a first bin within
      2 errors of S_inf puts gamma_align well below its width);
    - curve_fit failing or a singular covariance;
    - gamma_align >= the strain covered (S still relaxing at the end): lower_bound = strain covered;
    - gamma_align < the first bin's width (only the first bin on the transient): upper_bound = its end;
    - gamma_align within `sigmas` of its errors of 0 (not resolved from the noise): upper_bound =
      gamma_align + `sigmas` errors, or lower_bound = the strain covered where that is beyond it.
    S_0 and S_inf are bounded to [0, 1] (S is the order tensor's largest eigenvalue). start: one
    (S_0, S_inf, gamma_align) to start curve_fit from instead of the six gamma_align starts spread
    over the strain covered (with_grain_bootstrap refits resamples from the fit's own optimum)."""
    from scipy.stats import chi2 as _chi2  # here: scipy.stats costs import time the runner does not need

    e = np.asarray(strain_edges, float)
    if e.ndim != 1 or len(e) < 2 or not np.all(np.isfinite(e)) or not np.all(np.diff(e) > 0):
        raise ValueError("fit_alignment: strain_edges must be a strictly increasing 1-D list of at least 2 finite strains")
    n = len(e) - 1
    v = np.array([np.nan if x is None else float(x) for x in S], float)
    s = np.array([np.nan if x is None else float(x) for x in S_err], float)
    if len(v) != n or len(s) != n:
        raise ValueError(f"fit_alignment: {len(v)} S and {len(s)} errors for {n} strain bins (one per bin)")
    keep = np.isfinite(v) & np.isfinite(s) & (s > 0)
    lo, hi, v, s = e[:-1][keep], e[1:][keep], v[keep], s[keep]
    m, dropped = int(keep.sum()), int(n - keep.sum())
    base = dict(bins=m, dropped=dropped)
    if m < min_bins:
        return AlignmentFit(False, f"not measured: {m} strain bins with S and an error (at least {min_bins}: three "
                                   "parameters and two degrees of freedom)", **base)
    covered, first_end, w1 = float(hi[-1]), float(hi[0]), float(hi[0] - lo[0])
    base.update(strain_covered=covered, first_bin_end=first_end, first_bin_width=w1)
    q = max(2, m // 4)
    wq = 1.0 / s[-q:] ** 2
    plat = float(np.sum(wq * v[-q:]) / np.sum(wq))
    plat_err = max(float(np.std(v[-q:], ddof=1)), float(np.sqrt(np.mean(s[-q:] ** 2)))) / math.sqrt(q)
    base.update(plateau=plat, plateau_err=plat_err)
    # "at the plateau from the first bin" only where every bin is consistent with that plateau: a slow
    # relaxation whose first bin happens to lie near the late mean is fitted, not bounded by the first bin
    c2_flat = float(np.sum((v - plat) ** 2 / (s**2 + plat_err**2)))
    flat = float(_chi2.sf(c2_flat, m - 1)) >= P_FLAT
    if flat and abs(v[0] - plat) <= sigmas * math.hypot(s[0], plat_err):
        return AlignmentFit(False, f"not measured: S of the first strain bin ({lo[0]:.3g} to {first_end:.3g}: {v[0]:.3g} +- "
                                   f"{s[0]:.2g}) already equals the plateau of the last {q} bins ({plat:.3g} +- {plat_err:.2g}) "
                                   f"within {sigmas:g} combined errors: the orientation relaxes within the first bin "
                                   f"(gamma_align < {first_end:.3g}, an upper bound) or does not change",
                            upper_bound=first_end, **base)
    model = _relax_bins(lo, hi)
    x = np.arange(m, dtype=float)
    # S is the order tensor's largest eigenvalue: 0 <= S <= 1 at the start and on the plateau
    s0, sinf = float(np.clip(v[0], 0.0, 1.0)), float(np.clip(plat, 0.0, 1.0))
    starts = [tuple(start)] if start is not None else [(s0, sinf, float(g0)) for g0 in np.geomspace(0.5 * w1, covered, 6)]
    p, cov, c2, why = best_curve_fit(model, x, v, s, starts,
                                     ([0.0, 0.0, 1e-3 * w1], [1.0, 1.0, 1e3 * covered]), 20000)
    if p is None:
        return AlignmentFit(False, f"not measured: curve_fit failed ({why})", **base)
    dof = m - 3
    red = c2 / dof
    scale = math.sqrt(max(1.0, red))
    err = np.sqrt(np.abs(np.diag(cov))) * scale
    fit = dict(S_0=float(p[0]), S_inf=float(p[1]), chi2=c2, dof=dof, chi2_red=red, p=float(_chi2.sf(c2, dof)), error_scale=scale)
    ga = float(p[2])
    if not np.all(np.isfinite(err)):
        return AlignmentFit(False, f"not measured: singular covariance (gamma_align {ga:.3g} not determined by the bins)", **base, **fit)
    fit.update(S_0_err=float(err[0]), S_inf_err=float(err[1]))
    ok, why, upper, lower = _judge_alignment(ga, float(err[2]), covered, w1, first_end, sigmas)
    return AlignmentFit(ok, why, ga if ok else None, float(err[2]) if ok else None, upper_bound=upper, lower_bound=lower,
                        **base, **fit)


def _judge_alignment(ga: float, e: float, covered: float, w1: float, first_end: float, sigmas: float):
    """fit_alignment's verdict on a fitted gamma_align with error e: (ok, reason, upper_bound,
    lower_bound); see fit_alignment for the rules. with_grain_bootstrap applies it again to the
    widened error."""
    txt = f"gamma_align {ga:.3g} +- {e:.2g}"
    if ga >= covered:
        return (False, f"not measured: {txt} is not below the strain covered ({covered:.3g}): S has not reached its "
                       f"plateau (gamma_align > {covered:.3g}, a lower bound)", None, covered)
    if ga < w1:
        return (False, f"not measured: {txt} is below the first strain bin's width ({w1:.3g}): only that bin lies on the "
                       f"transient (gamma_align < {first_end:.3g}, an upper bound)", first_end, None)
    if ga <= sigmas * e:  # not resolved: bounded above by gamma + sigmas x error, never by one neighbour
        bound = ga + sigmas * e
        if bound >= covered:
            return (False, f"not measured: {txt} is within {sigmas:g} errors of 0 and its upper end ({bound:.3g}) beyond "
                           f"the strain covered: not resolved (a lower bound {covered:.3g})", None, covered)
        return (False, f"not measured: {txt} is within {sigmas:g} errors of 0: not resolved (gamma_align < {bound:.3g}, an "
                       "upper bound)", bound, None)
    return True, "fitted", None, None


ALIGN_BOOTSTRAP_METHOD = ("error the largest of that, the standard deviation of gamma_align refitted to joint "
                          "grain-bootstrap resamples of the S bins (one draw of the tracer grains for all bins: the bins "
                          "share grains) and half their 16-84% range with the resamples the fit bounds counted at their "
                          "bounds (transient.with_grain_bootstrap)")
ALIGN_MIN_RESOLVED = 0.8  # with_grain_bootstrap: a fit resolved in fewer of its resamples is not resolved


def with_grain_bootstrap(fit: AlignmentFit, strain_edges, S_boot, S_err, *, sigmas: float = ALIGN_SIGMAS) -> AlignmentFit:
    """fit with its gamma_align error widened to the spread over grain-bootstrap resamples.

    S_boot: resamples x bins of S (order.binned_S_bootstrap: the grains drawn once for all bins),
    S_err: the bins' errors, as given to fit_alignment, strain_edges the same edges. The fit's error
    takes the bins as independent; tracer grains seen in several bins make them correlated (a grain
    that aligns late lowers every bin it is in), which only the joint resampling sees. Each
    resample is refitted by fit_alignment with the same errors, started from the fit's optimum (and
    from fit_alignment's own starts where that start is not resolved). A resample the fit refuses
    with a lower bound (gamma_align beyond the strain covered) or an upper bound counts at that
    bound, one that fails outright is left out. Then:
    - fewer than ALIGN_MIN_RESOLVED of the counted resamples resolved: not resolved, with the strain
      covered as a lower bound when more resamples run beyond it than fall below, else
      gamma_align + `sigmas` widened errors as an upper bound (never laxer than the fit);
    - else gamma_align_err = the largest of the fit's own error, the resolved resamples' standard
      deviation and half the 16-84% range of the counted ones, and fit_alignment's tests are applied
      again with it (a gamma_align within `sigmas` widened errors of 0 is not resolved).
    The fit's own error is kept as error_fit and the spread in bootstrap (resamples, resolved,
    beyond_covered, below, failed, sd, p16, p84). A fit that is not resolved comes back unchanged
    (its bounds come from the data, not the spread)."""
    if not fit.ok:
        return fit
    S_boot = np.atleast_2d(np.asarray(S_boot, float))
    start = (fit.S_0, fit.S_inf, fit.gamma_align)
    ga, beyond, below, failed = [], [], [], 0
    for row in S_boot:
        f = fit_alignment(strain_edges, row, S_err, sigmas=sigmas, start=start)
        if not f.ok:
            f = fit_alignment(strain_edges, row, S_err, sigmas=sigmas)
        if f.ok:
            ga.append(f.gamma_align)
        elif f.lower_bound is not None:
            beyond.append(f.lower_bound)
        elif f.upper_bound is not None:
            below.append(f.upper_bound)
        else:
            failed += 1
    counted = np.array(ga + beyond + below, float)
    n, k = len(counted), len(ga)
    boot = {"resamples": len(S_boot), "resolved": k, "beyond_covered": len(beyond), "below": len(below), "failed": failed,
            "sd": float(np.std(ga, ddof=1)) if k >= 2 else None,
            "p16": float(np.percentile(counted, 16)) if n else None, "p84": float(np.percentile(counted, 84)) if n else None}
    covered = fit.strain_covered
    spreads = [fit.gamma_align_err]
    if boot["sd"] is not None:
        spreads.append(boot["sd"])
    if n:
        spreads.append(0.5 * (boot["p84"] - boot["p16"]))
    err = max(spreads)
    kept = dict(error_fit=fit.gamma_align_err, bootstrap=boot)
    if k < ALIGN_MIN_RESOLVED * n or n == 0:
        head = (f"not measured: gamma_align {fit.gamma_align:.3g} is resolved in only {k} of {n} grain-bootstrap resamples "
                f"({len(beyond)} beyond the strain covered, {len(below)} below the resolution, {failed} failed)")
        if len(beyond) > len(below):
            return replace(fit, ok=False, reason=f"{head}: S may still be relaxing at the end (gamma_align > {covered:.3g}, "
                                                 "a lower bound)", gamma_align=None, gamma_align_err=None, lower_bound=covered,
                           **kept)
        bound = fit.gamma_align + sigmas * err
        return replace(fit, ok=False, reason=f"{head}: not resolved (gamma_align < {bound:.3g}, an upper bound)",
                       gamma_align=None, gamma_align_err=None, upper_bound=bound, **kept)
    ok, why, upper, lower = _judge_alignment(fit.gamma_align, err, covered, fit.first_bin_width, fit.first_bin_end, sigmas)
    if not ok:
        return replace(fit, ok=False, reason=why + " (the error widened by the grain bootstrap)", gamma_align=None,
                       gamma_align_err=None, upper_bound=upper, lower_bound=lower, **kept)
    return replace(fit, gamma_align_err=err, **kept)


def alignment_from_transient(oe: dict) -> AlignmentFit | None:
    """fit_alignment of an orientation-transient record (results.json orientation_evolution:
    strain_edges and S, a list of {value, error}); None where the record has no S bins."""
    if not isinstance(oe, dict) or not oe.get("S") or not oe.get("strain_edges"):
        return None

    def part(x, k):
        return x.get(k) if isinstance(x, dict) else (x if k == "value" else None)

    S = oe["S"]
    edges = oe["strain_edges"]
    if len(edges) != len(S) + 1:
        return AlignmentFit(False, f"not measured: {len(S)} S bins for {len(edges) - 1} strain bins")
    try:
        return fit_alignment(edges, [part(x, "value") for x in S], [part(x, "error") for x in S])
    except (TypeError, ValueError) as exc:  # a hand-edited or damaged record: say so, do not stop the figure set
        return AlignmentFit(False, f"not measured: {exc}")


# --------------------------------------------------------------------------- inertial correction


@dataclass(frozen=True)
class InertialCorrection:
    """M_walls = M - dL_z/dt (N m) per row, with dLdt and how it was taken (method)."""

    corrected: np.ndarray
    dLdt: np.ndarray
    method: str


def inertial_correction(t, M, L_z, *, interval_mean: bool = True, window: int | None = None,
                        polyorder: int = 2) -> InertialCorrection:
    """The torque the grains pass on to the static walls, M - dL_z/dt.

    Sign convention (the series column drive_torque, runner.SERIES): M is the axial torque the
    motor applies to keep the disc at Omega, i.e. the torque the disc exerts ON THE GRAINS,
    along +z (runner._series_row writes -drive_torque_z, the torque BY THE GRAINS on the disc that
    the kernels accumulate in torque_acc). L_z: the grains' total angular momentum about the
    axis (kg m^2/s). Newton for the grains: dL_z/dt = M + M_static walls, so M - dL_z/dt is
    the torque by the grains on the ring and side walls, the friction part; in a steady state it
    equals M. Pass -drive_torque_z (or -M_on_disc) as M for a series in the other sign.

    interval_mean (the series' drive_torque is the mean over the steps since the previous row):
    dL_z/dt over (t[i-1], t[i]] is (L[i] - L[i-1]) / (t[i] - t[i-1]) exactly, so the first row is
    NaN; `window` (odd, samples) then smooths the difference by a Savitzky-Golay filter of
    `polyorder` (exact for polynomials of that order). Otherwise (M sampled at t[i]): dL_z/dt is
    the Savitzky-Golay derivative of L_z over `window` samples (required, uniform t)."""
    tv = _arr("t", t)
    Mv = _arr("M", M, len(tv))
    L = _arr("L_z", L_z, len(tv))
    dt = np.diff(tv)
    if len(tv) < 3 or not np.all(dt > 0):
        raise ValueError("inertial_correction: t must increase strictly over at least 3 rows (seconds)")
    if window is not None and (window < polyorder + 2 or window % 2 == 0):
        raise ValueError(f"inertial_correction: window must be an odd number of samples >= polyorder + 2 "
                         f"(polyorder {polyorder}), got {window}")
    uniform = bool(np.allclose(dt, dt.mean(), rtol=1e-6, atol=0.0))
    if interval_mean:
        d = np.full(len(tv), np.nan)
        d[1:] = np.diff(L) / dt
        method = "backward difference (L[i] - L[i-1]) / (t[i] - t[i-1]), the mean of dL_z/dt over the row's interval"
        if window is not None:
            if not uniform:
                raise ValueError("inertial_correction: smoothing (window) needs uniformly spaced rows")
            if window > len(tv) - 1:
                raise ValueError(f"inertial_correction: window {window} is longer than the {len(tv) - 1} differences")
            d[1:] = savgol_filter(d[1:], window, polyorder)
            method += f", smoothed by Savitzky-Golay (window {window} rows, polyorder {polyorder})"
    else:
        if window is None:
            raise ValueError("inertial_correction: M sampled at the rows (interval_mean False) needs a window "
                             "(odd, samples) for the Savitzky-Golay derivative")
        if not uniform:
            raise ValueError("inertial_correction: the Savitzky-Golay derivative needs uniformly spaced rows")
        if window > len(tv):
            raise ValueError(f"inertial_correction: window {window} is longer than the {len(tv)} rows")
        d = savgol_filter(L, window, polyorder, deriv=1, delta=float(dt.mean()))
        method = f"Savitzky-Golay derivative of L_z (window {window} rows, polyorder {polyorder})"
    return InertialCorrection(Mv - d, d, method)


# --------------------------------------------------------------------------- ensembles


@dataclass(frozen=True)
class EnsembleCurve:
    """Mean and standard error over seeds of curves on a common strain grid; n per point."""

    strain: np.ndarray
    mean: np.ndarray
    se: np.ndarray  # NaN where fewer than 2 curves cover the point
    spread: np.ndarray  # sample standard deviation over the curves
    n: np.ndarray


def ensemble_curve(curves, grid=None) -> EnsembleCurve:
    """Combine curves [(strain, y), ...] (each strictly increasing in strain) by interpolating
    onto `grid` (default: the first curve's strain within the range all curves cover)."""
    cs = [(_arr("strain", c[0]), _arr("y", c[1])) for c in curves]
    if not cs:
        raise ValueError("ensemble_curve: no curves")
    for i, (x, y) in enumerate(cs):
        if len(x) != len(y):
            raise ValueError(f"ensemble_curve: curve {i} has {len(x)} strains and {len(y)} values")
        _grid_spacing(x, f"curve {i} strain")
    if grid is None:
        lo = max(x[0] for x, _ in cs)
        hi = min(x[-1] for x, _ in cs)
        if lo > hi:
            raise ValueError("ensemble_curve: the curves share no strain range; pass a grid")
        x0 = cs[0][0]
        grid = x0[(x0 >= lo) & (x0 <= hi)]
    grid = _arr("grid", grid)
    Y = np.array([np.interp(grid, x, y, left=np.nan, right=np.nan) for x, y in cs])
    ok = np.isfinite(Y)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.nansum(Y, axis=0) / np.maximum(n, 1), np.nan)
        dev = np.where(ok, Y - mean, 0.0)
        var = np.where(n > 1, np.sum(dev**2, axis=0) / np.maximum(n - 1, 1), np.nan)
    spread = np.sqrt(var)
    return EnsembleCurve(grid, mean, spread / np.sqrt(np.maximum(n, 1)), spread, n)


@dataclass(frozen=True)
class EnsembleValue:
    """mean +- se (standard error over the N values, None with fewer than 2), spread = sd."""

    mean: float | None
    se: float | None
    spread: float | None
    n: int

    def describe(self, unit: str = "1") -> str:
        if self.mean is None:
            return f"no value (N = {self.n})"
        if self.se is None:
            return f"{self.mean:.4g} {unit} (N = 1: no error)"
        return f"{self.mean:.4g} +- {self.se:.2g} {unit} (standard error over N = {self.n} seeds)"


def ensemble_value(values) -> EnsembleValue:
    """Mean +- standard error over seeds of the finite values (None and NaN dropped; N stated)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if len(v) == 0:
        return EnsembleValue(None, None, None, 0)
    if len(v) == 1:
        return EnsembleValue(float(v[0]), None, None, 1)
    sd = float(np.std(v, ddof=1))
    return EnsembleValue(float(v.mean()), sd / math.sqrt(len(v)), sd, len(v))
