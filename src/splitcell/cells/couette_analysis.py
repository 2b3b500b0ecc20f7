"""Analysis of a plane Couette run (measurements.couette): results.json and plots.

From /measure (couette.Sampler) and /series of run.h5, over the steady window (the last
measurements.steady_fraction of the samples, in up to 10 consecutive blocks):

- velocity profile v_x(z) across the gap (bins of d/2, z from the bottom plate's surface), a
  linear fit over the central part of the gap (shear rate gamma_dot) and over the whole gap
  (bins more than d/2 from the plates), its R^2 and largest residual over 2 V (linearity);
- inertial number I = gamma_dot d sqrt(rho / sigma) with the measured normal stress sigma;
- theta_av, S, D of the order tensor of the grains in the central fraction of the gap (frame:
  flow x, gradient z, vorticity y; theta_av is the angle of the director's (flow, gradient)
  projection to the flow, positive toward the extensional axis, folded to (-90, 90]);
- wall stresses from the plates' forces: sigma = normal, tau = shear stress (Pa), each wall and
  their mean; mu = tau / sigma; the servo's pressure deviation.
Errors: standard error of the block values (fits and eigen-decompositions per block). The
strain reached (nominal 2 V t / h and measured gamma_dot t) and a drift test (first against
second half of the window) say whether the state is steady.

Measurement objects (as in cells/split_bottom_analysis.py): CouetteRun reads the folder;
VelocityProfile, WallStress, GapOrder and CouetteStrain each compute() their properties,
to_json() their own results.json part and headline() their entries of the "couette" section;
analyze_couette puts them together.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import h5py
import numpy as np

from ..order import moment_from_sums as _moment_from_sum
from ..order import order_parameters, order_tensor, wrap_deg
from ..quantities import clean as _clean
from ..quantities import json_default as _json_default
from ..quantities import quantity as _q
from ..quantities import rounded_list as _list
from ..runfolder import AnalysisError
from ..runfolder import scene_get as _scene_get
from ..stats import ratio_of_means
from ..stats import se as _se
from ..steady import steady_window


MU_METHOD = ("ratio of the window means of tau and sigma; error propagated from the block means "
             "(stats.ratio_of_means, covariance included)")


def _linfit(z, v, w):
    """Weighted least squares v = a + b z; returns (a, b, R^2, residuals)."""
    if len(z) < 2 or np.sum(w > 0) < 2:
        return math.nan, math.nan, math.nan, np.full(len(z), np.nan)
    W = np.sum(w)
    zm, vm = np.sum(w * z) / W, np.sum(w * v) / W
    b = np.sum(w * (z - zm) * (v - vm)) / np.sum(w * (z - zm) ** 2)
    a = vm - b * zm
    res = v - (a + b * z)
    ss = np.sum(w * (v - vm) ** 2)
    return float(a), float(b), float(1 - np.sum(w * res**2) / ss) if ss > 0 else math.nan, res


def _order(ll_sum, n):
    o = order_parameters(order_tensor(_moment_from_sum(ll_sum, n)))
    return o


def _theta_s(ll_sums, counts, use) -> tuple[list, list]:
    """theta (deg) and S per row of six l l sums with its grain count; NaN where not use."""
    th, S = [], []
    for ll, c, u in zip(ll_sums, counts, use):
        o = _order(ll, float(c)) if u else {"theta": math.nan, "S": math.nan}
        th.append(o["theta"])
        S.append(o["S"])
    return th, S


def _block_rows(times, t0, t1, nb):
    sel = np.nonzero((times >= t0) & (times <= t1))[0]
    return [b for b in np.array_split(sel, nb) if len(b)] if len(sel) else []


class CouetteRun:
    """What the Couette measurements read from a run folder (SI units)."""

    def __init__(self, run_dir: str | Path, steady_fraction: float | None = None):
        import yaml

        self.path = path = Path(run_dir)
        h5p = path / "run.h5"
        if not h5p.exists():
            raise AnalysisError(f"{h5p} does not exist")
        self.summary = json.loads((path / "summary.json").read_text()) if (path / "summary.json").exists() else {}
        with h5py.File(h5p, "r") as f:
            sy = f["provenance"].attrs["scene_yaml"]
            self.scene = yaml.safe_load(sy.decode() if isinstance(sy, bytes) else str(sy))
            self.series = {k: f["series"][k][()] for k in f["series"]}
            if "measure" not in f or "rows" not in f["measure"]:
                raise AnalysisError(f"{h5p}: no Couette samples in /measure (did the run reach the drive?)")
            g = f["measure"]
            self.attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
            self.rows = {k: g["rows"][k][()] for k in g["rows"]}
            self.prof = {k: g["profile"][k][()] for k in g["profile"]}
            self.cord = {k: g["corder"][k][()] for k in g["corder"]} if "corder" in g else None
        scene, attrs = self.scene, self.attrs
        self.d = float(_scene_get(scene, "particles.diameter"))
        self.rho = float(_scene_get(scene, "material.density"))
        self.P = float(_scene_get(scene, "geometry.couette.pressure"))
        self.V = float(attrs["wall_speed"])
        self.h_nom = float(attrs["nominal_gap"])
        self.area = float(attrs["box_length"]) * float(attrs["box_width"])
        self.central = float(attrs["central_fraction"])
        frac = float(steady_fraction or (scene.get("measurements") or {}).get("steady_fraction") or 0.5)
        self.n = len(self.rows["step"])
        self.win = steady_window(self.n, frac)
        self.t_rows = self.rows["time"]


class VelocityProfile:
    """v_x(z) across the gap in the steady window and its linear fits (results.json "profile").

    Properties after compute(): gap (mean gap, m), shear_rate (central fit, 1/s) with
    shear_rate_err (SE of the block fits), R2_central. headline(): its entries of the "couette"
    section (shear rate, against nominal, R^2)."""

    key = "profile"

    def __init__(self, run: CouetteRun):
        self.run = run
        self._json: dict | None = None

    def compute(self) -> "VelocityProfile":
        run = self.run
        prof, win, d, V, central = run.prof, run.win, run.d, run.V, run.central
        nb = win.nb
        dz = float(run.attrs["profile_dz"])
        gap_w = float(np.mean(run.rows["gap"][win.i0:]))
        nz = prof["count"].shape[1]
        zc = (np.arange(nz) + 0.5) * dz
        cnt = prof["count"][win.i0:].sum(0)
        vs = prof["vx_sum"][win.i0:].sum(0)
        v2 = prof["vx2_sum"][win.i0:].sum(0)
        with np.errstate(invalid="ignore", divide="ignore"):
            vx = vs / cnt
        inside = (cnt > 0) & (zc < gap_w)
        cen = inside & (zc >= 0.5 * (1 - central) * gap_w) & (zc <= 0.5 * (1 + central) * gap_w)
        full = inside & (zc >= 0.5 * d) & (zc <= gap_w - 0.5 * d)
        bl_v = []
        for blk in win.blocks:
            c_b = prof["count"][blk].sum(0)
            with np.errstate(invalid="ignore", divide="ignore"):
                bl_v.append(prof["vx_sum"][blk].sum(0) / c_b)
        bl_v = np.array(bl_v)
        with warnings.catch_warnings():  # bins outside the gap hold fewer than 2 blocks: NaN, as intended
            warnings.simplefilter("ignore", RuntimeWarning)
            v_err = np.nanstd(bl_v, axis=0, ddof=1) / math.sqrt(nb) if nb >= 2 else np.full(nz, np.nan)
        a_c, b_c, r2_c, res_c = _linfit(zc[cen], vx[cen], cnt[cen])
        a_f, b_f, r2_f, res_f = _linfit(zc[full], vx[full], cnt[full])
        slopes_c = [_linfit(zc[cen], bv[cen], cnt[cen])[1] for bv in bl_v if np.all(np.isfinite(bv[cen]))]
        slopes_f = [_linfit(zc[full], bv[full], cnt[full])[1] for bv in bl_v if np.all(np.isfinite(bv[full]))]
        self.gap, self.shear_rate, self.R2_central = gap_w, b_c, r2_c
        self.shear_rate_err = _se(slopes_c)
        self._blocks = len(slopes_c)
        self._json = {
            "z_m": _list(zc[inside]), "vx_m_s": _list(vx[inside]), "vx_error_m_s": _list(v_err[inside]),
            "grain_samples": _list(cnt[inside]), "mean_gap_m": gap_w,
            "fit_central": {"intercept_m_s": a_c, "shear_rate_per_s": b_c, "R2": r2_c,
                            "max_residual_over_2V": float(np.max(np.abs(res_c)) / (2 * V)) if len(res_c) else None},
            "fit_full_gap": {"intercept_m_s": a_f, "shear_rate_per_s": b_f, "R2": r2_f,
                             "max_residual_over_2V": float(np.max(np.abs(res_f)) / (2 * V)) if len(res_f) else None,
                             "shear_rate_error_per_s": _se(slopes_f), "bins": "centres more than d/2 from either plate"},
            "velocity_rms_m_s": _list(np.sqrt(np.maximum(v2[inside] / cnt[inside] - vx[inside] ** 2, 0.0))),
        }
        return self

    def shear_rate_q(self) -> dict:
        return _q(self.shear_rate, self.shear_rate_err, "1/s",
                  method=f"linear fit over the central {self.run.central:g} of the gap; error: SE of {self._blocks} block fits")

    def to_json(self) -> dict:
        return self._json

    def headline(self) -> dict:
        gd = self.shear_rate_q()
        gd_nom = 2 * self.run.V / self.gap
        return {
            "shear_rate_per_s": gd,
            "shear_rate_nominal_per_s": _q(gd_nom, None, "1/s", definition="2 V / mean gap"),
            "shear_rate_over_nominal": _q(self.shear_rate / gd_nom, None if gd["error"] is None else gd["error"] / gd_nom, "1"),
            "profile_R2_central": _q(self.R2_central, None, "1"),
        }


class WallStress:
    """The plates' stresses over the series rows of the steady window (results.json "stress"):
    normal stress sigma and shear stress tau of each wall and their mean, mu = tau / sigma, the
    servo's pressure deviation and the inertial number from the measured sigma.

    Properties after compute(): rows (the series rows in blocks), sigma and tau (the two walls'
    mean series, Pa; None without rows). headline(): its entries of the "couette" section."""

    key = "stress"
    KEYS = ("normal_stress_top", "normal_stress_bottom", "shear_stress_top", "shear_stress_bottom", "gap")

    def __init__(self, run: CouetteRun, profile: VelocityProfile):
        self.run, self.profile = run, profile
        self._json: dict | None = None
        self._head: dict = {}

    def compute(self) -> "WallStress":
        run, series, win = self.run, self.run.series, self.run.win
        n, t_rows = run.n, run.t_rows
        t0 = float(t_rows[win.i0]) if n else math.inf
        t1 = float(t_rows[-1]) if n else math.inf
        self.rows = brows = _block_rows(series["time"], t0, t1, win.nb)
        self.sigma = self.tau = None
        stress = {}
        out = self._head
        if brows:
            allr = np.concatenate(brows)
            for k in self.KEYS:
                a = series[k]
                stress[k] = _q(float(np.mean(a[allr])), _se([np.mean(a[b]) for b in brows]), "m" if k == "gap" else "Pa")
            sig = self.sigma = 0.5 * (series["normal_stress_top"] + series["normal_stress_bottom"])
            tau = self.tau = 0.5 * (series["shear_stress_top"] + series["shear_stress_bottom"])
            s_m, t_m = float(np.mean(sig[allr])), float(np.mean(tau[allr]))
            out["normal_stress_Pa"] = _q(s_m, _se([np.mean(sig[b]) for b in brows]), "Pa", definition="mean of both walls")
            out["shear_stress_Pa"] = _q(t_m, _se([np.mean(tau[b]) for b in brows]), "Pa", definition="mean of both walls")
            out["mu_wall"] = _q(*ratio_of_means(tau, sig, brows), "1", method=MU_METHOD,
                                definition="shear stress / normal stress at the walls (both walls' mean)")
            P = run.P
            dev = stress["normal_stress_top"]["value"] / P - 1
            vz = series.get("plate_vz_rms")
            # the plate's momentum balance: mean(F_z) - P A = M (v_end - v_start) / T, |v| <= its RMS bound
            mass = float(run.summary.get("couette", {}).get("plate_mass_kg") or math.nan)
            T = float(series["time"][allr[-1]] - series["time"][allr[0]]) or math.nan
            bound = 2 * mass * float(np.max(vz[allr])) / (run.area * T) / P if vz is not None else None
            out["pressure_deviation_top"] = _q(dev, stress["normal_stress_top"]["error"] / P if stress["normal_stress_top"]["error"] else None, "1",
                                              definition="mean normal stress on the top plate / P - 1",
                                              servo_bound=bound,
                                              note="the plate's momentum balance bounds |deviation| by about 2 M max|v_z| / (A T P) (servo_bound); the block error overstates the uncertainty of a servoed mean")
            gd = self.profile.shear_rate_q()
            d, rho = run.d, run.rho
            out["inertial_number"] = _q(
                self.profile.shear_rate * d * math.sqrt(rho / s_m),
                None if gd["error"] is None else gd["error"] * d * math.sqrt(rho / s_m), "1",
                definition="gamma_dot (central fit) d sqrt(rho / sigma), sigma the measured normal stress")
            out["inertial_number_nominal"] = _q(2 * run.V / run.h_nom * d * math.sqrt(rho / P), None, "1", definition="2 V / h_nom d sqrt(rho / P)")
        self._json = stress
        return self

    def to_json(self) -> dict:
        return self._json

    def headline(self) -> dict:
        return self._head


class GapOrder:
    """theta_av, S, D of the order tensor of the grains in the central part of the gap over the
    steady window; per sample (order_vs_strain), per z bin (order_vs_z) and the drift test
    (first against second half of the window, filed under steady_window.drift).

    Properties after compute(): measured (the run has /measure/corder and samples), theta, S, D,
    drift (dict or None). to_json(): {"order_vs_strain", "order_vs_z"}; headline(): its entries
    of the "couette" section."""

    key = "order"

    def __init__(self, run: CouetteRun, gap: float):
        self.run, self.gap = run, gap
        self.measured = False
        self.drift: dict | None = None
        self._json: dict = {}
        self._head: dict = {}

    def compute(self) -> "GapOrder":
        run, cord, win, n = self.run, self.run.cord, self.run.win, self.run.n
        if cord is None or not n:
            return self
        self.measured = True
        nb = win.nb
        out = self._head
        c_s, l_s = cord["count"], cord["ll_sum"]
        ntot = float(c_s[win.i0:].sum())
        o = _order(l_s[win.i0:].sum(0), ntot)
        self.theta, self.S, self.D = o["theta"], o["S"], o["D"]
        bl = []
        for blk in win.blocks:
            cb = float(c_s[blk].sum())
            if cb > 0:
                ob = _order(l_s[blk].sum(0), cb)
                bl.append((ob["S"], ob["D"], o["theta"] + float(wrap_deg(ob["theta"] - o["theta"]))))
        method = f"standard error of the {len(bl)} block values (T per block)"
        out["theta_av_deg"] = _q(o["theta"], _se([b[2] for b in bl]), "deg", method=method,
                                 definition="angle of the director's (flow, gradient) projection to the flow, toward the extensional axis positive")
        out["S"] = _q(o["S"], _se([b[0] for b in bl]), "1", method=method)
        out["D"] = _q(o["D"], _se([b[1] for b in bl]), "1", method=method)
        out["director_flow_gradient_vorticity"] = _list(o["director"])
        out["grain_samples_central"] = int(ntot)
        # evolution: per sample
        th, S = _theta_s(l_s[:n], c_s[:n], c_s[:n] > 0)
        self._json["order_vs_strain"] = {"strain_nominal": _list(run.rows["strain"]), "theta_deg": _list(th), "S": _list(S)}
        # drift: first against second half of the steady window
        half = [win.blocks[: nb // 2], win.blocks[nb // 2:]]
        if nb >= 4:
            vals = []
            for hb in half:
                idx = np.concatenate(hb)
                oh = _order(l_s[idx].sum(0), float(c_s[idx].sum()))
                bb = [_order(l_s[b].sum(0), float(c_s[b].sum())) for b in hb]
                vals.append((oh["theta"], _se([x["theta"] for x in bb]), oh["S"], _se([x["S"] for x in bb])))
            (t_a, e_a, s_a, f_a), (t_b, e_b, s_b, f_b) = vals
            e_t = math.hypot(e_a or 0, e_b or 0)
            e_s = math.hypot(f_a or 0, f_b or 0)
            self.drift = {
                "theta_second_minus_first_deg": _q(t_b - t_a, e_t, "deg"), "S_second_minus_first": _q(s_b - s_a, e_s, "1"),
                "steady": bool(abs(t_b - t_a) <= 2 * e_t + 1e-12 and abs(s_b - s_a) <= 2 * e_s + 1e-12),
                "test": "both differences within 2 standard errors",
            }
        zc_o = (np.arange(cord["z_count"].shape[1]) + 0.5) * float(run.attrs["order_dz"])
        zcnt = cord["z_count"][win.i0:].sum(0)
        zll = cord["z_ll_sum"][win.i0:].sum(0)
        tz, sz = _theta_s(zll, zcnt, (zcnt >= 10) & (zc_o < self.gap))
        self._json["order_vs_z"] = {"z_m": _list(zc_o), "S": _list(sz), "theta_deg": _list(tz), "grain_samples": _list(zcnt)}
        return self

    def to_json(self) -> dict:
        return self._json

    def headline(self) -> dict:
        return self._head


class CouetteStrain:
    """The strain reached (nominal 2 V t_eff / h and measured gamma_dot t_eff) and the window's
    strain span (results.json "strain"; the span also under steady_window)."""

    key = "strain"

    def __init__(self, run: CouetteRun, profile: VelocityProfile):
        self.run, self.profile = run, profile
        self._json: dict | None = None

    def compute(self) -> "CouetteStrain":
        run, win, n, t_rows = self.run, self.run.win, self.run.n, self.run.t_rows
        b_c = self.profile.shear_rate
        self.span = span = float(run.rows["strain"][-1] - run.rows["strain"][win.i0]) if n else math.nan
        t_drive = float(run.attrs.get("drive_start_s", 0.0))
        ramp = float(_scene_get(run.scene, "drive.ramp", 0.0) or 0.0)
        t_eff = max(float(t_rows[-1]) - t_drive - 0.5 * ramp, 0.0) if n else math.nan
        self._json = {
            "nominal_reached": _q(2 * run.V * t_eff / run.h_nom, None, "1", definition="2 V t_eff / h_nom"),
            "measured_reached": _q(b_c * t_eff, None, "1", definition="gamma_dot (central fit) x t_eff"),
            "window_span_nominal": _q(span, None, "1"),
            "window_span_measured": _q(b_c * float(t_rows[-1] - t_rows[win.i0]) if n else math.nan, None, "1",
                                       definition="gamma_dot (central fit) x the window's duration"),
        }
        return self

    def to_json(self) -> dict:
        return self._json


def analyze_couette(run_dir: str | Path, *, plots: bool = True, steady_fraction: float | None = None, write: bool = True) -> dict:
    """results.json of a Couette run from its measurements (VelocityProfile, WallStress,
    GapOrder, CouetteStrain); writes RUN_DIR/results.json and RUN_DIR/plots/*.png."""
    run = CouetteRun(run_dir, steady_fraction)
    scene, attrs, summary, path = run.scene, run.attrs, run.summary, run.path
    res: dict = {
        "run": {
            "path": str(path), "scene": scene.get("name"), "cell": "couette",
            "shape": _scene_get(scene, "particles.shape"), "aspect_ratio": _scene_get(scene, "particles.aspect_ratio") or 1.0,
            "diameter_m": run.d, "density_kg_m3": run.rho, "pressure_Pa": run.P, "wall_speed_m_s": run.V, "nominal_gap_m": run.h_nom,
            "box_m": [float(attrs["box_length"]), float(attrs["box_width"])], "central_fraction": run.central,
            "grains": summary.get("free_grains"),
        },
        "steady_window": run.win.describe(run.t_rows),
    }
    out: dict = {}
    prof = VelocityProfile(run).compute()
    res["profile"] = prof.to_json()
    out.update(prof.headline())
    walls = WallStress(run, prof).compute()
    out.update(walls.headline())
    res["stress"] = walls.to_json()
    order = GapOrder(run, prof.gap).compute()
    if order.measured:
        out.update(order.headline())
        res["order_vs_strain"] = order.to_json()["order_vs_strain"]
        if order.drift is not None:
            res["steady_window"]["drift"] = order.drift
        res["order_vs_z"] = order.to_json()["order_vs_z"]
    strain = CouetteStrain(run, prof).compute()
    res["steady_window"]["strain_span_nominal"] = strain.span
    res["strain"] = strain.to_json()
    span = strain.span
    if np.isfinite(span) and span < 2.0:
        res["steady_window"]["warning"] = f"the steady window spans a nominal strain of only {span:.3g}: block errors underestimate the uncertainty"
    res["couette"] = out
    s = summary
    res["cost"] = {"wall_s": _q(s.get("wall_s"), None, "s"), "sphere_steps": _q(s.get("sphere_steps"), None, "1"),
                   "device": s.get("device"), "scene": s.get("scene", scene.get("name"))}
    res["device"] = res["cost"]["device"]
    res["scene"] = res["cost"]["scene"]
    res = _clean(json.loads(json.dumps(res, default=_json_default)))
    if plots:
        res["plots"] = plot_couette(res, run.series, path / "plots")
    if write:
        (path / "results.json").write_text(json.dumps(res, indent=1, default=_json_default))
    return res


def plot_couette(res: dict, series: dict, out: Path) -> dict:
    from ..plots import _fig

    out.mkdir(parents=True, exist_ok=True)
    files = {}
    pr = res.get("profile") or {}
    V = res["run"]["wall_speed_m_s"]
    d = res["run"]["diameter_m"]
    if pr.get("z_m"):
        fig, ax = _fig(5.2, 4.2)
        a = ax[0, 0]
        z = np.array(pr["z_m"], float) / d
        v = np.array([np.nan if x is None else x for x in pr["vx_m_s"]], float) / V
        e = np.array([np.nan if x is None else x for x in pr["vx_error_m_s"]], float) / V
        a.errorbar(v, z, xerr=e, fmt="o", ms=3, label="grains (steady window)")
        fc = pr["fit_central"]
        zz = np.linspace(0, pr["mean_gap_m"], 50)
        a.plot((fc["intercept_m_s"] + fc["shear_rate_per_s"] * zz) / V, zz / d, "-", label=f"linear fit, central {res['run']['central_fraction']:g} (R2 {fc['R2']:.3f})")
        g = pr["mean_gap_m"]
        cf = res["run"]["central_fraction"]
        a.axhspan(0.5 * (1 - cf) * g / d, 0.5 * (1 + cf) * g / d, color="0.9", zorder=0)
        a.set_xlabel("v_x / V")
        a.set_ylabel("z / d (from the bottom plate's surface)")
        a.set_title(res["run"]["scene"])
        a.legend(fontsize=7)
        p = out / "velocity_profile.png"
        fig.savefig(p, dpi=110)
        files["velocity_profile"] = str(p)
    ov = res.get("order_vs_strain")
    if ov:
        fig, ax = _fig(6.4, 4.6, 2, 1)
        st = np.array(ov["strain_nominal"], float)
        ax[0, 0].plot(st, np.array([np.nan if x is None else x for x in ov["theta_deg"]], float), ".", ms=3)
        ax[0, 0].set_ylabel("theta (deg), central part")
        ax[1, 0].plot(st, np.array([np.nan if x is None else x for x in ov["S"]], float), ".", ms=3)
        ax[1, 0].set_ylabel("S")
        ax[1, 0].set_xlabel("nominal strain 2 V t / h")
        sw = res["steady_window"]
        if "t_start_s" in sw:
            i0 = sw["first_sample"]
            for a in ax[:, 0]:
                a.axvline(st[i0], color="0.5", ls="--", lw=0.8)
        p = out / "order_vs_strain.png"
        fig.savefig(p, dpi=110)
        files["order_vs_strain"] = str(p)
    if "normal_stress_top" in series:
        fig, ax = _fig(6.4, 4.6, 2, 1)
        ph = series["phase"] >= 1
        t = series["time"][ph]
        for k in ("normal_stress_top", "normal_stress_bottom", "shear_stress_top", "shear_stress_bottom"):
            ax[0, 0].plot(t, series[k][ph], lw=0.7, label=k)
        ax[0, 0].axhline(res["run"]["pressure_Pa"], color="k", lw=0.8, ls="--", label="target P")
        ax[0, 0].set_ylabel("stress (Pa)")
        ax[0, 0].legend(fontsize=6, ncol=2)
        ax[1, 0].plot(t, series["gap"][ph] / d, lw=0.8)
        ax[1, 0].set_ylabel("gap / d")
        ax[1, 0].set_xlabel("time (s)")
        p = out / "walls.png"
        fig.savefig(p, dpi=110)
        files["walls"] = str(p)
    return files


def _v(q, key="value"):
    return q.get(key) if isinstance(q, dict) else None


def row_of(res: dict) -> dict:
    """One table row (sweep and campaign reports) from a Couette run's results.json."""
    c = res.get("couette", {})
    sw = res.get("steady_window", {})
    st = res.get("strain", {})
    return {
        "scene": res.get("scene"), "aspect_ratio": res["run"].get("aspect_ratio"), "grains": res["run"].get("grains"),
        "theta_av_deg": _v(c.get("theta_av_deg")), "theta_av_err": _v(c.get("theta_av_deg"), "error"),
        "S": _v(c.get("S")), "S_err": _v(c.get("S"), "error"), "D": _v(c.get("D")), "D_err": _v(c.get("D"), "error"),
        "inertial_number": _v(c.get("inertial_number")), "inertial_number_err": _v(c.get("inertial_number"), "error"),
        "inertial_number_nominal": _v(c.get("inertial_number_nominal")),
        "mu_wall": _v(c.get("mu_wall")), "mu_wall_err": _v(c.get("mu_wall"), "error"),
        "shear_rate_per_s": _v(c.get("shear_rate_per_s")), "shear_rate_over_nominal": _v(c.get("shear_rate_over_nominal")),
        "profile_R2_central": _v(c.get("profile_R2_central")), "pressure_deviation_top": _v(c.get("pressure_deviation_top")),
        "strain_nominal_reached": _v(st.get("nominal_reached")), "strain_measured_reached": _v(st.get("measured_reached")),
        "window_strain_span": sw.get("strain_span_nominal"), "window_strain_span_measured": _v(st.get("window_span_measured")),
        "steady_drift_test": (sw.get("drift") or {}).get("steady"),
        "drift_theta_deg": _v((sw.get("drift") or {}).get("theta_second_minus_first_deg")),
        "drift_theta_err": _v((sw.get("drift") or {}).get("theta_second_minus_first_deg"), "error"),
        "drift_S": _v((sw.get("drift") or {}).get("S_second_minus_first")),
        "drift_S_err": _v((sw.get("drift") or {}).get("S_second_minus_first"), "error"),
        "wall_s": _v(res.get("cost", {}).get("wall_s")), "sphere_steps": _v(res.get("cost", {}).get("sphere_steps")),
        "device": res.get("device"),
    }
