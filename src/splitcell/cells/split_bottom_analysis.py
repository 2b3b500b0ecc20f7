"""The split-bottom cell's analysis: results.json from the binned samples in run.h5/measure.

`analyze(run_dir)` reads RUN_DIR/run.h5 (written by the runner and measure.Sampler) and
RUN_DIR/summary.json, computes what the scene's `measurements` section asks for and nothing
else, writes RUN_DIR/results.json and PNG plots in RUN_DIR/plots/, and returns the results.
splitcell.analysis.analyze_run reaches it through the cell (cells/split_bottom.py).

Measurement objects, one per results.json section; each is built from the run (and what it
depends on), `compute()` fills its properties and returns itself, `to_json()` gives its section:

    ShearZone(run, win)                       -> "shear_zone"   (R_c, W, gamma_dot_max, phi_bulk, ...)
    Bands(run, win, zone, count, width, tr)   -> "bands"
    Order(run, win, zone)                     -> "surface", "bulk", "order_samples"
    Torque(run, zone, reference, note)        -> "torque"       (M_inf, the curve, the transient fit)
    Orientation(run, zone, tr)                -> "orientation_evolution" (with alignment_strain: S's relaxation fit)

Every quantity is a dict {"value", "error", "unit"} (SI units; angles in degrees), with
"method" where the error method is not the default. docs/measurements.md lists every key.

Conventions
- Local frame of a grain: e_flow = sign(Omega) e_phi, e_in = -e_r (toward the rotation axis),
  e_z. Angles theta are in-plane angles of the grain axis to e_flow, folded to (-90, 90] deg,
  positive when the axis oriented along the flow tilts toward the axis (the flow-aligning,
  extensional side of the local shear, since omega(r) falls with r).
- Shear-zone profile: omega(r)/Omega = 1/2 + 1/2 erf((R_c - r)/W), R_c the centre (m), W > 0
  the width (m); the profile falls with r (the issue text's erf((r - R_c)/W) is the same curve
  mirrored for a profile rising with r).
- Shear rate gamma_dot(r) = |r d omega/dr| (1/s); from the fit
  gamma_dot(r) = |Omega| r / (sqrt(pi) W) exp(-((r - R_c)/W)^2).
- Driven time t_eff (s): the disc's rotation angle over Omega. With a linear start ramp of
  length tau, t_eff = s^2 / (2 tau) for s < tau and s - tau/2 after, s = t - t_drive.
- Nominal strain gamma_nom = |Omega| R_p t_eff / H; local strain gamma_loc = gamma_dot_max t_eff
  with gamma_dot_max = |Omega| R_c / (sqrt(pi) W), the fitted surface shear rate at r = R_c.
- Steady window: the last `steady_fraction` of the samples, cut into up to 10 blocks of
  consecutive samples (at least 8 when the window has 8 samples or more). Means: standard
  error of the block means. Fits and eigen-decompositions: the larger of the fit covariance
  and the leave-one-block-out jackknife over the same blocks, as each entry says.
- Torque and the order tensor's S, D, theta_av (surface, bulk): the standard error from the
  integrated autocorrelation time of the per-row / per-sample values (stats.autocorr_time),
  tau_int reported in samples and strain next to each; the torque's M_inf over the plateau that
  passes transient.find_plateau's drift test (issue 15).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import yaml
from scipy.optimize import brentq, curve_fit
from scipy.special import erf

from ..drive import effective_time
from ..frames import bulk_region
from ..order import moment_from_sums as _moment_from_sum
from ..order import binned_S_bootstrap, order_from_axes, order_parameters, order_tensor, wrap_deg
from ..quantities import clean as _clean
from ..quantities import finite as _f
from ..quantities import json_default as _json_default
from ..quantities import not_fitted as _not_fitted
from ..quantities import quantity as _q
from ..quantities import rounded_list as _list
from ..runfolder import AnalysisError
from ..runfolder import scene_get as _scene_get
from ..stats import jackknife as _jackknife
from ..stats import max_err as _max_err
from ..stats import se as _se
from ..steady import Window, steady_window
from ..stats import autocorr_time, best_curve_fit, block_error_tau, detrended_autocorr_time
from ..transient import alignment_from_transient, find_plateau, fit_transient, inertial_correction, with_grain_bootstrap

THETA_EDGES = np.linspace(-90.0, 90.0, 37)
MIN_BIN_COUNT = 3  # grain-samples a field bin needs to enter a profile
MIN_TRACERS_FIT = 30  # tracers a theta histogram needs to be fitted
SIGMA_FLOOR = 1e-3  # smallest per-bin error of omega/Omega, for bins without scatter
STRAIN_BINS = 20  # strain bins of the orientation evolution (at most)
BOOTSTRAP = 100  # bootstrap resamples (tracer grains) for S against strain


# --------------------------------------------------------------------------- the run folder


@dataclass
class Run:
    """What analyze_run needs from a run folder (SI units)."""

    path: Path
    scene: dict
    meas: dict
    summary: dict
    attrs: dict
    series: dict
    rows: dict
    d: float
    rho: float
    g: float
    omega: float
    R_p: float
    R_cont: float
    H: float | None
    H_source: str
    t_drive: float
    ramp: float
    tables: set = field(default_factory=set)

    # ---- time and strain
    def t_eff(self, t) -> np.ndarray:
        """Driven time equivalent of the disc rotation, s: angle / Omega (ramp accounted for)."""
        return effective_time(t, self.t_drive, self.ramp)

    def nominal_strain(self, t) -> np.ndarray:
        """|Omega| R_p t_eff / H (1)."""
        if not self.H:
            return np.full(np.shape(t), np.nan)
        return abs(self.omega) * self.R_p * self.t_eff(t) / self.H

    def sample_index(self, steps: np.ndarray) -> np.ndarray:
        """Index into /measure/rows of each table row, by step."""
        rs = self.rows["step"]
        idx = np.clip(np.searchsorted(rs, steps), 0, max(len(rs) - 1, 0))
        return idx


def load_run(run_dir: str | Path) -> Run:
    """Read the scene, summary, series, rows and the table names of a run folder."""
    path = Path(run_dir)
    h5p = path / "run.h5"
    if not h5p.exists():
        raise AnalysisError(f"{h5p} does not exist")
    summary = {}
    if (path / "summary.json").exists():
        summary = json.loads((path / "summary.json").read_text())
    with h5py.File(h5p, "r") as f:
        if "provenance" not in f or "scene_yaml" not in f["provenance"].attrs:
            raise AnalysisError(f"{h5p}: /provenance has no scene_yaml attribute")
        sy = f["provenance"].attrs["scene_yaml"]
        scene = yaml.safe_load(sy.decode() if isinstance(sy, bytes) else str(sy))
        if "device" in f["provenance"].attrs and "device" not in summary:
            dv = f["provenance"].attrs["device"]
            summary = dict(summary, device=dv.decode() if isinstance(dv, bytes) else str(dv))
        series = {k: f["series"][k][()] for k in f["series"]} if "series" in f else {}
        attrs, rows, tables = {}, {"step": np.zeros(0, int), "time": np.zeros(0), "strain": np.zeros(0), "surface_height": np.zeros(0)}, set()
        if "measure" in f:
            g = f["measure"]
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
            tables = {k for k in g if isinstance(g[k], h5py.Group)}
            if "rows" in g:
                rows = {k: g["rows"][k][()] for k in g["rows"]}
    meas = scene.get("measurements") or {}
    d = float(_scene_get(scene, "particles.diameter"))
    omega = float(_scene_get(scene, "drive.omega"))
    t_drive = attrs.get("drive_start_s", summary.get("drive_start_s"))
    if t_drive is None:
        ph = series.get("phase")
        t_drive = float(series["time"][np.argmax(ph >= 1)] + _scene_get(scene, "drive.start", 0.0)) if ph is not None and np.any(ph >= 1) else 0.0
    H = _scene_get(scene, "geometry.fill_height")
    H_source = "geometry.fill_height"
    if H is None and "fill_height" in attrs:
        H = float(attrs["fill_height"])
        H_source = "/measure attribute fill_height (the runner's H from particle_count and fill.packing_fraction)"
    if H is None:
        zs = rows.get("surface_height")
        if zs is not None and len(zs):
            H = float(np.mean(zs))
            H_source = "mean of /measure/rows/surface_height (geometry.fill_height is null)"
        else:
            H_source = "unknown (no fill_height and no surface height samples)"
    return Run(
        path=path, scene=scene, meas=meas, summary=summary, attrs=attrs, series=series, rows=rows, d=d,
        rho=float(_scene_get(scene, "material.density")), g=abs(float(_scene_get(scene, "run.gravity", 9.81))),
        omega=omega, R_p=0.5 * float(_scene_get(scene, "geometry.disc_diameter")),
        R_cont=0.5 * float(_scene_get(scene, "geometry.container_diameter")), H=None if H is None else float(H),
        H_source=H_source, t_drive=float(t_drive), ramp=float(_scene_get(scene, "drive.ramp", 0.0)), tables=tables,
    )


def _block_sums(run: Run, win: Window, table: str, keys: list[str]) -> dict:
    """Per-block sums over the samples of /measure/<table>/<key>: arrays (nb, ...)."""
    out = {}
    with h5py.File(run.path / "run.h5", "r") as f:
        g = f["measure"][table]
        sidx = run.sample_index(g["step"][()])
        bl = win.block_of(sidx)
        for key in keys:
            ds = g[key]
            arr = np.zeros((win.nb,) + ds.shape[1:], dtype=float)
            for b in range(win.nb):
                rows = np.nonzero(bl == b)[0]
                if len(rows):
                    arr[b] = ds[rows[0] : rows[-1] + 1].sum(axis=0)
            out[key] = arr
    return out


def _read_table(run: Run, table: str) -> dict:
    with h5py.File(run.path / "run.h5", "r") as f:
        return {k: f["measure"][table][k][()] for k in f["measure"][table]}


def _sample_sums(run: Run, win: Window, table: str, keys: list[str]) -> dict:
    """Per-sample sums over the rows of /measure/<table>/<key> for the samples of the steady
    window, in sample order: arrays (samples with rows, ...)."""
    out = {}
    with h5py.File(run.path / "run.h5", "r") as f:
        g = f["measure"][table]
        sidx = run.sample_index(g["step"][()])
        keep = sidx >= win.i0
        samples = np.unique(sidx[keep])
        pos = np.searchsorted(samples, sidx[keep])
        for key in keys:
            ds = g[key][()][keep]
            arr = np.zeros((len(samples),) + ds.shape[1:], dtype=float)
            np.add.at(arr, pos, ds)
            out[key] = arr
    return out


def _row_strain_spacing(run: Run, win: Window, sz) -> float:
    """Strain between consecutive samples of the steady window (median; local if the surface fit
    succeeded, else nominal), for tau_int in strain units; NaN when unknown."""
    t = np.asarray(run.rows["time"], float)[win.i0 :]
    g = sz.gamma_dot_max * run.t_eff(t) if sz is not None and getattr(sz, "ok", False) else run.nominal_strain(t)
    d = np.diff(g)
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if len(d) else math.nan


def _tau_error(values, spacing: float = math.nan) -> tuple[float | None, str, dict | None]:
    """Standard error of the mean of a per-sample series from its integrated autocorrelation time
    (stats.autocorr_time), the method text and tau_int {samples, strain, converged, note}.
    Fewer than 8 samples: the standard error of independent samples, and the method says so."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if len(v) < 2:
        return None, "no error: fewer than 2 samples", None
    if len(v) < 8:
        return (float(np.std(v, ddof=1) / math.sqrt(len(v))),
                f"standard error of {len(v)} samples taken as independent (fewer than 8: no autocorrelation time)", None)
    a = autocorr_time(v)
    tau = {"samples": _f(a.tau_int), "converged": bool(a.converged)}
    if math.isfinite(spacing) and spacing > 0:
        ts, te = a.in_units(spacing)
        tau["strain"] = _q(ts, te, "1", strain_per_sample=_f(spacing))
    if a.note:
        tau["note"] = a.note
    meth = (f"sqrt(sigma^2 2 tau_int / N) of the {len(v)} per-sample values (integrated autocorrelation time, Sokal window; "
            "never below the independent-sample error sigma / sqrt(N), i.e. tau_int floored at 1/2)")
    if not a.converged:
        meth += "; tau_int not converged: rough"
    naive = float(np.std(v, ddof=1) / math.sqrt(len(v)))
    return _max_err(a.se if math.isfinite(a.se) else None, naive), meth, tau


def _component_errors(tt) -> np.ndarray:
    """Per-component standard error (_tau_error) of a series of 3x3 tensors (samples, 3, 3); a
    component without an error (fewer than 2 finite samples) is NaN, written as null (never 0)."""
    tt = np.asarray(tt, float)
    out = np.full((3, 3), np.nan)
    for a in range(3):
        for b in range(3):
            e = _tau_error(tt[:, a, b])[0]
            if e is not None:
                out[a, b] = e
    return out


# --------------------------------------------------------------------------- 1. shear zone


def erf_profile(r, R_c, W):
    """omega/Omega = 1/2 + 1/2 erf((R_c - r)/W): 1 inside, 0 outside (r, R_c, W in m)."""
    return 0.5 + 0.5 * erf((R_c - np.asarray(r, float)) / W)


def fitted_shear_rate(r, R_c, W, omega_abs: float = 1.0):
    """|r d omega/dr| of the erf profile, 1/s (times |Omega|; in units of Omega for omega_abs=1)."""
    r = np.asarray(r, float)
    return omega_abs * r / (math.sqrt(math.pi) * W) * np.exp(-(((r - R_c) / W) ** 2))


def fitted_borders(R_c: float, W: float, level: float = 0.1) -> tuple[float, float, float]:
    """Inner and outer radii (m) where the fitted r|d omega/dr| is `level` x its maximum, and the
    radius of the maximum (m): r* = (R_c + sqrt(R_c^2 + 2 W^2))/2."""
    r_star = 0.5 * (R_c + math.sqrt(R_c * R_c + 2 * W * W))
    gmax = float(fitted_shear_rate(r_star, R_c, W))
    f = lambda r: float(fitted_shear_rate(r, R_c, W)) - level * gmax  # noqa: E731
    inner = brentq(f, 0.0, r_star)
    hi = r_star + W
    while f(hi) > 0:
        hi += W
    outer = brentq(f, r_star, hi)
    return inner, outer, r_star


def fit_erf(r, y, sigma, *, d: float, r_max: float) -> dict:
    """Weighted least-squares fit of erf_profile to y(r) +- sigma.

    Returns {"ok", "R_c", "W", "cov" (covariance scaled by max(1, chi2_red)), "chi2_red", "n"} or
    {"ok": False, "reason"}. Bounds: 0 <= R_c <= r_max, 0.05 d <= W <= r_max; a fit at a bound,
    or a profile that never crosses 1/2, is refused."""
    r, y, sigma = (np.asarray(a, float) for a in (r, y, sigma))
    if len(r) < 4:
        return {"ok": False, "reason": f"{len(r)} radial bins with data (fewer than 4)"}
    if y.max() < 0.5 or y.min() > 0.5:
        return {"ok": False, "reason": f"the profile does not cross omega/Omega = 1/2 (range {y.min():.3g} to {y.max():.3g}): no developed shear zone"}
    below = np.nonzero(y < 0.5)[0]
    above = np.nonzero(y >= 0.5)[0]
    rc0 = 0.5 * (r[above[-1]] + r[below[below > above[0]][0]]) if np.any(below > above[0]) else r[np.argmin(abs(y - 0.5))]
    rc0 = float(np.clip(rc0, 0.0, r_max))
    lo, hi = [0.0, 0.05 * d], [r_max, r_max]
    p, cov, chi2, last = best_curve_fit(erf_profile, r, y, sigma, [(rc0, min(w0, 0.5 * r_max)) for w0 in (d, 3 * d, 10 * d)],
                                        (lo, hi), 10000)
    if p is None:
        return {"ok": False, "reason": f"curve_fit failed ({last})"}
    dof = len(r) - 2
    chi2_red = chi2 / dof if dof > 0 else math.inf
    rc, w = float(p[0]), float(p[1])
    tol = 1e-6 * r_max
    if rc <= lo[0] + tol or rc >= hi[0] - tol:
        return {"ok": False, "reason": f"R_c at the bound of the fit range ({rc:.4g} m)", "chi2_red": chi2_red}
    if w <= lo[1] * (1 + 1e-4) or w >= hi[1] * (1 - 1e-6):
        return {"ok": False, "reason": f"W at the bound of the fit range ({w:.4g} m)", "chi2_red": chi2_red}
    cov = cov * max(1.0, chi2_red if math.isfinite(chi2_red) else 1.0)
    if not np.all(np.isfinite(cov)):
        return {"ok": False, "reason": "singular covariance", "chi2_red": chi2_red}
    return {"ok": True, "R_c": rc, "W": w, "cov": cov, "chi2_red": chi2_red, "n": len(r)}


@dataclass
class Profile:
    """Count-weighted omega/Omega on the field r bins for one set of z bins."""

    r: np.ndarray  # bin centres, m
    y: np.ndarray  # omega/Omega (nan where no data)
    sigma: np.ndarray  # error of y
    ok: np.ndarray  # bins with >= MIN_BIN_COUNT grain-samples
    count: np.ndarray  # grain-samples per bin
    y_blocks: np.ndarray  # (nb, nr) per-block omega/Omega (nan where empty)
    y_jack: np.ndarray  # (nb, nr) leave-one-block-out omega/Omega


def _profile(r, c_b, o_b, o2_b, omega: float) -> Profile:
    """Profile from per-block sums (nb, nr) of counts, omega and omega^2."""
    C, O, O2 = c_b.sum(0), o_b.sum(0), o2_b.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = np.where(C > 0, O / np.where(C > 0, C, 1) / omega, np.nan)
        var = np.where(C > 0, np.clip(O2 / np.where(C > 0, C, 1) - (O / np.where(C > 0, C, 1)) ** 2, 0, None), 0.0) / omega**2
        sig_grain = np.sqrt(var / np.where(C > 0, C, 1))
        yb = np.where(c_b > 0, o_b / np.where(c_b > 0, c_b, 1) / omega, np.nan)
        cj = C[None, :] - c_b
        yj = np.where(cj > 0, (O[None, :] - o_b) / np.where(cj > 0, cj, 1) / omega, np.nan)
    nb = c_b.shape[0]
    se_b = np.full(len(r), np.nan)
    if nb >= 2:
        k = np.sum(np.isfinite(yb), 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            sd = np.nanstd(np.where(k[None, :] >= 2, yb, 0.0), axis=0, ddof=1)
        se_b = np.where(k >= 2, sd / np.sqrt(np.maximum(k, 1)), np.nan)
    sigma = np.fmax(np.fmax(sig_grain, np.nan_to_num(se_b, nan=0.0)), SIGMA_FLOOR)
    ok = C >= MIN_BIN_COUNT
    return Profile(np.asarray(r), y, sigma, ok, C, yb, yj)


def _fd_rate(r, y, ok):
    """Finite differences of the measured profile: midpoints r_m (m) and r d(omega/Omega)/dr
    there (1, signed: negative where omega falls with r), between consecutive bins with data."""
    rr, yy = r[ok & np.isfinite(y)], y[ok & np.isfinite(y)]
    if len(rr) < 2:
        return np.zeros(0), np.zeros(0)
    rm = 0.5 * (rr[1:] + rr[:-1])
    return rm, rm * np.diff(yy) / np.diff(rr)


def _fd_borders(rm, gd, level=0.1):
    """Radii where the finite-difference shear rate -gd falls to `level` of its maximum, walking
    inward and outward from the peak; None where it does not fall that far inside the data."""
    if len(rm) < 3:
        return None, None, None
    g = -gd
    k = int(np.argmax(g))
    thr = level * g[k]
    if thr <= 0:
        return None, None, None
    i = k
    while i > 0 and g[i - 1] >= thr:
        i -= 1
    inner = None if i == 0 else float(rm[i - 1] + (thr - g[i - 1]) * (rm[i] - rm[i - 1]) / (g[i] - g[i - 1]))
    j = k
    while j < len(g) - 1 and g[j + 1] >= thr:
        j += 1
    outer = None if j == len(g) - 1 else float(rm[j] + (g[j] - thr) * (rm[j + 1] - rm[j]) / (g[j] - g[j + 1]))
    return inner, outer, float(rm[k])


def _propagate(fun, p, cov):
    """Linear error propagation of fun(p) (scalar) with covariance cov (numerical Jacobian)."""
    p = np.asarray(p, float)
    f0 = fun(p)
    jac = np.zeros(len(p))
    for i in range(len(p)):
        h = 1e-5 * max(abs(p[i]), 1e-12)
        dp = np.zeros(len(p))
        dp[i] = h
        jac[i] = (fun(p + dp) - fun(p - dp)) / (2 * h)
    return float(f0), float(math.sqrt(max(jac @ cov @ jac, 0.0)))


class Measurement:
    """One section of results.json: built from the run and what it depends on; compute() fills
    its properties and returns it; to_json() is its section (quantities {value, error, unit})."""

    key = ""  # the results.json key of its section

    def compute(self) -> "Measurement":
        raise NotImplementedError

    def to_json(self) -> dict:
        if self._json is None:
            raise RuntimeError(f"{type(self).__name__}.to_json() before compute()")
        return self._json


class ShearZone(Measurement):
    """Section 1: omega(r, z)/Omega, the erf fits at the surface and every d below, the 10% borders,
    the packing fraction and the local shear rate.

    Properties after compute() (SI units), used by the other measurements:
    ok (the surface erf fit succeeded), R_c, W (m), cov_used (covariance of (R_c, W) with the
    chosen, larger errors), gamma_dot_max = |Omega| R_c / (sqrt(pi) W) and its error (1/s),
    surface (the surface Profile), phi_bulk and its error, z_s (surface height, m), reason (why
    the fit failed)."""

    key = "shear_zone"

    def __init__(self, run: Run, win: Window):
        self.run, self.win = run, win
        self.ok: bool = False
        self.R_c: float | None = None
        self.W: float | None = None
        self.cov_used: np.ndarray | None = None
        self.gamma_dot_max: float | None = None
        self.gamma_dot_max_err: float | None = None
        self.surface: Profile | None = None
        self.phi_bulk: float | None = None
        self.phi_bulk_err: float | None = None
        self.z_s: float = math.nan
        self.reason: str | None = None
        self._json: dict | None = None

    def compute(self) -> "ShearZone":
        run, win = self.run, self.win
        a = run.attrs
        dr, dz = float(a.get("field_dr", 0.5 * run.d)), float(a.get("field_dz", run.d))
        sums = _block_sums(run, win, "fields", ["count", "omega_sum", "omega2_sum", "volume_sum"])
        c_b, o_b, o2_b, v_b = sums["count"], sums["omega_sum"], sums["omega2_sum"], sums["volume_sum"]
        nb, nr, nz = c_b.shape
        r = (np.arange(nr) + 0.5) * dr
        z = (np.arange(nz) + 0.5) * dz
        zs_all = np.asarray(run.rows["surface_height"], float)
        z_s = float(np.mean(zs_all[win.i0 :]))
        n_st = win.n - win.i0
        om = run.omega
        res: dict = {"convention": "omega/Omega = 1/2 + 1/2 erf((R_c - r)/W): omega falls with r; R_c the centre, W > 0 the width"}

        # surface bins: z-bin centres less than 1 d below z_s, and every bin above
        surf_j = np.nonzero(z > z_s - run.d)[0]
        surf = _profile(r, c_b[:, :, surf_j].sum(-1), o_b[:, :, surf_j].sum(-1), o2_b[:, :, surf_j].sum(-1), om)
        fit = fit_erf(surf.r[surf.ok], surf.y[surf.ok], surf.sigma[surf.ok], d=run.d, r_max=run.R_cont)
        res["surface_height_m"] = _q(z_s, _se([np.mean(zs_all[b]) for b in win.blocks]), "m")
        res["surface_bins_z_m"] = _list(z[surf_j[c_b[:, :, surf_j].sum((0, 1)) > 0]])
        res["surface_profile"] = {
            "r_m": _list(surf.r[surf.ok]), "omega_over_Omega": _list(surf.y[surf.ok]), "error": _list(surf.sigma[surf.ok]),
            "grain_samples": _list(surf.count[surf.ok]),
            "error_method": "per bin: larger of the standard error of the block means and the grain scatter / sqrt(grain-samples)",
        }
        sz = self
        sz.surface, sz.z_s = surf, z_s
        jk_method = f"larger of the fit covariance (scaled by max(1, chi2_red)) and the leave-one-block-out jackknife over {nb} blocks"
        if fit["ok"]:
            jk = []
            for b in range(nb):
                yj = surf.y_jack[b]
                okj = surf.ok & np.isfinite(yj)
                fj = fit_erf(r[okj], yj[okj], surf.sigma[okj], d=run.d, r_max=run.R_cont) if nb >= 2 else {"ok": False}
                jk.append((fj["R_c"], fj["W"]) if fj["ok"] else (np.nan, np.nan))
            jk = np.asarray(jk) if jk else np.zeros((0, 2))
            e_fit = np.sqrt(np.diag(fit["cov"]))
            e_jk = [_jackknife(jk[:, 0]) if len(jk) else None, _jackknife(jk[:, 1]) if len(jk) else None]
            n_jk = int(np.sum(np.isfinite(jk[:, 0]))) if len(jk) else 0
            e_use = np.array([_max_err(e_fit[i], e_jk[i]) for i in range(2)])
            corr = fit["cov"] / np.outer(e_fit, e_fit)
            cov_used = corr * np.outer(e_use, e_use)
            rc, w = fit["R_c"], fit["W"]
            res["R_c_m"] = _q(rc, e_use[0], "m", error_fit=_f(e_fit[0]), error_blocks=_f(e_jk[0]), method=jk_method)
            res["W_m"] = _q(w, e_use[1], "m", error_fit=_f(e_fit[1]), error_blocks=_f(e_jk[1]), method=jk_method)
            res["fit"] = {"chi2_red": _f(fit["chi2_red"]), "bins": fit["n"], "jackknife_fits": n_jk, "covariance_m2": _list(cov_used)}
            gmax, gmax_e = _propagate(lambda p: abs(om) * p[0] / (math.sqrt(math.pi) * p[1]), [rc, w], cov_used)
            res["gamma_dot_max_surface_per_s"] = _q(gmax, gmax_e, "1/s", definition="|Omega| R_c / (sqrt(pi) W): the fitted surface shear rate r|d omega/dr| at r = R_c")
            bi, be = _propagate(lambda p: fitted_borders(p[0], p[1])[0], [rc, w], cov_used)
            bo, boe = _propagate(lambda p: fitted_borders(p[0], p[1])[1], [rc, w], cov_used)
            rs, _ = _propagate(lambda p: fitted_borders(p[0], p[1])[2], [rc, w], cov_used)
            res["borders_fit"] = {
                "inner_m": _q(bi, be, "m"), "outer_m": _q(bo, boe, "m"),
                "r_of_max_m": _q(rs, None, "m"),
                "max_shear_rate_per_s": _q(float(fitted_shear_rate(rs, rc, w, abs(om))), None, "1/s"),
                "definition": "radii where the fitted r|d omega/dr| is 10% of its maximum; errors propagated from the (R_c, W) covariance",
            }
            sz.ok, sz.R_c, sz.W, sz.cov_used, sz.gamma_dot_max, sz.gamma_dot_max_err = True, rc, w, cov_used, gmax, gmax_e
        else:
            res["R_c_m"] = _not_fitted("m", fit["reason"])
            res["W_m"] = _not_fitted("m", fit["reason"])
            res["gamma_dot_max_surface_per_s"] = _not_fitted("1/s", "no surface erf fit")
            sz.reason = fit["reason"]
            if "chi2_red" in fit:
                res["fit"] = {"chi2_red": _f(fit["chi2_red"])}

        # finite-difference borders from the measured surface profile
        rm, gd = _fd_rate(surf.r, surf.y, surf.ok)
        inner, outer, rpk = _fd_borders(rm, gd)
        jin, jout = [], []
        for b in range(nb):
            okj = surf.ok & np.isfinite(surf.y_jack[b])
            rmj, gdj = _fd_rate(r, surf.y_jack[b], okj)
            ij, oj, _ = _fd_borders(rmj, gdj)
            jin.append(np.nan if ij is None else ij)
            jout.append(np.nan if oj is None else oj)
        res_err = dr / 2
        fd_method = f"linear interpolation between bin midpoints; error: larger of the jackknife over {nb} blocks and dr/2"
        res["borders_fd"] = {
            "inner_m": _q(inner, _max_err(_jackknife(jin), res_err) if inner is not None else None, "m", method=fd_method)
            if inner is not None else _not_fitted("m", "the finite-difference shear rate does not fall to 10% inside the measured radii"),
            "outer_m": _q(outer, _max_err(_jackknife(jout), res_err) if outer is not None else None, "m", method=fd_method)
            if outer is not None else _not_fitted("m", "the finite-difference shear rate does not fall to 10% inside the measured radii"),
            "r_of_max_m": _q(rpk, dr / 2, "m"),
            "max_shear_rate_per_s": _q(float(np.max(-gd)) * abs(om) if len(gd) else None, None, "1/s"),
            "definition": "radii where |r d omega/dr| from finite differences of the measured surface profile is 10% of its maximum",
        }
        res["shear_rate_fd"] = {"r_m": _list(rm), "gamma_dot_per_s": _list(-gd * abs(om))}

        # every d below the surface: each field z bin under the surface bins
        depths = []
        for j in range(int(surf_j.min()) - 1 if len(surf_j) else nz - 1, -1, -1):
            pj = _profile(r, c_b[:, :, j], o_b[:, :, j], o2_b[:, :, j], om)
            if not np.any(pj.ok):
                continue
            fj = fit_erf(pj.r[pj.ok], pj.y[pj.ok], pj.sigma[pj.ok], d=run.d, r_max=run.R_cont)
            entry = {"z_m": _f(z[j]), "depth_m": _f(z_s - z[j]), "grain_samples": int(pj.count.sum()),
                     "r_m": _list(pj.r[pj.ok]), "omega_over_Omega": _list(pj.y[pj.ok]), "error": _list(pj.sigma[pj.ok])}
            if fj["ok"]:
                e = np.sqrt(np.diag(fj["cov"]))
                entry["R_c_m"] = _q(fj["R_c"], e[0], "m", method="fit covariance (scaled by max(1, chi2_red))")
                entry["W_m"] = _q(fj["W"], e[1], "m", method="fit covariance (scaled by max(1, chi2_red))")
                entry["chi2_red"] = _f(fj["chi2_red"])
            else:
                entry["R_c_m"] = _not_fitted("m", fj["reason"])
                entry["W_m"] = _not_fitted("m", fj["reason"])
            depths.append(entry)
        res["depths"] = depths

        # packing fraction field and its bulk value
        ring, sel, vol = bulk_region(nr, nz, dr, dz, run.d, run.R_cont, z_s)  # frames.BULK_DEFINITION
        with np.errstate(invalid="ignore", divide="ignore"):
            phi = v_b.sum(0) / (ring[:, None] * max(n_st, 1))
        if np.any(sel):
            phi_b = [float(np.sum(v_b[b][sel]) / (vol * len(win.blocks[b]))) for b in range(nb)]
            phi_bulk = float(np.sum(v_b.sum(0)[sel]) / (vol * n_st))
            phi_err = _se(phi_b)
            sz.phi_bulk, sz.phi_bulk_err = phi_bulk, phi_err
            res["packing_fraction_bulk"] = _q(phi_bulk, phi_err, "1", region=f"r from 2 d to R_container - d, z from dz to 0.5 d below the surface ({int(sel.sum())} bins)")
        else:
            res["packing_fraction_bulk"] = _not_fitted("1", "no field bins in the bulk (layer too shallow)")
        top = int(np.max(np.nonzero(c_b.sum((0, 1)) > 0)[0])) + 1 if np.any(c_b > 0) else 0
        with np.errstate(invalid="ignore", divide="ignore"):
            om_field = np.where(c_b.sum(0) > 0, o_b.sum(0) / np.where(c_b.sum(0) > 0, c_b.sum(0), 1) / om, np.nan)
        res["field"] = {
            "r_m": _list(r), "z_m": _list(z[:top]), "omega_over_Omega": _list(om_field[:, :top], 5),
            "packing_fraction": _list(phi[:, :top], 5), "grain_samples": _list(c_b.sum(0)[:, :top], 6),
            "layout": "[r bin][z bin]; r bins [k dr, (k+1) dr), z bins [j dz, (j+1) dz), grain centres",
        }
        res["local_strain"] = {
            "definition": "gamma_local(t) = gamma_dot_max_surface x t_eff, t_eff the disc rotation angle / Omega",
            "available": sz.ok,
        }
        res["samples"] = {"rows": n_st, "grain_samples": int(c_b.sum()), "blocks": nb}
        self._json = res
        return self


def shear_zone(run: Run, win: Window) -> tuple[dict, ShearZone]:
    """Section 1 as (its results.json dict, the computed ShearZone) (the old spelling)."""
    sz = ShearZone(run, win).compute()
    return sz.to_json(), sz


# --------------------------------------------------------------------------- theta fits


def _gauss(x, a, mu, s, b):
    return a * np.exp(-0.5 * ((x - mu) / s) ** 2) + b


def _gauss_jac(x, a, mu, s, b):
    e = np.exp(-0.5 * ((x - mu) / s) ** 2)
    return np.column_stack([e, a * e * (x - mu) / s**2, a * e * (x - mu) ** 2 / s**3, np.ones_like(x)])


MIN_WIDTH_DEG = 2.5  # half a histogram bin: narrower peaks are not resolved


def fit_theta(theta_deg, grains=None) -> dict:
    """Gaussian plus a constant background fitted to the 36-bin histogram of theta on (-90, 90],
    recentred on the axial mean so that the peak does not straddle +-90 deg.

    Returns {"ok", "theta", "theta_err", "width", "width_err", "chi2_red", "n"} (deg) or
    {"ok": False, "reason"}; errors from the covariance scaled by max(1, chi2_red). `grains`
    (ids of the rows) lets it refuse sets of fewer than 10 distinct grains."""
    th = np.asarray(theta_deg, float)
    n = len(th)
    if n < MIN_TRACERS_FIT:
        return {"ok": False, "reason": f"{n} tracer samples (fewer than {MIN_TRACERS_FIT})", "n": n}
    if grains is not None:
        ng = len(np.unique(grains))
        if ng < 10:
            return {"ok": False, "reason": f"{ng} distinct tracer grains (fewer than 10)", "n": n}
    c2, s2 = np.sum(np.cos(np.radians(2 * th))), np.sum(np.sin(np.radians(2 * th)))
    mu0 = 0.5 * math.degrees(math.atan2(s2, c2))
    rbar = min(math.hypot(c2, s2) / n, 0.999)
    x = wrap_deg(th - mu0)
    h, _ = np.histogram(x, THETA_EDGES)
    c = 0.5 * (THETA_EDGES[1:] + THETA_EDGES[:-1])
    s = np.sqrt(np.maximum(h, 1.0))
    w0 = float(np.clip(0.5 * math.degrees(math.sqrt(-2 * math.log(max(rbar, 1e-6)))), 5.0, 90.0))
    p0 = (max(h.max() - h.min(), 1.0), 0.0, w0, float(h.min()))
    try:
        p, cov = curve_fit(_gauss, c, h, p0=p0, sigma=s, absolute_sigma=True, jac=_gauss_jac,
                           bounds=([0.0, -90.0, MIN_WIDTH_DEG, 0.0], [2.0 * n, 90.0, 180.0, 2.0 * n]), maxfev=2000)
    except (RuntimeError, ValueError) as exc:
        return {"ok": False, "reason": f"Gaussian fit failed ({exc})", "n": n}
    chi2 = float(np.sum(((h - _gauss(c, *p)) / s) ** 2))
    dof = len(c) - 4
    chi2_red = chi2 / dof
    cov = cov * max(1.0, chi2_red)
    e = np.sqrt(np.abs(np.diag(cov)))
    if p[2] >= 179.0 or not np.all(np.isfinite(e)):
        return {"ok": False, "reason": "no peak: the theta distribution is flat within the window", "n": n}
    if p[2] <= MIN_WIDTH_DEG * 1.001:
        return {"ok": False, "reason": "the peak is narrower than the 5-deg bins (too few independent tracers)", "n": n}
    return {"ok": True, "theta": float(wrap_deg(p[1] + mu0)), "theta_err": float(e[1]), "width": float(p[2]),
            "width_err": float(e[2]), "chi2_red": chi2_red, "n": n}


@dataclass
class Tracers:
    """Tracer rows with their sample index and block id."""

    r: np.ndarray
    theta: np.ndarray
    inplane: np.ndarray
    l: np.ndarray
    grain: np.ndarray
    sample: np.ndarray
    block: np.ndarray


def _tracers(run: Run, win: Window) -> Tracers:
    t = _read_table(run, "tracers")
    sidx = run.sample_index(t["step"])
    return Tracers(np.asarray(t["r"], float), np.asarray(t["theta_deg"], float), np.asarray(t["inplane_length"], float),
                   np.asarray(t["l_local"], float).reshape(-1, 3), np.asarray(t["grain"]), sidx, win.block_of(sidx))


def _per_sample_theta_S(tr: Tracers, sel: np.ndarray, centre: float | None) -> tuple[list, list]:
    """Per sample of the selected tracer rows: the axial-mean theta (unwrapped about `centre`,
    deg) and S of their l_local, for the autocorrelation-time errors."""
    th, ss = [], []
    # each sample's selected rows in their original order (what sel & (sample == s) picks), found by
    # one stable sort instead of a full-length mask per sample (that was quadratic in the run's length)
    idx = np.flatnonzero(sel)
    idx = idx[np.argsort(tr.sample[idx], kind="stable")]
    for m in np.split(idx, np.flatnonzero(np.diff(tr.sample[idx])) + 1):
        if len(m) < 2:
            continue
        th2 = np.radians(2.0 * tr.theta[m])
        mu = 0.5 * math.degrees(math.atan2(np.sum(np.sin(th2)), np.sum(np.cos(th2))))
        th.append(mu if centre is None else centre + float(wrap_deg(mu - centre)))
        ss.append(order_from_axes(tr.l[m])["S"])
    return th, ss


def _tracer_stats(tr: Tracers, sel: np.ndarray, nb: int, spacing: float = math.nan) -> dict:
    """theta_av, width, S and mean in-plane length of the selected tracer rows. theta_av: the
    larger of the Gaussian-fit error and the standard error of the per-sample axial-mean theta
    from its integrated autocorrelation time; S: that of the per-sample S (issue 15, tau_int in
    samples and strain beside each); width and in-plane length: the larger of the fit error and
    the leave-one-block-out jackknife (the fixed blocks)."""
    out: dict = {}
    n = int(sel.sum())
    out["samples"] = n
    if n == 0:
        out["theta_av_deg"] = _not_fitted("deg", "no tracers")
        return out
    full = fit_theta(tr.theta[sel], tr.grain[sel])
    jk_w, jk_l = [], []
    for b in range(nb):
        sb = sel & (tr.block != b)
        if nb < 2 or sb.sum() == 0:
            continue
        fb = fit_theta(tr.theta[sb], tr.grain[sb])
        jk_w.append(fb["width"] if fb["ok"] else np.nan)
        jk_l.append(float(np.mean(tr.inplane[sb])))
    per_th, per_s = _per_sample_theta_S(tr, sel, full["theta"] if full["ok"] else None)
    if full["ok"]:
        et, meth_t, tau_t = _tau_error(per_th, spacing)
        ew = _jackknife(jk_w)
        out["theta_av_deg"] = _q(full["theta"], _max_err(full["theta_err"], et), "deg", error_fit=_f(full["theta_err"]), error_tau=_f(et),
                                 tau_int=tau_t, method="larger of the Gaussian-fit covariance and the per-sample axial mean's " + meth_t,
                                 chi2_red=_f(full["chi2_red"]))
        out["width_deg"] = _q(full["width"], _max_err(full["width_err"], ew), "deg", error_fit=_f(full["width_err"]), error_blocks=_f(ew),
                              method=f"larger of the Gaussian-fit covariance and the leave-one-block-out jackknife over {nb} blocks (Gaussian sigma)")
    else:
        out["theta_av_deg"] = _not_fitted("deg", full["reason"])
        out["width_deg"] = _not_fitted("deg", full["reason"])
    o = order_from_axes(tr.l[sel])
    es, meth_s, tau_s = _tau_error(per_s, spacing)
    out["S"] = _q(o["S"], es, "1", tau_int=tau_s, method="largest eigenvalue of T of the tracers' l_local; per-sample S: " + meth_s)
    out["inplane_length"] = _q(float(np.mean(tr.inplane[sel])), _jackknife(jk_l), "1 (projected length / L)", method="mean; jackknife over blocks")
    return out


# --------------------------------------------------------------------------- 2. bands


def _band_mean(rm, gd, a, b) -> float:
    """Average over [a, b] of the linear interpolant of gd(rm); nan if less than half of the band
    lies inside the data."""
    if len(rm) < 2:
        return math.nan
    lo, hi = max(a, rm[0]), min(b, rm[-1])
    if hi - lo < 0.5 * (b - a):
        return math.nan
    x = np.linspace(lo, hi, 65)
    return float(np.mean(np.interp(x, rm, gd)))


def _band_propagated(surf: Profile, a: float, b: float, v: float) -> float | None:
    """Error of the band mean of r d(omega/Omega)/dr propagated from the per-bin errors of the
    surface profile (the band mean is linear in the bin values)."""
    if not np.isfinite(v):
        return None
    ok = surf.ok & np.isfinite(surf.y)
    var = 0.0
    for i in np.nonzero(ok & (surf.r > a - 3 * (surf.r[1] - surf.r[0])) & (surf.r < b + 3 * (surf.r[1] - surf.r[0])))[0]:
        y = surf.y.copy()
        y[i] += surf.sigma[i]
        rm, gd = _fd_rate(surf.r, y, ok)
        var += (_band_mean(rm, gd, a, b) - v) ** 2
    return math.sqrt(var)


class Bands(Measurement):
    """Section 2: surface bands of width `width` (m) centred on the fitted R_c.

    Needs the computed ShearZone (its centre R_c, surface profile and bulk packing fraction) and,
    for the tracer statistics per band, the Tracers (or None).
    """

    key = "bands"

    def __init__(self, run: Run, win: Window, sz: ShearZone, count: int, width: float, tr: Tracers | None):
        self.run, self.win, self.sz, self.count, self.width, self.tr = run, win, sz, count, width, tr
        self._json: dict | None = None

    @property
    def bands(self) -> list[dict]:
        """The bands (r, gamma_dot, I, tracer statistics), innermost first ([] before compute())."""
        return (self._json or {}).get("bands", [])

    def compute(self) -> "Bands":
        run, win, sz, count, width, tr = self.run, self.win, self.sz, self.count, self.width, self.tr
        om = abs(run.omega)
        if sz.ok:
            centre, centre_note = sz.R_c, "R_c of the surface erf fit"
        else:
            centre, centre_note = run.R_p, f"R_p (disc radius): the surface erf fit failed ({sz.reason})"
        sd = float(run.attrs.get("surface_depth", 2 * run.d))
        if sz.phi_bulk is not None:
            phi, phi_e, phi_src = sz.phi_bulk, sz.phi_bulk_err or 0.0, "bulk packing fraction of the run"
        else:
            phi, phi_e, phi_src = float(_scene_get(run.scene, "fill.packing_fraction", 0.6)), 0.0, "fill.packing_fraction (no bulk value measured)"
        P = phi * run.rho * run.g * 0.5 * sd
        surf = sz.surface
        rm, gd = _fd_rate(surf.r, surf.y, surf.ok)
        blocks_fd = []
        for b in range(win.nb):
            okb = np.isfinite(surf.y_blocks[b]) & (surf.count > 0)
            blocks_fd.append(_fd_rate(surf.r, surf.y_blocks[b], okb))
        out = {
            "centre_m": _q(centre, None, "m", source=centre_note),
            "width_m": _q(width, None, "m"),
            "count": count,
            "pressure_Pa": _q(P, P * phi_e / phi if phi else None, "Pa", definition=f"P = phi rho g (surface_depth/2), phi from {phi_src}, surface_depth = {sd:.4g} m"),
            "gamma_dot_method": "|band average of r d omega/dr|, from finite differences of the measured surface profile (linear interpolant between bin midpoints); error: the larger of the standard error of the block values and the propagation of the per-bin errors",
            "bands": [],
        }
        spacing = _row_strain_spacing(run, win, sz)
        for k in range(count):
            rc = centre + (k - 0.5 * (count - 1)) * width
            a, b = rc - 0.5 * width, rc + 0.5 * width
            v = _band_mean(rm, gd, a, b)
            vb = [_band_mean(x, y, a, b) for x, y in blocks_fd]
            e = _max_err(_se(vb), _band_propagated(surf, a, b, v))
            band = {"r_m": _q(rc, None, "m"), "r_range_m": [_f(a), _f(b)]}
            if np.isfinite(v):
                g_val = abs(v) * om
                g_err = None if e is None else e * om
                band["gamma_dot_per_s"] = _q(g_val, g_err, "1/s")
                scale = run.d * math.sqrt(run.rho / P)  # s: I = gamma_dot x scale
                i_val = g_val * scale
                i_err = None
                if g_err is not None:
                    i_err = math.sqrt((g_err * scale) ** 2 + (i_val * 0.5 * phi_e / phi) ** 2)
                band["I"] = _q(i_val, i_err, "1", definition="gamma_dot d sqrt(rho / P)")
            else:
                band["gamma_dot_per_s"] = _not_fitted("1/s", "band outside the measured surface profile")
                band["I"] = _not_fitted("1", "no shear rate")
            inb = (surf.r >= a) & (surf.r < b)
            band["samples"] = int(surf.count[inb].sum())
            if tr is not None:
                sel = (tr.block >= 0) & (tr.r >= a) & (tr.r < b)
                band["tracers"] = _tracer_stats(tr, sel, win.nb, spacing)
            out["bands"].append(band)
        out["samples"] = {"rows": win.n - win.i0, "blocks": win.nb, "grain_samples": int(sum(bd["samples"] for bd in out["bands"]))}
        self._json = out
        return self


def bands_section(run: Run, win: Window, sz: ShearZone, count: int, width: float, tr: Tracers | None) -> dict:
    """Bands(...).compute().to_json() (the old spelling)."""
    return Bands(run, win, sz, count, width, tr).compute().to_json()


# --------------------------------------------------------------------------- 3. order tensor


class Order(Measurement):
    """Section 3: T, S, D, theta_av of the surface and bulk layers over the shear zone R_c +- W.

    to_json(): {"zone", "surface", "bulk", "samples"}; analyze() files surface and bulk
    under their own results.json keys with the zone, and samples as order_samples.
    """

    key = "order"

    def __init__(self, run: Run, win: Window, sz: ShearZone | None):
        self.run, self.win, self.sz = run, win, sz
        self._json: dict | None = None

    @property
    def surface(self) -> dict | None:
        """T, S, D, theta_av of the surface layer over the zone (None before compute())."""
        return (self._json or {}).get("surface")

    @property
    def bulk(self) -> dict | None:
        """The same for the bulk layer below it."""
        return (self._json or {}).get("bulk")

    def compute(self) -> "Order":
        run, win, sz = self.run, self.win, self.sz
        dr = float(run.attrs.get("order_dr", run.d))
        if sz is not None and sz.ok:
            lo, hi, zone = sz.R_c - sz.W, sz.R_c + sz.W, "R_c - W to R_c + W of the surface erf fit"
        else:
            why = "shear_zone not measured" if sz is None else f"erf fit failed: {sz.reason}"
            lo, hi, zone = run.R_p - 2 * run.d, run.R_p + 2 * run.d, f"R_p - 2 d to R_p + 2 d ({why})"
        sums = _block_sums(run, win, "order", ["count", "ll_sum"])
        cnt, ll = sums["count"], sums["ll_sum"]
        rows = _sample_sums(run, win, "order", ["count", "ll_sum"])  # per sample of the window, for tau_int
        spacing = _row_strain_spacing(run, win, sz)
        nr = cnt.shape[1]
        rcent = (np.arange(nr) + 0.5) * dr
        ks = np.nonzero((rcent >= lo) & (rcent <= hi))[0]
        if len(ks) == 0:
            ks = np.array([int(np.clip(np.argmin(abs(rcent - 0.5 * (lo + hi))), 0, nr - 1))])
        out = {"zone": {"r_min_m": _f(lo), "r_max_m": _f(hi), "definition": zone, "bins_r_m": _list(rcent[ks])}}
        depth_sd = float(run.attrs.get("surface_depth", 2 * run.d))
        depth_bd = float(run.attrs.get("bulk_depth", 4 * run.d))
        layers = {"surface": (0, f"depth below z_s < {depth_sd:.4g} m"), "bulk": (1, f"depth {depth_sd:.4g} to {depth_sd + depth_bd:.4g} m")}
        for name, (layer, desc) in layers.items():
            c_b = cnt[:, ks, layer].sum(1)
            l_b = ll[:, ks, layer, :].sum(1)
            n = float(c_b.sum())
            if n <= 0:
                out[name] = {"layer": desc, "samples": 0, "S": _not_fitted("1", "no grains in the layer and zone")}
                continue
            t = order_tensor(_moment_from_sum(l_b.sum(0), n))
            o = order_parameters(t)
            c_s = rows["count"][:, ks, layer].sum(1)
            l_s = rows["ll_sum"][:, ks, layer, :].sum(1)
            per = []  # (T, S, D, theta) of each sample with grains
            for i in range(len(c_s)):
                if c_s[i] > 0:
                    ti = order_tensor(_moment_from_sum(l_s[i], c_s[i]))
                    oi = order_parameters(ti)
                    per.append((ti, oi["S"], oi["D"], o["theta"] + float(wrap_deg(oi["theta"] - o["theta"]))))
            t_err = None
            if len(per) >= 2:
                tt = np.array([x[0] for x in per])
                t_err = _component_errors(tt)
            S_e, S_m, S_tau = _tau_error([x[1] for x in per], spacing)
            D_e, D_m, D_tau = _tau_error([x[2] for x in per], spacing)
            th_e, th_m, th_tau = _tau_error([x[3] for x in per], spacing)
            out[name] = {
                "layer": desc,
                "T": {"value": _list(t), "error": None if t_err is None else _list(t_err), "unit": "1", "components": "rows/cols: flow, in (toward the axis), z",
                      "method": "per component: standard error from the integrated autocorrelation time of the per-sample T"},
                "S": _q(o["S"], S_e, "1", method=S_m, tau_int=S_tau),
                "D": _q(o["D"], D_e, "1", method=D_m, tau_int=D_tau),
                "theta_av_deg": _q(o["theta"], th_e, "deg", method=th_m, tau_int=th_tau, definition="angle of the principal eigenvector's (flow, in) projection to e_flow, folded to (-90, 90]"),
                "director": _list(o["director"]),
                "samples": int(n),
            }
        out["samples"] = {"rows": win.n - win.i0, "blocks": win.nb}
        self._json = out
        return self


def order_section(run: Run, win: Window, sz: ShearZone | None) -> dict:
    """Order(...).compute().to_json() (the old spelling)."""
    return Order(run, win, sz).compute().to_json()


# --------------------------------------------------------------------------- 4. torque


def _exp_model_ref(g, a, gt):
    return a * np.exp(-g / gt)


def _exp_model(g, a, gt):
    return 1.0 + a * np.exp(-g / gt)


@dataclass
class TorqueCurve:
    """One torque curve of the driven rows (N m) on the strain axis, with its plateau.

    M: the curve the plateau and the fit use (the raw disc torque, or M - dL_z/dt); M_inf its
    plateau mean and M_inf_err the standard error from the integrated autocorrelation time
    (stats.autocorr_time) over the plateau; plateau: the transient.Plateau of M/M_inf's first
    guess (find_plateau), plateau_from the strain where the plateau (or, with none found, the
    last steady_fraction of the rows) starts; tau: AutocorrTime of M over it (samples);
    spacing: strain per row there."""

    t: np.ndarray
    gamma: np.ndarray
    M: np.ndarray
    Mt: np.ndarray
    M_inf: float
    M_inf_err: float | None
    sigma: float  # scatter of M~ over the plateau
    win: Window
    kind: str = "raw"  # "raw" (drive_torque) or "corrected" (drive_torque - dL_z/dt)
    plateau: object = None
    plateau_from: float = math.nan
    tau: object = None
    spacing: float = math.nan
    method: str = ""
    block: object = None  # stats.BlockError over the plateau (blocks of >= 10 tau_int), the cross-check


def _block_json(cur: TorqueCurve) -> dict:
    """error_blocks (the cross-check of the tau_int error: blocks of >= 10 tau_int) for a quantity."""
    b = cur.block
    if b is None:
        return {}
    if b.se is None:
        return {"error_blocks": None, "error_blocks_note": b.note}
    return {"error_blocks": _f(b.se), "error_blocks_note": f"{b.blocks} blocks of {b.block_length} rows (>= 10 tau_int)"}


def _plateau_of(t, gamma, M, frac: float, kind: str, win: Window) -> TorqueCurve | None:
    """M_inf over the drift-tested plateau (transient.find_plateau, windows of the last `frac`
    of the strain), its error from the integrated autocorrelation time."""
    ok = np.isfinite(M) & np.isfinite(gamma)
    if ok.sum() < 2:
        return None  # no curve: no strain (run.H missing for the nominal strain) or no finite torque
    g_ok, M_ok = gamma[ok], M[ok]
    span = float(g_ok[-1] - g_ok[0]) if len(g_ok) >= 2 else 0.0
    plat = find_plateau(g_ok, M_ok, frac * span) if span > 0 else None
    if plat is not None and plat.found:
        p_from = float(plat.start)
    else:
        p_from = float(gamma[win.i0]) if np.isfinite(gamma[win.i0]) else float(g_ok[len(g_ok) // 2])
    sel = ok & (gamma >= p_from - 1e-12 * max(1.0, abs(p_from)))
    Mp = M[sel]
    m_inf = float(np.mean(Mp))
    tau, m_err, spacing = None, None, math.nan
    err_txt = "standard error sqrt(sigma^2 2 tau_int / N) from the integrated autocorrelation time (tau_int floored at 1/2)"
    if len(Mp) >= 8:
        tau = autocorr_time(Mp)
        m_err = _max_err(tau.se if math.isfinite(tau.se) else None, float(np.std(Mp, ddof=1) / math.sqrt(len(Mp))))
        spacing = float(np.median(np.diff(gamma[sel])))
    elif len(Mp) >= 2:
        m_err = float(np.std(Mp, ddof=1) / math.sqrt(len(Mp)))
        err_txt = f"standard error of {len(Mp)} rows taken as independent (fewer than 8: no autocorrelation time)"
    method = (f"mean of {'drive_torque - dL_z/dt' if kind == 'corrected' else 'drive_torque'} over the plateau "
              f"({'passes the drift test' if plat is not None and plat.found else 'NO plateau found by the drift test: the last rows'}, "
              f"{len(Mp)} rows); {err_txt}")
    with np.errstate(invalid="ignore", divide="ignore"):
        Mt = M / m_inf
    sig = float(np.std(Mt[sel], ddof=1)) if len(Mp) >= 2 else math.nan
    block = block_error_tau(Mp, tau.tau_int) if tau is not None else None
    return TorqueCurve(t, gamma, M, Mt, m_inf, m_err, sig, win, kind, plat, p_from, tau, spacing, method, block)


PLATEAU_GAMMA_TRANS = 5.0  # the plateau starts no earlier than fit_from + this many gamma_trans (Torque._refine_plateaus)


def _renormalised(cur: TorqueCurve, start: float, why: str) -> TorqueCurve:
    """The curve with its plateau (M_inf, its error, tau_int, M~) taken from strain `start` on."""
    sel = np.isfinite(cur.M) & np.isfinite(cur.gamma) & (cur.gamma >= start)
    Mp = cur.M[sel]
    m_inf = float(np.mean(Mp))
    tau, m_err, spacing = cur.tau, cur.M_inf_err, cur.spacing
    if len(Mp) >= 8:
        tau = autocorr_time(Mp)
        m_err = _max_err(tau.se if math.isfinite(tau.se) else None, float(np.std(Mp, ddof=1) / math.sqrt(len(Mp))))
        spacing = float(np.median(np.diff(cur.gamma[sel])))
    with np.errstate(invalid="ignore", divide="ignore"):
        Mt = cur.M / m_inf
    sig = float(np.std(Mt[sel], ddof=1)) if len(Mp) >= 2 else math.nan
    method = cur.method + f"; {why}, {len(Mp)} rows"
    block = block_error_tau(Mp, tau.tau_int) if tau is not None and len(Mp) >= 8 else None
    return TorqueCurve(cur.t, cur.gamma, cur.M, Mt, m_inf, m_err, sig, cur.win, cur.kind, cur.plateau, float(start), tau, spacing, method, block)


def _torque_curves(run: Run, gd_max: float | None) -> dict[str, TorqueCurve] | None:
    """{"raw": ..., "corrected": ... (only with /series/angular_momentum_z)} over the driven rows."""
    s = run.series
    if "drive_torque" not in s or "phase" not in s:
        return None
    t_all, M_all = np.asarray(s["time"], float), np.asarray(s["drive_torque"], float)
    sel = (s["phase"] >= 1) & (t_all > run.t_drive)
    t, M = t_all[sel], M_all[sel]
    if len(t) < 2:
        return None
    win = steady_window(len(t), float(run.meas.get("steady_fraction") or 0.5))
    frac = float(run.meas.get("steady_fraction") or 0.5)
    gamma = gd_max * run.t_eff(t) if gd_max is not None else run.nominal_strain(t)
    raw = _plateau_of(t, gamma, M, frac, "raw", win)
    if raw is None:
        return None
    out = {"raw": raw}
    if "angular_momentum_z" in s and len(t_all) >= 3 and np.all(np.diff(t_all) > 0):
        ic = inertial_correction(t_all, M_all, np.asarray(s["angular_momentum_z"], float))
        out["corrected"] = _plateau_of(t, gamma, ic.corrected[sel], frac, "corrected", win)
        if out["corrected"] is None:  # no finite corrected rows: the raw curve alone
            del out["corrected"]
        else:
            out["corrected"].method += f"; dL_z/dt: {ic.method}"
    return out


def _torque_curve(run: Run, gd_max: float | None) -> TorqueCurve | None:
    """The raw drive_torque curve (the old spelling; _torque_curves has both)."""
    c = _torque_curves(run, gd_max)
    return None if c is None else c["raw"]


def _smooth(y, k):
    """Running mean over k rows (normalised at the ends)."""
    if k <= 1:
        return np.asarray(y, float)
    ker = np.ones(k)
    return np.convolve(y, ker, mode="same") / np.convolve(np.ones(len(y)), ker, mode="same")


def _tau_json(cur: TorqueCurve) -> dict | None:
    if cur.tau is None:
        return None
    ts, te = cur.tau.in_units(cur.spacing) if math.isfinite(cur.spacing) and cur.spacing > 0 else (None, None)
    out = {"samples": _f(cur.tau.tau_int), "strain": _q(ts, te, "1", strain_per_row=_f(cur.spacing)),
           "converged": bool(cur.tau.converged)}
    if cur.tau.note:
        out["note"] = cur.tau.note
    return out


def _plateau_json(cur: TorqueCurve) -> dict:
    p = cur.plateau
    if p is None:
        return {"found": False, "reason": "fewer than 2 rows with a strain", "used_from_strain": _f(cur.plateau_from)}
    out = {"found": bool(p.found), "reason": p.reason, "used_from_strain": _f(cur.plateau_from)}
    if p.found:
        out.update(start_strain=_f(p.start), end_strain=_f(p.end))
        if p.drift is not None:
            out["drift"] = _q(p.drift.change, p.drift.change_err, "N m", definition="linear trend across the plateau (slope x length)")
        if cur.plateau_from > p.start:
            out["used_from_note"] = (f"M_inf is taken from strain {cur.plateau_from:.4g}, fit_from + {PLATEAU_GAMMA_TRANS:g} gamma_trans of a "
                                     "first fit, later than the drift test's start (its tail is below exp(-5) of the excess there)")
    else:
        out["note"] = ("no plateau found by the drift test (reason above: a drift, or too few rows to test): M_inf is the "
                       "mean of the last steady_fraction of the rows, not a tested stationary value, and the fit normalised "
                       "by it inherits that")
    return out


class Torque(Measurement):
    """Section 4: M_inf, M~ = M/M_inf and the paper's exponential fit of the excess torque, for
    the raw disc torque and for the torque the grains pass on to the static walls, M - dL_z/dt
    (the headline where /series has angular_momentum_z).

    compute() runs four stages, each a method:

      _strain_axis()      local strain (the ShearZone's gamma_dot_max, also the reference's) or nominal;
      _curves()           the run's and the reference's TorqueCurves, raw and inertia-corrected
                          (transient.inertial_correction): M(t) of the driven rows, M_inf over the
                          plateau that passes the drift test (transient.find_plateau), its error from
                          the integrated autocorrelation time;
      _excess()           the fitted quantity y(gamma) (M~, or M~ - M~_ref with a reference, interpolated)
                          and its per-row scatter;
      _fit_transient()    transient.fit_transient from the end of the ramp: gamma_trans, M~_max fitted and
                          measured (the running mean near the start), chi2_red.

    Properties after compute(): strain ("local" or "nominal"), curve (the headline TorqueCurve),
    curves ({"raw", "corrected"?}), reference_curve, excess and excess_sigma, M_inf, M_inf_err
    (N m, of the raw drive torque), gamma_trans, M_max_over_M_inf (quantities, the headline)."""

    key = "torque"

    def __init__(self, run: Run, sz: ShearZone | None, reference: Path | None, ref_note: str | None):
        self.run, self.sz, self.reference, self.ref_note = run, sz, reference, ref_note
        self.strain: str | None = None
        self.curve: TorqueCurve | None = None
        self.curves: dict[str, TorqueCurve] = {}
        self.headline: str | None = None
        self.reference_curve: TorqueCurve | None = None
        self.reference_curves: dict[str, TorqueCurve] = {}
        self.excess: np.ndarray | None = None  # the headline's fitted quantity per driven row (M~ or M~ - M~_ref)
        self.excess_sigma: float | None = None  # its per-row scatter on the plateau
        self.fits: dict = {}
        self._json: dict | None = None

    # ---- properties
    @property
    def M_inf(self) -> float | None:
        return None if not self.curves else self.curves["raw"].M_inf

    @property
    def M_inf_err(self) -> float | None:
        return None if not self.curves else self.curves["raw"].M_inf_err

    @property
    def gamma_trans(self) -> dict | None:
        return (self._json or {}).get("gamma_trans")

    @property
    def M_max_over_M_inf(self) -> dict | None:
        return (self._json or {}).get("M_max_over_M_inf")

    # ---- stages
    def _strain_axis(self) -> None:
        sz = self.sz
        self._use_local = sz is not None and sz.ok
        self._ref_run, self._ref_sz = None, None
        if self.reference is not None:
            self._ref_run = load_run(self.reference)
            if self._use_local:
                ref_run = self._ref_run
                if "fields" in ref_run.tables and len(ref_run.rows["step"]):
                    rwin = steady_window(len(ref_run.rows["step"]), float(ref_run.meas.get("steady_fraction") or 0.5))
                    self._ref_sz = ShearZone(ref_run, rwin).compute()
                if self._ref_sz is None or not self._ref_sz.ok:
                    self._use_local = False
                    self.ref_note = (self.ref_note + "; " if self.ref_note else "") + "the reference has no fitted shear zone: nominal strain for both curves"
        self.strain = "local" if self._use_local else "nominal"

    def _curves(self) -> None:
        use_local = self._use_local
        self.curves = _torque_curves(self.run, self.sz.gamma_dot_max if use_local else None) or {}
        if not self.curves:
            return
        self.headline = "corrected" if "corrected" in self.curves else "raw"
        self.curve = self.curves[self.headline]
        if self._ref_run is not None:
            self.reference_curves = _torque_curves(self._ref_run, self._ref_sz.gamma_dot_max if use_local and self._ref_sz is not None else None) or {}
            self.reference_curve = self.reference_curves.get(self.headline, self.reference_curves.get("raw"))

    def _ref_for(self, kind: str) -> TorqueCurve | None:
        return self.reference_curves.get(kind, self.reference_curves.get("raw"))

    def _excess(self, out: dict) -> None:
        run, ref_note = self.run, self.ref_note
        curves = {"run": str(run.path)}
        if ref_note:
            out["reference_note"] = ref_note
        self._excess_of: dict = {}
        for kind, cur in self.curves.items():
            y, sig = cur.Mt - 1.0, cur.sigma
            rc = self._ref_for(kind) if self._ref_run is not None else None
            if rc is not None:
                mref = np.interp(cur.gamma, rc.gamma, rc.Mt, left=np.nan, right=np.nan)
                y, sig = cur.Mt - mref, math.sqrt(cur.sigma**2 + rc.sigma**2)
                key = "reference_M_tilde" if kind == "raw" else "reference_M_tilde_corrected"
                out["curve"][key] = _list(mref)
            self._excess_of[kind] = (y, sig, rc)
        if self._ref_run is not None:
            if not self.reference_curves:
                out["reference_note"] = (ref_note + "; " if ref_note else "") + "the reference has no driven torque rows: fitted without subtraction"
            else:
                curves["reference"] = str(self._ref_run.path)
                out["reference_M_inf_Nm"] = _q(self.reference_curves["raw"].M_inf, self.reference_curves["raw"].M_inf_err, "N m")
                if self.headline == "corrected" and "corrected" not in self.reference_curves:
                    out["reference_note"] = ((out.get("reference_note") or "") + ("; " if out.get("reference_note") else "")
                                             + "the reference has no angular_momentum_z: its raw curve is subtracted from the corrected one")
        with_ref = bool(self.reference_curves)
        out["fitted"] = "M~ - M~_ref = (M~_max - 1) exp(-gamma/gamma_trans)" if with_ref else "M~ - 1 = (M~_max - 1) exp(-gamma/gamma_trans)"
        out["curves"] = curves
        y, sig, _ = self._excess_of[self.headline]
        self.excess, self.excess_sigma = y, sig

    def _run_fit(self, cur: TorqueCurve, rc: TorqueCurve | None):
        """transient.fit_transient of one curve from the end of the ramp: (TransientFit, None) or
        (None, the reason)."""
        t_ramp = self.run.t_drive + self.run.ramp
        ok = np.isfinite(cur.gamma) & np.isfinite(cur.M)
        after = ok & (cur.t >= t_ramp - 1e-12)
        if not np.any(after):
            return None, "no driven rows after the ramp"
        kw = {}
        if rc is not None:
            rok = np.isfinite(rc.gamma) & np.isfinite(rc.M)
            kw = dict(ref_strain=rc.gamma[rok], ref_M=rc.M[rok], ref_M_inf=rc.M_inf, ref_plateau_from=rc.plateau_from)
        try:
            return fit_transient(cur.gamma[ok], cur.M[ok], M_inf=cur.M_inf, plateau_from=cur.plateau_from,
                                 fit_from=float(cur.gamma[after][0]), **kw), None
        except ValueError as exc:
            return None, str(exc)

    def _refine_plateaus(self) -> None:
        """The drift test passes a plateau that may still hold the transient's tail (a drift
        smaller than the mean's error per window, which biases M_inf, and through M~ the fit, by
        about that error). After a first fit, a plateau starting before fit_from +
        PLATEAU_GAMMA_TRANS gamma_trans (where the fitted excess has fallen below
        exp(-PLATEAU_GAMMA_TRANS) of its amplitude) is moved there, when at least a third of the
        driven strain is left after it; M_inf, its error and M~ follow."""
        for kind, cur in list(self.curves.items()):
            rc = self.reference_curves.get(kind, self.reference_curves.get("raw")) if self.reference_curves else None
            f, _ = self._run_fit(cur, rc)
            if f is None or not f.ok or f.gamma_trans is None:
                continue
            start = float(f.fit_from + PLATEAU_GAMMA_TRANS * f.gamma_trans)
            g_ok = cur.gamma[np.isfinite(cur.gamma)]
            if start <= cur.plateau_from or g_ok[-1] - start < (g_ok[-1] - g_ok[0]) / 3.0:
                continue
            self.curves[kind] = _renormalised(cur, start, f"the plateau's start moved to fit_from + {PLATEAU_GAMMA_TRANS:g} gamma_trans "
                                                         f"of a first fit (gamma_trans {f.gamma_trans:.3g}): strain {start:.4g}")
        self.curve = self.curves[self.headline]

    def _fit_one(self, kind: str) -> dict:
        """transient.fit_transient of one curve (raw or corrected) and its results.json section."""
        cur = self.curves[kind]
        rc = self._excess_of[kind][2]
        sec: dict = {
            "M_inf_Nm": _q(cur.M_inf, cur.M_inf_err, "N m", method=cur.method, **_block_json(cur),
                           sign="axial torque along +z: the motor's on the grains" + ("; less dL_z/dt: the grains' on the static walls" if kind == "corrected" else "")),
            "tau_int": _tau_json(cur),
            "plateau": _plateau_json(cur),
        }
        f, reason = self._run_fit(cur, rc)
        self.fits[kind] = f
        if f is None or not f.ok:
            reason = reason if f is None else f.reason
            for k in ("gamma_trans", "M_max_fit", "M_max_measured"):
                sec[k] = _not_fitted("1", reason)
            return sec
        meth = ("curve_fit covariance with absolute point errors sigma sqrt(2 tau_int) (the excess's noise on the plateau), "
                "not scaled by chi2_red (transient.fit_transient)")
        sec["gamma_trans"] = _q(f.gamma_trans, f.gamma_trans_err, "1", method=meth, strain=self.strain)
        sec["M_max_fit"] = _q(f.M_max_fit, f.M_max_fit_err, "1", method=meth, definition="1 + the fitted amplitude: the fit at gamma = 0")
        sec["M_max_measured"] = _q(f.M_max_measured, f.M_max_measured_err, "1", at_strain=_f(f.M_max_measured_at), smoothing_strain=_f(f.smoothing),
                                   definition="1 + the largest running mean of the excess within fit_from + gamma_trans (biased up by the noise, smoothed)")
        nz = f.noise
        sec["fit"] = {"chi2_red": _f(f.chi2_red), "dof": _f(f.dof), "points": f.points, "from_strain": _f(f.fit_from), "to_strain": _f(f.fit_to),
                      "per_point_sigma": _f(f.point_sigma), "noise_tau_int_samples": _f(nz.tau_int if nz else None),
                      "fit_start": "the end of the drive ramp (gamma counted from the drive start)"}
        if f.notes:
            sec["fit"]["notes"] = list(f.notes)
        if cur.plateau is None or not cur.plateau.found:
            sec["fit"]["warning"] = "no plateau found by the drift test: M_inf, the point errors and the fit rest on an untested (or drifting) tail"
        return sec

    def _fit_transient(self, out: dict) -> None:
        secs = {kind: self._fit_one(kind) for kind in self.curves}
        out["raw"] = secs["raw"]
        if "corrected" in secs:
            out["corrected"] = secs["corrected"]
        else:
            out["corrected"] = {"note": "not measured: /series has no angular_momentum_z column (a run folder from before it): "
                                        "only the raw disc torque, with the grains' spin-up dL_z/dt inside it"}
        h = secs[self.headline]
        out["headline"] = self.headline
        out["gamma_trans"] = dict(h["gamma_trans"], curve=self.headline)
        out["M_max_over_M_inf"] = dict(h["M_max_fit"], curve=self.headline)
        out["M_max_measured"] = dict(h["M_max_measured"], curve=self.headline)
        if "fit" in h:
            out["fit"] = h["fit"]

    def _head(self) -> dict:
        run = self.run
        raw = self.curves["raw"]
        out: dict = {
            "strain": self.strain,
            "strain_definition": "gamma_local = gamma_dot_max_surface t_eff (the local strain in the middle of the shear zone)" if self._use_local else f"gamma_nominal = |Omega| R_p t_eff / H (H = {run.H} m, {run.H_source})",
            "M_inf_Nm": _q(raw.M_inf, raw.M_inf_err, "N m", method=raw.method, sign="axial torque the motor applies, along +z", **_block_json(raw)),
            "tau_int": _tau_json(raw),
            "curve": {"strain": _list(raw.gamma), "M_Nm": _list(raw.M), "M_tilde": _list(raw.Mt)},
            "samples": {"rows": len(raw.t), "plateau_rows": int(np.sum(raw.gamma >= raw.plateau_from))},
        }
        if "corrected" in self.curves:
            c = self.curves["corrected"]
            out["M_inf_corrected_Nm"] = _q(c.M_inf, c.M_inf_err, "N m", method=c.method, sign="M - dL_z/dt: the grains' torque on the static walls, along +z", **_block_json(c))
            out["curve"]["M_corrected_Nm"] = _list(c.M)
            out["curve"]["M_tilde_corrected"] = _list(c.Mt)
        return out

    def compute(self) -> "Torque":
        self._strain_axis()
        self._curves()
        if not self.curves:
            self._json = {"note": "not fitted: no driven drive_torque rows in /series"
                          + ("" if self.run.H else " with a strain (the nominal strain needs the fill height, run.H, "
                             "which this run lacks)")}
            return self
        self._refine_plateaus()
        out = self._head()
        self._excess(out)
        self._fit_transient(out)
        self._json = out
        return self


def torque_section(run: Run, sz: ShearZone | None, reference: Path | None, ref_note: str | None) -> dict:
    """Torque(...).compute().to_json() (the old spelling)."""
    return Torque(run, sz, reference, ref_note).compute().to_json()


# --------------------------------------------------------------------------- 5. orientation evolution


def packing_evolution(run: Run, sz: ShearZone) -> dict:
    """The bed's packing fraction along the run, from every sample of /measure/fields (not only
    the steady window): per strain bin (the axis of the orientation evolution: local strain where
    the surface erf fit succeeded, else nominal), the bulk packing fraction (frames.BULK_DEFINITION,
    each sample with its own surface height) and that of the shear zone's part of the bulk
    (|r - R_c| < W, the same z range), each the mean over the bin's samples +- their standard
    error. Whether the bed compacts or dilates under shear (issue 15: a start looser than the
    sheared bed would weaken the early torque)."""
    a = run.attrs
    dr, dz = float(a.get("field_dr", 0.5 * run.d)), float(a.get("field_dz", run.d))
    with h5py.File(run.path / "run.h5", "r") as f:
        g = f["measure"]["fields"]
        steps = g["step"][()]
        vol_sum = g["volume_sum"][()].astype(float)
    if not len(steps):
        return {"note": "not measured: no samples in /measure/fields"}
    idx = run.sample_index(steps)
    t = np.asarray(run.rows["time"], float)[idx]
    zs = np.asarray(run.rows["surface_height"], float)[idx]
    local = bool(sz.ok)
    g_s = sz.gamma_dot_max * run.t_eff(t) if local else run.nominal_strain(t)
    n, nr, nz = vol_sum.shape
    kr = np.arange(nr)
    zone_r = ((kr + 0.5) * dr > sz.R_c - sz.W) & ((kr + 0.5) * dr < sz.R_c + sz.W) if local else np.zeros(nr, bool)
    phi_b, phi_z = np.full(n, np.nan), np.full(n, np.nan)
    for i in range(n):
        ring, sel, vol = bulk_region(nr, nz, dr, dz, run.d, run.R_cont, zs[i])
        if vol > 0:
            phi_b[i] = vol_sum[i][sel].sum() / vol
        zsel = sel & zone_r[:, None]
        vz = float(np.sum(ring[:, None] * zsel))
        if vz > 0:
            phi_z[i] = vol_sum[i][zsel].sum() / vz
    ok = np.isfinite(g_s) & np.isfinite(phi_b)
    if not np.any(ok):
        return {"note": "not measured: no sample with a strain and a bulk region"}
    gmax = float(np.nanmax(g_s[ok]))
    nsb = max(1, min(STRAIN_BINS, int(ok.sum()) // 3))
    edges = np.linspace(0.0, gmax if gmax > 0 else 1.0, nsb + 1)
    ib = np.clip(np.searchsorted(edges, g_s, side="right") - 1, 0, nsb - 1)

    def tau_of(y):
        """tau_int (samples) of all the run's samples with a parabola in the sample index fitted out
        (a bed compacting or dilating along the run); None with fewer than 16 samples."""
        v = y[ok & np.isfinite(y)]
        if len(v) < 16:
            return None
        tau = detrended_autocorr_time(v, degree=2)[0].tau_int
        return float(tau) if math.isfinite(tau) else None

    def binned(y, tau):
        # neighbouring samples are correlated: the bin's standard error x sqrt(2 tau_int) (at least x 1)
        f = math.sqrt(max(1.0, 2.0 * tau)) if tau is not None else 1.0
        out = []
        for k in range(nsb):
            v = y[ok & (ib == k) & np.isfinite(y)]
            out.append(_q(float(v.mean()), f * float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else None, "1",
                          samples=int(len(v))) if len(v) else _not_fitted("1", "no samples in this strain bin"))
        return out

    tau_b, tau_z = tau_of(phi_b), (tau_of(phi_z) if local else None)
    return {
        "strain": "local" if local else "nominal",
        "strain_edges": _list(edges),
        "bulk": binned(phi_b, tau_b),
        "zone": binned(phi_z, tau_z) if local else {"note": "no shear-zone fit: the zone's packing is not separated"},
        "zone_definition": "|r - R_c| < W of the surface erf fit, z as the bulk (frames.BULK_DEFINITION)",
        "error": ("standard error of the mean over the bin's samples x sqrt(2 tau_int), tau_int (samples) that of all "
                  "the run's samples with a parabola fitted out (stats.autocorr_time; x 1 where tau_int < 1/2 or with "
                  "fewer than 16 samples): neighbouring samples are correlated"),
        "tau_int_samples": {"bulk": _f(tau_b), "zone": _f(tau_z)},
        "samples": int(ok.sum()),
    }


class Orientation(Measurement):
    """Section 5: theta histograms of tracers with |r - R_c| < W/2 against strain.

    Strain: local (gamma_dot_max of the ShearZone x t_eff) when the surface fit succeeded, else nominal.
    """

    key = "orientation_evolution"

    def __init__(self, run: Run, sz: ShearZone | None, tr: Tracers):
        self.run, self.sz, self.tr = run, sz, tr
        self._json: dict | None = None

    @property
    def strain(self) -> str | None:
        """"local" or "nominal": the strain axis of the histograms (None before compute())."""
        return (self._json or {}).get("strain")

    def compute(self) -> "Orientation":
        run, sz, tr = self.run, self.sz, self.tr
        if sz is not None and sz.ok:
            use_local = True
            lo, hi, zone = sz.R_c - 0.5 * sz.W, sz.R_c + 0.5 * sz.W, "|r - R_c| < W/2 of the surface erf fit"
        else:
            use_local = False
            why = "shear_zone not measured" if sz is None else f"erf fit failed: {sz.reason}"
            lo, hi, zone = run.R_p - run.d, run.R_p + run.d, f"|r - R_p| < d ({why})"
        t_rows = np.asarray(run.rows["time"], float)
        g_rows = sz.gamma_dot_max * run.t_eff(t_rows) if use_local else run.nominal_strain(t_rows)
        sel = (tr.r > lo) & (tr.r < hi)
        g_tr = g_rows[tr.sample]
        out: dict = {
            "zone": {"r_min_m": _f(lo), "r_max_m": _f(hi), "definition": zone},
            "strain": "local" if use_local else "nominal",
            "theta_edges_deg": _list(THETA_EDGES),
        }
        if not np.any(sel) or not np.any(np.isfinite(g_rows)):
            out["note"] = "not measured: no tracers in the zone"
            out["samples"] = {"tracer_samples": 0}
            self._json = out
            return self
        gmax = float(np.nanmax(g_rows))
        nsb = max(1, min(STRAIN_BINS, len(t_rows) // 3))
        edges = np.linspace(0.0, gmax if gmax > 0 else 1.0, nsb + 1)
        ib = np.clip(np.searchsorted(edges, g_tr, side="right") - 1, 0, nsb - 1)
        counts = np.zeros((nsb, len(THETA_EDGES) - 1), int)
        dens = np.full(counts.shape, np.nan)
        th_av, s_av = [], []
        # the S bins' errors and the alignment strain's spread from one bootstrap over the zone's
        # tracer grains, drawn once for all bins (a grain followed along the strain axis is in many)
        S_bins, S_boot, grains_in, n_grains = binned_S_bootstrap(tr.l[sel], tr.grain[sel], ib[sel], nsb, BOOTSTRAP,
                                                 np.random.default_rng(12345))
        for k in range(nsb):
            m = sel & (ib == k)
            n = int(m.sum())
            if n:
                counts[k] = np.histogram(tr.theta[m], THETA_EDGES)[0]
                dens[k] = counts[k] / (n * np.diff(THETA_EDGES))
            f = fit_theta(tr.theta[m], tr.grain[m])
            th_av.append(_q(f["theta"], f["theta_err"], "deg", method="Gaussian fit covariance") if f["ok"] else _not_fitted("deg", f["reason"]))
            if n >= 2:
                bs = S_boot[:, k][np.isfinite(S_boot[:, k])]
                s_av.append(_q(S_bins[k], float(np.std(bs, ddof=1)) if len(bs) >= 2 else None, "1",
                               method=f"bootstrap over the zone's {n_grains} tracer grains, {grains_in[k]} of them in "
                                      f"this bin ({BOOTSTRAP} resamples, drawn once for all bins)"))
            else:
                s_av.append(_not_fitted("1", f"{n} tracer samples"))
        out.update({
            "strain_edges": _list(edges),
            "counts": counts.tolist(),
            "density_per_deg": _list(dens, 5),
            "theta_av_deg": th_av,
            "S": s_av,
            "samples": {"tracer_samples": int(sel.sum()), "rows": len(t_rows)},
        })
        # the alignment strain: S's relaxation from the isotropic start fitted on these bins (the
        # one fit the paper also applies to older results.json without it)
        fit = alignment_from_transient(out)
        if fit is not None:
            fit = with_grain_bootstrap(fit, out["strain_edges"], S_boot, [x.get("error") for x in s_av])
            q, details = fit.record()
            out["alignment_strain"] = {**q, "strain": out["strain"]}
            out["alignment_fit"] = details
        self._json = out
        return self


def orientation_section(run: Run, sz: ShearZone | None, tr: Tracers) -> dict:
    """Orientation(...).compute().to_json() (the old spelling)."""
    return Orientation(run, sz, tr).compute().to_json()


def _surface_optical(run: Run, win: Window, sz, tr: "Tracers") -> dict:
    """The paper's optical measurement: theta_av of the surface tracers (depth < surface_depth)
    in the shear zone R_c +- W over the steady window, the centre of a Gaussian fitted to their
    theta histogram (fit_theta). Error: the larger of the fit covariance (every tracer sample
    counted as independent) and the standard error of the per-sample axial-mean theta from its
    integrated autocorrelation time (the same grains are seen sample after sample)."""
    if sz is not None and sz.ok:
        lo, hi, zone = sz.R_c - sz.W, sz.R_c + sz.W, "R_c - W to R_c + W of the surface erf fit"
    else:
        why = "shear_zone not measured" if sz is None else f"erf fit failed: {sz.reason}"
        lo, hi, zone = run.R_p - 2 * run.d, run.R_p + 2 * run.d, f"R_p - 2 d to R_p + 2 d ({why})"
    sel = (tr.block >= 0) & (tr.r >= lo) & (tr.r <= hi)
    out: dict = {"method": "optical: Gaussian + constant fitted to the theta histogram of the surface tracers (fit_theta)",
                 "zone": {"r_min_m": _f(lo), "r_max_m": _f(hi), "definition": zone}, "samples": int(sel.sum())}
    f = fit_theta(tr.theta[sel], tr.grain[sel]) if sel.any() else {"ok": False, "reason": "no tracers in the zone"}
    if not f["ok"]:
        out["theta_av_deg"] = _not_fitted("deg", f["reason"])
        return out
    per, _ = _per_sample_theta_S(tr, sel, f["theta"])
    e_tau, meth_tau, tau = _tau_error(per, _row_strain_spacing(run, win, sz))
    err = _max_err(f["theta_err"], e_tau)
    out["theta_av_deg"] = _q(f["theta"], err, "deg", error_fit=_f(f["theta_err"]), error_tau=_f(e_tau), tau_int=tau,
                             method="larger of the Gaussian-fit covariance and the per-sample axial mean's " + meth_tau,
                             chi2_red=_f(f["chi2_red"]))
    out["width_deg"] = _q(f["width"], f["width_err"], "deg", method="Gaussian sigma; fit covariance")
    o = order_from_axes(tr.l[sel])
    out["S_tracers"] = _q(o["S"], None, "1", definition="largest eigenvalue of T of the tracers' l_local (no error: see surface.S)")
    return out


def _bulk_xray(bulk: dict) -> dict:
    """The paper's X-ray measurement: the order tensor of the bulk layer (section bulk), theta_av
    the angle of its director."""
    out = {"method": "X-ray: order tensor T of every grain in the bulk layer over the shear zone; theta_av the angle of its director",
           "layer": bulk.get("layer"), "zone": bulk.get("zone")}
    for k in ("theta_av_deg", "S", "D"):
        if k in bulk:
            out[k] = bulk[k]
    if "note" in bulk:
        out["note"] = bulk["note"]
    return out


# --------------------------------------------------------------------------- analyze_run


def _resolve_reference(run: Run, reference) -> tuple[Path | None, str | None]:
    ref = reference if reference is not None else run.meas.get("torque_reference")
    if ref is None:
        return None, None
    p = Path(ref)
    if not p.is_absolute():
        p = run.path / p
    if not (p / "run.h5").exists():
        return None, f"reference run folder {p} has no run.h5: fitted without subtraction"
    return p.resolve(), None


def analyze(
    run_dir: str | Path,
    *,
    reference: str | Path | None = None,
    bands: int | None = None,
    plots: bool = True,
    steady_fraction: float | None = None,
    write: bool = True,
) -> dict:
    """Analyse a run folder; write RUN_DIR/results.json and RUN_DIR/plots/*.png; return the results.

    reference: run folder of the reference (spheres) torque transient, subtracted from M~
        (default: measurements.torque_reference); relative paths are taken from RUN_DIR.
    bands: number of surface bands (default: measurements.bands.count, 15); giving it asks for
        the band section even where the scene has none (it needs the shear-zone fields).
    plots: write the PNG plots (plots.py).
    steady_fraction: override measurements.steady_fraction (the last fraction of the samples).
    write: write results.json (off for re-analyses such as the convergence ladder).
    """
    run = load_run(run_dir)
    m = run.meas
    n_samples = len(run.rows["step"])
    win = steady_window(n_samples, float(steady_fraction or m.get("steady_fraction") or 0.5))
    res: dict = {
        "run": {
            "path": str(run.path), "scene": run.scene.get("name"),
            "shape": _scene_get(run.scene, "particles.shape"), "aspect_ratio": _scene_get(run.scene, "particles.aspect_ratio"),
            "diameter_m": run.d, "density_kg_m3": run.rho, "omega_rad_s": run.omega, "R_p_m": run.R_p, "R_container_m": run.R_cont,
            "drive_start_s": run.t_drive, "drive_ramp_s": run.ramp,
        },
        "strain": {
            "nominal": {"definition": "|Omega| R_p t_eff / H, t_eff = disc rotation angle / Omega (= t - t_drive - ramp/2 after the ramp)",
                        "H_m": run.H, "H_source": run.H_source},
        },
    }
    if n_samples:
        res["steady_window"] = win.describe(np.asarray(run.rows["time"], float))
    sz = None
    if m.get("shear_zone"):
        if "fields" in run.tables and n_samples:
            sz = ShearZone(run, win).compute()
            res["shear_zone"] = sz.to_json()
            res["shear_zone"]["packing_evolution"] = packing_evolution(run, sz)
            if sz.ok:
                res["strain"]["local"] = {"definition": "gamma_dot_max_surface x t_eff", "gamma_dot_max_surface_per_s": res["shear_zone"]["gamma_dot_max_surface_per_s"]}
        else:
            res["shear_zone"] = {"note": "not measured: /measure/fields is missing"}
    tr = None
    if m.get("tracers") and "tracers" in run.tables and n_samples:
        tr = _tracers(run, win)
    band_cfg = m.get("bands")
    if band_cfg is not None or bands is not None:
        if sz is None:
            res["bands"] = {"note": "not measured: bands need the shear-zone fields"}
        else:
            count = int(bands if bands is not None else (band_cfg or {}).get("count") or 15)
            width = float((band_cfg or {}).get("width") or run.d)
            res["bands"] = Bands(run, win, sz, count, width, tr).compute().to_json()
    if m.get("order"):
        if "order" in run.tables and n_samples:
            o = Order(run, win, sz).compute().to_json()
            res["surface"] = o.pop("surface")
            res["bulk"] = o.pop("bulk")
            res["surface"]["zone"] = res["bulk"]["zone"] = o["zone"]
            res["order_samples"] = o["samples"]
        else:
            res["surface"] = res["bulk"] = {"note": "not measured: /measure/order is missing"}
    if n_samples:
        t_rows = np.asarray(run.rows["time"], float)
        g_rows = sz.gamma_dot_max * run.t_eff(t_rows) if sz is not None and sz.ok else run.nominal_strain(t_rows)
        span = float(g_rows[-1] - g_rows[win.i0])
        res["steady_window"]["strain_span"] = _q(span, None, "1", strain="local" if sz is not None and sz.ok else "nominal")
        if np.isfinite(span) and span < 1.0:
            res["steady_window"]["warning"] = (f"the steady window spans a strain of only {span:.3g} (< 1): the grains hardly rearrange "
                                               "between blocks, so block errors underestimate the uncertainty and the state may not be steady")
        warn = res["steady_window"].get("warning")
        if warn:
            for sec in ("shear_zone", "bands"):
                if isinstance(res.get(sec), dict) and isinstance(res[sec].get("samples"), dict):
                    res[sec]["samples"]["warning"] = warn
            if "order_samples" in res:
                res["order_samples"]["warning"] = warn
    orient: dict = {}
    if m.get("tracers"):
        orient["surface_optical"] = _surface_optical(run, win, sz, tr) if tr is not None else {"note": "not measured: /measure/tracers is missing"}
    if m.get("order"):
        orient["bulk_xray"] = _bulk_xray(res["bulk"])
    if orient:
        orient["note"] = ("like with like: surface_optical is the paper's optical measurement (tracers at the surface, Gaussian "
                          "fit), bulk_xray its X-ray one (the bulk order tensor's director); surface.theta_av_deg is the "
                          "surface layer's order-tensor director, not the optical value")
        res["orientation"] = orient
    if m.get("torque_transient"):
        ref, note = _resolve_reference(run, reference)
        res["torque"] = Torque(run, sz, ref, note).compute().to_json()
    if m.get("tracers"):
        if tr is not None:
            res["orientation_evolution"] = Orientation(run, sz, tr).compute().to_json()
        else:
            res["orientation_evolution"] = {"note": "not measured: /measure/tracers is missing"}
    s = run.summary
    res["preparation"] = s.get("preparation") if "preparation" in s else {"note": "not recorded: summary.json has no preparation (a run from before it)"}
    res["drive_start"] = s.get("drive_start") if s.get("drive_start") is not None else {"note": "not recorded: summary.json has no drive_start (a run from before it, or no order record)"}
    res["cost"] = {
        "wall_s": _q(s.get("wall_s"), None, "s"),
        "sphere_steps": _q(s.get("sphere_steps"), None, "1"),
        "device": s.get("device"),
        "scene": s.get("scene", run.scene.get("name")),
    }
    res["device"] = res["cost"]["device"]  # top-level keys of the summary (docs/measurements.md)
    res["scene"] = res["cost"]["scene"]
    res = _clean(json.loads(json.dumps(res, default=_json_default)))
    if plots:
        from ..plots import plot_all

        res["plots"] = plot_all(res, run.path / "plots")
    if write:
        (run.path / "results.json").write_text(json.dumps(res, indent=1, default=_json_default))
    return res


