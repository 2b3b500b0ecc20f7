"""`splitcell paper RUN_DIRS... --out docs/paper`: the paper's figure set and its claims table.

Reads finished runs of the split-bottom cell through their results.json (plus summary.json for
the cost record and campaign_run.json where a campaign wrote one), never the HDF5 files, and
writes into OUT:

- the figures (PNG, matplotlib Agg): theta_av and S against the band shear rate and the inertial
  number per sample and rotation rate (rate independence, qualified bands only), theta_av against
  L/d, theta_av against S, the orientation transient from the isotropic start, the torque excess
  over the mustard reference, gamma_trans against L/d with the paper's 0.4 (L/d - 1), M_max/M_inf;
- claims.json and the claims table (README.md): each statement of the paper with our value, its
  error, the paper's value, the statistical rule and its verdict (agree / disagree / not measured);
- bands.json: which radial bands qualify for the rate figures (their own strain in the steady
  window against k alignment strains) and what the slow ones would cost;
- budget.json: the wall time each figure point would need for +-0.5 deg in theta_av (error_curve's numbers).

Seeds of one point (same sample, same Omega) are combined with transient.ensemble_value: the
mean over the N seeds (N stated), its error the larger of the standard error over the seeds and
the runs' mean own error / sqrt(N); one seed keeps its run's own error.

results.json is read through a small adapter (`_q`, `KEYS`) that takes the current keys and the
names the analysis is expected to add (inertia-corrected torque, M_inf plateau, measured M_max,
autocorrelation errors, surface_optical / bulk_xray layer labels); KEYS lists every path read.
docs/paper.md describes the rules.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml
from scipy.stats import chi2, norm
from scipy.stats import t as student_t
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .runfolder import run_scene
from .transient import alignment_from_transient, ensemble_curve, ensemble_value, plateau_noise

# ----------------------------------------------------------------------------- constants

K_ALIGN = 3.0  # a band qualifies once its own steady-window strain >= K_ALIGN alignment strains
NEIGHBOUR_STRAIN = 1.0  # strain per neighbour passed: relative displacement d between layers d apart
TARGET_DEG = 0.5  # the theta_av error the time budget aims for (deg)
SIGMAS = 2.0  # agreement: within SIGMAS combined standard errors
P_TREND = 0.05  # a trend is detected when its one-sided p-value is below this
NO_SCATTER = "one seed per variant: no verdict"  # a check whose variants have one seed each (pooled dof 0)
MIN_RATE_DECADES = 1.0  # a rate-independence test over fewer decades of rate (the bands' shear rate; Omega across runs) has no verdict (the paper: three of shear rate)
INCONCLUSIVE = "inconclusive"
DPI = 110

# The paper's statements (Borzsonyi et al.). "About" values carry a reading uncertainty of one
# unit in their last stated digit (the paper gives no error): 1.5 -> 0.1, 0.09 -> 0.01, 0.4 -> 0.1.
PAPER = {
    "D_bulk": (0.09, 0.01),
    "D_surface": (0.03, 0.01),
    "M_max_over_M_inf": (1.5, 0.1),
    "gamma_trans_slope": (0.4, 0.1),  # gamma_trans = 0.4 (L/d - 1), rice
    "equilibrium_neighbours": (3.5, 0.5),  # "approximately three to four neighbors"
}

# Every path read from results.json / summary.json, first match wins (documented in docs/paper.md).
KEYS = {
    "omega": ["run.omega_rad_s"],
    "shape": ["run.shape"],
    "aspect_ratio": ["run.aspect_ratio"],
    "diameter": ["run.diameter_m"],
    # three layers: the surface layer's order tensor (every grain, like the X-ray surface region), the
    # bulk layer (like the X-ray bulk), the surface tracers' optical measurement (like the camera)
    "surface": ["surface"],
    "bulk": ["orientation.bulk_xray", "bulk"],
    "optical": ["orientation.surface_optical"],
    "layer.theta": ["theta_av_deg"],
    "layer.S": ["S", "S_tracers"],
    "layer.D": ["D"],
    "tau": ["tau_int.strain", "tau_strain", "tau_int_strain"],
    "bands": ["bands.bands"],
    "band.gamma_dot": ["gamma_dot_per_s"],
    "band.I": ["I"],
    "band.theta": ["tracers.theta_av_deg", "theta_av_deg", "order.theta_av_deg"],
    "band.S": ["tracers.S", "S", "order.S"],
    "steady.t0": ["steady_window.t_start_s"],
    "steady.t1": ["steady_window.t_end_s"],
    "steady.strain": ["steady_window.strain_span"],
    "alignment_strain": ["orientation_evolution.alignment_strain", "orientation_evolution.gamma_align",
                         "orientation.alignment_strain"],
    "gamma_trans": ["torque.fit.gamma_trans", "torque.gamma_trans"],
    "M_max_over_M_inf": ["torque.M_max_over_M_inf"],  # the fitted M~_max of the paper's exponential (headline curve)
    "M_max_measured": ["torque.M_max_measured"],  # 1 + the largest running mean of the excess
    "M_inf": ["torque.M_inf_Nm", "torque.M_inf_corrected_Nm"],
    "torque.curve": ["torque.curve"],
    "torque.M": ["M_tilde_corrected", "M_tilde"],
    "torque.ref": ["reference_M_tilde_corrected", "reference_M_tilde"],
    "oe": ["orientation_evolution"],
    "wall_s": ["summary:wall_s", "cost.wall_s"],
    "steps": ["summary:steps"],
    "dt_s": ["summary:dt_s"],
    "device": ["summary:device", "cost.device", "device"],
    "time_to_result": ["summary:timings_s.total_s"],  # the whole run: setup, preparation, drive, analysis (Run.time_to_result)
    "max_overlap": ["summary:max_overlap_ratio"],
    # the torque plateau (M_inf's window): rows and the strain per row, its autocorrelation strain
    "M_inf.tau": ["torque.tau_int.strain"],
    "M_inf.rows": ["torque.samples.plateau_rows"],
    "M_inf.strain_per_row": ["torque.tau_int.strain.strain_per_row"],
}

MATERIAL = {"rice": "rice", "cylinder": "cylinders", "peg": "pegs", "sphere": "spheres"}
COLOURS = {"rice": "tab:blue", "cylinders": "tab:red", "pegs": "tab:green", "spheres": "tab:gray"}
OMEGA_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
LAYERS = ("optical", "surface", "bulk")
LAYER_MARK = {"optical": "^", "surface": "o", "bulk": "s"}


class PaperError(Exception):
    """A bad input (no run folders, unreadable results.json): one line, exit status 2."""


# ----------------------------------------------------------------------------- the adapter


def _get(node: Any, path: str) -> Any:
    for part in path.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _q(node: Any, paths: list[str] | str) -> tuple[float | None, float | None]:
    """(value, error) of the first path holding a finite value: a {value, error} mapping or a number."""
    for p in [paths] if isinstance(paths, str) else paths:
        x = _get(node, p)
        if isinstance(x, dict):
            v = _num(x.get("value"))
            if v is not None:
                return v, _num(x.get("error"))
        elif _num(x) is not None and not isinstance(x, bool):
            return _num(x), None
    return None, None


def _first(node: Any, paths: list[str]) -> Any:
    for p in paths:
        x = _get(node, p)
        if x is not None:
            return x
    return None


@dataclass
class Run:
    """One finished run as the figures need it (results.json read through KEYS)."""

    dir: Path
    id: str
    res: dict
    summ: dict
    info: dict
    shape: str
    material: str
    aspect: float | None
    omega: float | None
    seed: Any
    scene: dict = field(default_factory=dict)  # scene.yaml (a campaign's resolved scene) or scene_as_run.yaml

    @property
    def sample(self) -> str:
        return f"{self.material} L/d {self.aspect:g}" if self.aspect is not None else self.material

    def value(self, key: str) -> tuple[float | None, float | None]:
        paths = KEYS[key]
        for p in paths:
            if p.startswith("summary:"):
                v = _num(_get(self.summ, p.split(":", 1)[1]))
                if v is not None:
                    return v, None
            else:
                v, e = _q(self.res, p)
                if v is not None:
                    return v, e
        return None, None

    def layer(self, name: str) -> dict | None:
        return _first(self.res, KEYS[name])

    def layer_value(self, name: str, what: str) -> tuple[float | None, float | None]:
        lay = self.layer(name)
        return _q(lay, KEYS[f"layer.{what}"]) if isinstance(lay, dict) else (None, None)

    def tau(self, name: str, what: str) -> float | None:
        lay = self.layer(name)
        q = _get(lay, KEYS[f"layer.{what}"][0]) if isinstance(lay, dict) else None
        return _tau_value(_first(q, KEYS["tau"])) if isinstance(q, dict) else None

    @property
    def torque_subtracted(self) -> bool:
        """The torque transient was fitted after subtracting the reference (mustard) curve."""
        return _torque_excess(self) is not None or _get(self.res, "torque.reference_M_inf_Nm") is not None

    @property
    def steady_time(self) -> float | None:
        t0, t1 = self.value("steady.t0")[0], self.value("steady.t1")[0]
        return t1 - t0 if t0 is not None and t1 is not None and t1 > t0 else None

    @property
    def wall_per_sim_s(self) -> float | None:
        """Wall seconds per simulated second of the drive (the run's cost record)."""
        wall, steps, dt = self.value("wall_s")[0], self.value("steps")[0], self.value("dt_s")[0]
        if wall is None or not steps or not dt:
            return None
        return wall / steps / dt

    @property
    def time_to_result(self) -> tuple[float | None, str]:
        """Wall seconds of the whole run and where they come from: summary timings_s.total_s, but
        never less than wall_s (the loop alone: a run resumed by an older splitcell counted only
        its last invocation in total_s), else wall_s."""
        total, wall = self.value("time_to_result")[0], self.value("wall_s")[0]
        if total is None:
            return wall, "summary wall_s (the loop only)"
        if wall is not None and wall > total:
            return wall, "summary wall_s (the loop only; more than timings_s.total_s, which counts only the last invocation of a resumed run)"
        return total, "summary timings_s.total_s"

    @property
    def device(self) -> str:
        d = _first({"s": self.summ, "r": self.res}, ["s.device", "r.cost.device", "r.device"])
        return str(d) if d else "unknown device"


def _tau_value(x: Any) -> float | None:
    """An autocorrelation strain: a number or a {value, error} mapping (results.json's tau_int.strain)."""
    return _num(x.get("value")) if isinstance(x, dict) else _num(x)


def load_run(d: Path) -> Run:
    d = Path(d)
    try:
        res = json.loads((d / "results.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PaperError(f"{d / 'results.json'}: cannot be read ({exc}); rerun `splitcell analyze {d}`") from None
    summ = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else {}
    info = json.loads((d / "campaign_run.json").read_text()) if (d / "campaign_run.json").is_file() else {}
    try:  # the folder's scene files only (this module reads no HDF5)
        scene = run_scene(d, h5=False) or {}
    except (OSError, yaml.YAMLError):
        scene = {}
    ov = info.get("overrides") or {}
    shape = _get(res, "run.shape") or _get(scene, "particles.shape") or "sphere"
    aspect = _num(_get(res, "run.aspect_ratio")) or _num(_get(scene, "particles.aspect_ratio"))
    if shape == "sphere":
        aspect = 1.0
    omega = _num(_get(res, "run.omega_rad_s")) or _num(ov.get("drive.omega")) or _num(_get(scene, "drive.omega"))
    seed = ov.get("fill.seed", _get(scene, "fill.seed"))
    return Run(d, info.get("id") or d.name, res, summ, info, str(shape), MATERIAL.get(str(shape), str(shape)), aspect,
               omega, seed, scene if isinstance(scene, dict) else {})


def find_runs(paths: list[str | Path]) -> list[Run]:
    """Run folders (holding results.json) given directly or one or two levels below the paths
    (a campaign's out: folder, docs/examples/<set>/); split-bottom runs only (results with bands
    or a surface layer)."""
    dirs: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise PaperError(f"{p}: no such folder; give run folders or a campaign's out: folder (runs/paper_figures)")
        if (p / "results.json").is_file():
            dirs.append(p)
            continue
        found = sorted({f.parent for f in list(p.glob("*/results.json")) + list(p.glob("*/*/results.json"))})
        dirs += [f for f in found if "report" not in f.relative_to(p).parts]  # a campaign's report/ folder is no run
    if not dirs:
        raise PaperError(f"no results.json under {', '.join(map(str, paths))}: run `splitcell analyze RUN` first")
    runs = [load_run(d) for d in dict.fromkeys(dirs)]
    runs = [r for r in runs if _get(r.res, "bands") is not None or r.layer("surface") is not None or _get(r.res, "torque")]
    if not runs:
        raise PaperError("none of the runs is a split-bottom run (no bands, layers or torque in results.json)")
    return runs


# ----------------------------------------------------------------------------- combining seeds


@dataclass
class Value:
    """A figure point's value: mean +- error over N runs (seeds), with how the error was made."""

    value: float | None
    error: float | None
    n: int
    method: str = ""

    def as_dict(self) -> dict:
        return {"value": self.value, "error": self.error, "n_runs": self.n, "method": self.method}

    def text(self, fmt: str = ".3g") -> str:
        if self.value is None:
            return "not measured"
        e = f" +- {self.error:{fmt}}" if self.error is not None else " (no error)"
        return f"{self.value:{fmt}}{e} (N = {self.n})"


def combine(pairs: list[tuple[float | None, float | None]]) -> Value:
    """Seeds of one point: the mean over N >= 2 seeds (ensemble_value), its error the larger of
    the standard error over the seeds and the runs' mean own error / sqrt(N) (two or three seeds
    that agree by chance would otherwise give a tiny error, then taken as a known sigma in the z
    and chi2 tests); one seed keeps its run's own error. An own error that is not finite and > 0 counts
    as none (an exact 0 too: a measured quantity has no exact error)."""
    # an own error that is not a finite positive number (a damaged or hand-edited record) counts as none
    pairs = [(v, e if e is not None and math.isfinite(e) and e > 0 else None) for v, e in pairs if v is not None]
    if not pairs:
        return Value(None, None, 0, "no run has the value")
    if len(pairs) == 1:
        return Value(pairs[0][0], pairs[0][1], 1, "one run: its own error")
    ev = ensemble_value([v for v, _ in pairs])
    own = [e for _, e in pairs if e is not None]
    own_se = float(np.mean(own)) / math.sqrt(ev.n) if own else None
    if own_se is not None and own_se > ev.se:
        return Value(ev.mean, own_se, ev.n, f"mean over N = {ev.n} seeds +- the runs' mean own error / sqrt(N) "
                     "(larger than the seed standard error)")
    return Value(ev.mean, ev.se, ev.n, f"mean +- standard error over N = {ev.n} seeds"
                 + ("" if own else " (the runs carry no own error)"))


def group(runs: list[Run]) -> dict[tuple, list[Run]]:
    """(material, L/d, Omega) -> the runs (seeds) of that point."""
    out: dict[tuple, list[Run]] = {}
    for r in runs:
        out.setdefault((r.material, r.aspect, None if r.omega is None else round(r.omega, 4)), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0, kv[0][2] or 0)))


def point_table(runs: list[Run]) -> list[dict]:
    """One row per (sample, Omega): surface and bulk theta_av, S, D, torque quantities, seed-combined."""
    rows = []
    for (mat, ar, om), rs in group(runs).items():
        row: dict[str, Any] = {"material": mat, "aspect_ratio": ar, "omega_rad_s": om, "runs": [r.id for r in rs],
                               "seeds": [r.seed for r in rs], "devices": sorted({r.device for r in rs})}
        seeds = [r.seed for r in rs if r.seed is not None]
        if len(seeds) != len(set(seeds)):
            row["warning"] = (f"two runs with the same seed ({', '.join(r.id for r in rs)}): runs of two protocols or "
                              "copies of one run are being combined; give one set of run folders")
        for layer in LAYERS:
            for what in ("theta", "S", "D"):
                row[f"{layer}_{what}"] = combine([r.layer_value(layer, what) for r in rs]).as_dict()
        row["M_inf"] = combine([r.value("M_inf") for r in rs]).as_dict()
        sub = [r for r in rs if r.torque_subtracted]  # the paper's gamma_trans and M_max are after the mustard subtraction
        for key in ("gamma_trans", "M_max_over_M_inf", "M_max_measured"):
            row[key] = combine([r.value(key) for r in sub]).as_dict()
            if len(sub) < len(rs):
                row[key]["method"] += f"; {len(rs) - len(sub)} run(s) without the mustard subtraction left out"
        rows.append(row)
    return rows


def _V(d: dict | None) -> Value:
    d = d or {}
    return Value(d.get("value"), d.get("error"), d.get("n_runs", 0), d.get("method", ""))


# ----------------------------------------------------------------------------- statistics


def weighted_slope(x, y, err) -> tuple[float, float] | None:
    """Weighted least-squares slope of y(x) and its error from the given errors (None when fewer
    than two distinct x or a missing error)."""
    x, y, e = (np.asarray(a, float) for a in (x, y, err))
    if len(x) < 2 or len(np.unique(x)) < 2 or not np.all(np.isfinite(e)) or np.any(e <= 0):
        return None
    w = 1 / e**2
    xm = np.sum(w * x) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    slope = np.sum(w * (x - xm) * y) / sxx
    return float(slope), float(1 / math.sqrt(sxx))


def trend_test(x, y, err, sign: int) -> dict | None:
    """One-sided test of a trend of the given sign (+1 rising, -1 falling): z = slope / error,
    p = P(z' >= z) under no trend (normal, errors taken as known)."""
    s = weighted_slope(x, y, err)
    if s is None:
        return None
    z = sign * s[0] / s[1]
    return {"slope": s[0], "slope_error": s[1], "z": z, "p": float(norm.sf(z))}


def constancy_test(y, err) -> dict | None:
    """chi2 of the values about their weighted mean, n - 1 degrees of freedom, and its p-value."""
    y, e = np.asarray(y, float), np.asarray(err, float)
    if len(y) < 2 or not np.all(np.isfinite(e)) or np.any(e <= 0):
        return None
    w = 1 / e**2
    m = np.sum(w * y) / np.sum(w)
    c2 = float(np.sum(w * (y - m) ** 2))
    return {"chi2": c2, "dof": len(y) - 1, "p": float(chi2.sf(c2, len(y) - 1)), "mean": float(m),
            "spread": float(np.max(y) - np.min(y))}


def _measured(v: Value) -> bool:
    """A value the z, chi2 and slope tests can take: a finite value with a finite error > 0 (a
    negative, NaN or zero error, or an error without a value, is left out of the test)."""
    return _num(v.value) is not None and _num(v.error) is not None and v.error > 0


def _distinct_rates(rates) -> int:
    """How many distinct |rate| (the sense of rotation is not a rate: +-Omega count once)."""
    return len({abs(float(x)) for x in rates})


def _slope_not_excluded(x, vs: list[Value], what: str, unit: str) -> str:
    """min_span_rule's `excluded` text of a rate-independence row: 2 x the error of the weighted slope
    of the values against x (log10 rate) is not excluded."""
    s = weighted_slope(x, [v.value for v in vs], [v.error for v in vs])
    return f"{what} of {2 * s[1]:.2g} {unit}" if s is not None else f"{what} with the rate (no slope: fewer than two distinct rates)"


def min_span_rule(row: dict, span: float, *, spanned: str, rate: str, excluded: str | Callable[[], str], needed: str) -> dict:
    """The rate-independence claims' minimum lever arm (MIN_RATE_DECADES), one rule for every such row:
    a difference not detected ("agree") over fewer than MIN_RATE_DECADES decades of rate becomes
    INCONCLUSIVE with a note giving the span (`spanned`: what spans it; `rate`: the rate whose decades
    it counts), what is not excluded (`excluded`, a text or a function giving it, called only for the
    note) and what is `needed`; a detected difference ("disagree") stands,
    however short the span.
    The span goes into the row's statistic (span_decades). Returns the row."""
    row["statistic"]["span_decades"] = span
    if span < MIN_RATE_DECADES and row["verdict"] == "agree":
        row["verdict"] = INCONCLUSIVE
        excluded = excluded() if callable(excluded) else excluded
        row["note"] = f"{spanned} span {span:.2g} decades of {rate} (< {MIN_RATE_DECADES:g}): {excluded} is not excluded; {needed}"
    return row


def z_compare(ours: Value, paper: tuple[float, float]) -> dict | None:
    if ours.value is None or ours.error is None:
        return None
    comb = math.hypot(ours.error, paper[1])
    return {"z": (ours.value - paper[0]) / comb, "combined_sigma": comb}


# ----------------------------------------------------------------------------- band qualification


def alignment_strain(run: Run, neighbour_strain: float = NEIGHBOUR_STRAIN) -> tuple[float, str]:
    """The strain over which the orientation forgets its isotropic start, and where it comes from
    (docs/paper.md), first that applies:

    1. orientation_evolution.alignment_strain of results.json (transient.fit_alignment, written by
       the analysis), or, for a results.json from before it, the same fit of its
       orientation_evolution S bins (transient.alignment_from_transient);
    2. where that fit bounds gamma_align without resolving it, the bound: the first bin's end
       strain when S is at its plateau from the first bin (an upper bound: qualification is
       stricter than needed, never laxer) or the strain covered when S still relaxes at the end
       (a lower bound: nothing of such a run is steady);
    3. runs with no orientation transient (no S bins; spheres), or one on the nominal strain axis:
       the torque gamma_trans of a non-sphere run after the mustard subtraction, unless that too is
       on the nominal axis (torque.strain);
    4. one neighbour passed (neighbour_strain), with the reason the above did not apply.

    The bands' steady strains are local (|gamma_dot_band| x window). A transient on the nominal
    axis (orientation_evolution.strain "nominal": |Omega| R_p t_eff / H, written where the surface
    erf fit failed) is not used, its bounds neither: local / nominal = gamma_dot_max H / (|Omega| R_p)
    needs the fitted gamma_dot_max that such a run lacks, and its zone (|r - R_p| < d) is not the
    shear zone's centre, so no conversion is exact."""
    oe = _first(run.res, KEYS["oe"])
    rec = _first(run.res, KEYS["alignment_strain"])
    strain = f", {oe['strain']} strain" if isinstance(oe, dict) and isinstance(oe.get("strain"), str) else ""
    has_transient = isinstance(rec, dict) or _num(rec) is not None or _has_s_bins(oe)  # the fit runs once, below
    if has_transient and _nominal_axis(rec, oe):
        why = ("the orientation transient is on the nominal strain axis (orientation_evolution.strain: the shear-zone erf fit "
               "failed), not the bands' local strain, and no conversion is exact (it needs the fitted gamma_dot_max): its "
               "alignment strain and bounds are not used")
        return _torque_or_neighbour(run, neighbour_strain, why)
    if isinstance(rec, dict) or _num(rec) is not None:
        v, e = run.value("alignment_strain")
        if v is not None and v > 0:
            return v, f"measured: S relaxation fit {_pm(v, e)}{strain} (results.json)"
        q, where = (rec if isinstance(rec, dict) else {}), "results.json"
    else:
        fit = alignment_from_transient(oe) if has_transient else None  # here has_transient is: S bins
        q, where = (fit.record()[0] if fit is not None else None), "fitted here to results.json's S bins"
        if q is not None and q["value"] is not None and q["value"] > 0:
            return q["value"], f"measured: S relaxation fit {_pm(q['value'], q['error'])}{strain} ({where})"
    if q is not None:
        why = q.get("note") or "not measured"
        if _num(q.get("upper_bound")) is not None:
            return _num(q["upper_bound"]), f"upper bound from the S relaxation ({where}): {why}"
        if _num(q.get("lower_bound")) is not None:
            return _num(q["lower_bound"]), f"lower bound from the S relaxation ({where}): {why}"
        return neighbour_strain, f"one neighbour passed (strain {neighbour_strain:g}; S relaxation ({where}): {why})"
    return _torque_or_neighbour(run, neighbour_strain,
                                f"no orientation transient{': spheres' if run.material == 'spheres' else ''}")


def _has_s_bins(oe: Any) -> bool:
    """The orientation_evolution record has S bins (strain_edges and S): what
    transient.alignment_from_transient fits, tested without fitting."""
    return isinstance(oe, dict) and bool(oe.get("S")) and bool(oe.get("strain_edges"))


def _nominal_axis(*records: Any) -> bool:
    """A record (alignment_strain, orientation_evolution, torque) says its strain axis is the nominal one."""
    return any(isinstance(r, dict) and r.get("strain") == "nominal" for r in records)


def _torque_or_neighbour(run: Run, neighbour_strain: float, why: str) -> tuple[float, str]:
    """alignment_strain's steps 3 and 4: the run's torque gamma_trans (after the mustard subtraction,
    not spheres, on the local strain axis), else one neighbour passed; `why`: why the orientation
    transient gave nothing."""
    v, _ = run.value("gamma_trans")
    if v is not None and 0 < v < 50 and run.material != "spheres" and run.torque_subtracted:
        if not _nominal_axis(_get(run.res, "torque")):
            return v, f"torque gamma_trans of this run (after the mustard subtraction; {why})"
        why += "; the torque gamma_trans is on the nominal strain axis too (torque.strain)"
    return neighbour_strain, f"one neighbour passed (strain {neighbour_strain:g}, paper: equilibrium after 3-4; {why})"


def _pm(v: float, e: float | None, fmt: str = ".3g", err_fmt: str = ".2g") -> str:
    """'value +- error' in the given formats; ' (no error)' where there is none (Value.text's words)."""
    return f"{v:{fmt}} +- {e:{err_fmt}}" if e is not None else f"{v:{fmt}} (no error)"


def qualify_bands(run: Run, k: float = K_ALIGN, neighbour_strain: float = NEIGHBOUR_STRAIN) -> dict:
    """Each band's own strain in the steady window (its |shear rate| x window length) against
    k alignment strains; for the slow bands the extra strain, simulated time, steps and wall time."""
    g_align, source = alignment_strain(run, neighbour_strain)
    need = k * g_align
    T = run.steady_time
    dt = run.value("dt_s")[0]
    wall, steps = run.value("wall_s")[0], run.value("steps")[0]
    bands = _first(run.res, KEYS["bands"]) or []
    out = []
    for i, b in enumerate(bands):
        gd = _q(b, KEYS["band.gamma_dot"])[0]
        r = _q(b, "r_m")[0]
        strain = abs(gd) * T if gd is not None and T is not None else None
        row = {"band": i, "r_m": r, "gamma_dot_per_s": gd, "steady_strain": strain,
               "qualifies": strain is not None and strain >= need}
        if strain is not None and not row["qualifies"] and gd:
            extra = need - strain
            t_extra = extra / abs(gd)
            row["extra_strain"] = extra
            row["extra_sim_s"] = t_extra
            row["extra_steps"] = t_extra / dt if dt else None
            row["extra_wall_s"] = t_extra / dt * wall / steps if dt and wall and steps else None
        out.append(row)
    slow = [b for b in out if not b["qualifies"] and b.get("extra_wall_s") is not None]
    return {"run": run.id, "sample": run.sample, "omega_rad_s": run.omega, "k": k, "alignment_strain": g_align,
            "alignment_source": source, "required_strain": need, "steady_window_s": T, "bands": out,
            "qualifying": sum(b["qualifies"] for b in out), "of": len(out), "device": run.device,
            "extra_wall_s_all_bands": max((b["extra_wall_s"] for b in slow), default=0.0) if out else None,
            # an alignment strain that is only a lower bound makes every extra strain, time and wall a minimum
            "costs_are_lower_bounds": source.startswith("lower bound")}


# ----------------------------------------------------------------------------- error against run time


def time_budget(runs: list[Run], target: float = TARGET_DEG) -> list[dict]:
    """Per figure point and layer: the wall time needed for +-target deg in theta_av, the numbers
    of error_curve (the one cost model, error_vs_time.json's): with N seeds at error e_N each run's
    averaging window grows by f = (e_N/target)^2, raised to the window of MIN_WINDOW_TAU tau_int
    where that is longer (window_factor_used); the rest of each run's time to result (fill,
    settling, transient, analysis) is paid once per seed. The optical layer (not in
    error_vs_time.json) by the same model."""
    rows = []
    for (mat, ar, om), rs in group(runs).items():
        for layer in LAYERS:
            c = error_curve(rs, layer, "theta", target)
            val = _V(c["value"])
            if val.value is None:
                continue
            row = {"material": mat, "aspect_ratio": ar, "omega_rad_s": om, "layer": layer, "theta_av_deg": val.as_dict(),
                   "n_runs": val.n, "target_deg": target, "taus_strain": [p["tau_strain"] for p in c["runs"]]}
            # error ~ 1/sqrt(T) needs a window long against the autocorrelation strain: the shortest ratio
            ratios = [p["window_over_tau"] for p in c["runs"] if p["window_over_tau"]]
            row["window_over_tau_min"] = min(ratios) if ratios else None
            if c["status"] != "ok":
                row["status"] = c["status"]
                rows.append(row)
                continue
            t = c["target"]
            row.update({"status": "ok", "wall_s_now": c["wall_s_now"], "steady_wall_s_now": c["window_wall_s"],
                        "window_factor": t["window_factor"], "window_factor_used": t["window_factor_used"], "set_by": t["set_by"],
                        "wall_s_needed": t["wall_s"],
                        "steady_window_s_needed": float(np.mean([p["window_s"] for p in c["runs"]]) * t["window_factor_used"]),
                        "met": t["met"], "devices": c["devices"],
                        "time_to_result_sources": sorted({p["time_to_result_source"] for p in c["runs"]})})
            rows.append(row)
    return rows


# ----------------------------------------------------------------------------- checks of the cost-saving choices


# Runs that differ from a reference only in one of these keys are checks of that choice (campaigns/paper_checks.yaml).
CHECK_KEYS = {"run.dt_fraction": "dt", "material.youngs_modulus": "stiffness",
              "fill.compaction_dt_fraction": "compaction_dt"}
# the paper scenes' values (test_paper_checks checks them); None: the key is null (the compaction at the run's own dt)
CHECK_REFERENCE = {"run.dt_fraction": 0.1, "material.youngs_modulus": 5.0e6, "fill.compaction_dt_fraction": None}
CHECK_NULLABLE = ("fill.compaction_dt_fraction",)  # null (or absent: older scenes) is a value of its own, not missing
# fill.compaction_dt_fraction is the value the compaction uses (the preparation block, where it gives one,
# sets it; the fill key alone may too): its preparation copy is dropped with it from the comparison
CHECK_MIRRORS = ("preparation.compaction_dt_fraction",)
CHECK_WHAT = {"dt": "the time step (run.dt_fraction)", "stiffness": "the softened stiffness (material.youngs_modulus)",
              "compaction_dt": "the isotropic compaction's time step (fill.compaction_dt_fraction, set by preparation.compaction_dt_fraction)"}
CHECK_SIGMAS = 2.0  # a quantity is insensitive when |variant - reference| <= CHECK_SIGMAS combined standard errors
CHECK_IGNORED = ("name", "description", "assumptions", "device", "fill.seed")  # not compared (the seeds are combined)
MIN_WINDOW_TAU = 10.0  # error ~ 1/sqrt(window) is drawn solid from a window of this many autocorrelation strains
# (id, label, layer, what, unit): the quantities of the checks and of the error-against-time curves
CHECK_QUANTITIES = (("theta_surface", "surface theta_av", "surface", "theta", "deg"),
                    ("theta_bulk", "bulk theta_av", "bulk", "theta", "deg"),
                    ("S_surface", "surface S", "surface", "S", "1"),
                    ("S_bulk", "bulk S", "bulk", "S", "1"),
                    ("M_inf", "M_inf (torque plateau)", None, "M_inf", "N m"))


def _quantity(run: Run, layer: str | None, what: str) -> tuple[float | None, float | None]:
    return run.layer_value(layer, what) if layer else run.value(what)


def _drop(d: dict, path: str) -> None:
    parts = path.split(".")
    for p in parts[:-1]:
        d = d.get(p) if isinstance(d, dict) else None
        if d is None:
            return
    if isinstance(d, dict):
        d.pop(parts[-1], None)


def check_scene_key(scene: dict) -> str | None:
    """The run's scene without the checked keys and the ignored ones (name, seed, ...): two runs with
    the same key differ only in run.dt_fraction, material.youngs_modulus and the seed. None without a scene."""
    if not scene:
        return None
    s = copy.deepcopy(scene)
    for k in (*CHECK_IGNORED, *CHECK_KEYS, *CHECK_MIRRORS):
        _drop(s, k)
    return json.dumps(s, sort_keys=True, default=str)


def check_values(run: Run) -> tuple | None:
    """(run.dt_fraction, material.youngs_modulus, fill.compaction_dt_fraction) of the run's
    scene, None where one of the first two is missing; the compaction's is None where null or absent
    (the compaction at the run's own dt)."""
    vals = tuple(_num(_get(run.scene, k)) for k in CHECK_KEYS)
    return None if any(v is None for k, v in zip(CHECK_KEYS, vals) if k not in CHECK_NULLABLE) else vals


def _close(a: float | None, b: float | None) -> bool:
    return a is None and b is None or (a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9))


def _same(a: tuple, b: tuple) -> bool:
    return all(_close(x, y) for x, y in zip(a, b))


def _order(kv: tuple) -> tuple:
    return tuple(-math.inf if x is None else x for x in kv[0])  # null (the run's dt) first


@dataclass
class CheckGroup:
    """Runs of one scene that differ only in the checked keys (and the seed): variant -> runs."""

    runs: list[Run]
    variants: dict[tuple, list[Run]]
    reference: tuple | None  # the variant with the reference values, None where no run has them

    @property
    def sample(self) -> str:
        r = self.runs[0]
        return f"{r.sample}, {r.omega:g} rad/s" if r.omega is not None else r.sample


def find_checks(runs: list[Run], reference: dict | None = None) -> list[CheckGroup]:
    """Groups of runs with equal scenes apart from run.dt_fraction, material.youngs_modulus (and the
    seed, name, description, assumptions, device), with two or more distinct (dt_fraction, E); the
    reference variant is the one with `reference`'s values (default CHECK_REFERENCE, the paper scenes')."""
    ref = tuple(_num({**CHECK_REFERENCE, **(reference or {})}[k]) for k in CHECK_KEYS)
    by_key: dict[str, list[Run]] = {}
    for r in runs:
        key = check_scene_key(r.scene)
        if key is not None and check_values(r) is not None:
            by_key.setdefault(key, []).append(r)
    groups = []
    for rs in by_key.values():
        variants: dict[tuple, list[Run]] = {}
        for r in rs:
            v = check_values(r)
            k = next((k for k in variants if _same(k, v)), v)
            variants.setdefault(k, []).append(r)
        if len(variants) < 2:
            continue
        rk = next((k for k in variants if _same(k, ref)), None)
        groups.append(CheckGroup(rs, dict(sorted(variants.items(), key=_order)), rk))
    return groups


def split_checks(runs: list[Run], groups: list[CheckGroup]) -> tuple[list[Run], set[str]]:
    """(the runs of the figures, the folders of the runs used by the checks only). A check's variant runs
    never enter the figures; its reference runs do, unless their figure point (material, L/d, Omega)
    holds other runs too (the checks then ran with their own, shorter protocol: two protocols are not
    combined as seeds)."""
    out: set[str] = set()
    for g in groups:
        out |= {id(r) for k, rs in g.variants.items() if k != g.reference for r in rs}
    for g in groups:
        if g.reference is None:
            continue
        refs = g.variants[g.reference]
        pt = {(r.material, r.aspect, r.omega) for r in refs}
        mine = {id(r) for r in g.runs}
        if any((r.material, r.aspect, r.omega) in pt and id(r) not in mine and id(r) not in out for r in runs):
            out |= {id(r) for r in refs}
    return [r for r in runs if id(r) not in out], {str(r.dir) for r in runs if id(r) in out}


def _cost_row(r: Run) -> dict:
    dtf, E, cdt = check_values(r) or (None, None, None)
    return {"run": r.id, "seed": r.seed, "dt_fraction": dtf, "youngs_modulus_Pa": E, "compaction_dt_fraction": cdt,
            "dt_s": r.value("dt_s")[0],
            "steps": r.value("steps")[0], "wall_s": r.value("wall_s")[0], "time_to_result_s": r.time_to_result[0],
            "time_to_result_source": r.time_to_result[1],
            "wall_per_sim_s": r.wall_per_sim_s, "max_overlap_ratio": r.value("max_overlap")[0], "device": r.device}


def _variant_label(v: tuple) -> str:
    return f"dt_fraction {v[0]:g}, E {v[1] / 1e6:g} MPa" + (f", compaction dt_fraction {v[2]:g}" if v[2] is not None else "")


def _ref_text(v: float | None) -> str:
    return "null (the run's dt)" if v is None else f"{v:g}"


def pooled_means(sets: list[list[tuple[float | None, float | None]]], sigmas: float = CHECK_SIGMAS) -> tuple[list[Value], dict]:
    """The means of the variants of one check set (the reference among them) with errors from the seed
    variance pooled over all of them: s_p^2 = sum_i sum_j (x_ij - mean_i)^2 / dof, dof = sum_i (N_i - 1)
    (two seeds alone give 1 degree of freedom each: their own standard error is as likely a third as
    twice the true scatter). Each mean's error is max(s_p, its runs' mean own error) / sqrt(N_i). A
    difference of two means is judged against the Student-t quantile at dof for the two-sided tail of
    `sigmas` normal sigma (2: 4.55%): `threshold`; without seed scatter (every variant one seed, dof 0)
    the errors are the own errors alone and check_table judges nothing (NO_SCATTER; the own errors
    leave out the fill scatter; `threshold` is then `sigmas`, unused). Returns (one Value per set, {pooled_seed_sd, dof, threshold, alpha})."""
    clean = [[(float(v), _num(e)) for v, e in ps if _num(v) is not None] for ps in sets]
    dof = sum(len(c) - 1 for c in clean if c)
    ss = sum(float(np.sum((np.array([v for v, _ in c]) - np.mean([v for v, _ in c])) ** 2)) for c in clean if len(c) > 1)
    sd = math.sqrt(ss / dof) if dof else None
    alpha = float(2 * norm.sf(sigmas))
    pool = {"pooled_seed_sd": sd, "dof": dof, "alpha": alpha,
            "threshold": float(student_t.isf(alpha / 2, dof)) if dof else float(sigmas)}
    out = []
    for c in clean:
        if not c:
            out.append(Value(None, None, 0, "no run has the value"))
            continue
        n, mean = len(c), float(np.mean([v for v, _ in c]))
        own = [e for _, e in c if e is not None and e > 0]
        own_m = float(np.mean(own)) if own else None
        if sd is None and own_m is None:
            out.append(Value(mean, None, n, "no seed scatter and no own error"))
            continue
        by_sd = sd is not None and (own_m is None or sd >= own_m)
        err = (sd if by_sd else own_m) / math.sqrt(n)
        how = (f"the seed sd pooled over the check's {len(clean)} variants ({dof} dof)" if by_sd else
               "the runs' mean own error" + (f" (larger than the seed sd pooled over {dof} dof)" if sd is not None else " (one seed per variant: no seed scatter)"))
        out.append(Value(mean, err, n, f"mean over N = {n} seed(s) +- {how} / sqrt(N)"))
    return out, pool


def check_table(groups: list[CheckGroup], sigmas: float = CHECK_SIGMAS, reference: dict | None = None) -> list[dict]:
    """Per group: every variant against the reference, for surface and bulk theta_av, S and M_inf:
    value +- error of each (seeds combined with the seed variance pooled over the group's variants:
    pooled_means), the difference and its combined error, z, the Student-t threshold at the pooled dof
    for the two-sided tail of `sigmas` normal sigma, p and the verdict (insensitive when |z| <=
    threshold), and the cost of every run. `reference`: the values the groups
    were found with (find_checks; default CHECK_REFERENCE), named where no run has them."""
    ref_values = {**CHECK_REFERENCE, **(reference or {})}
    out = []
    keys = list(CHECK_KEYS)
    for g in groups:
        row: dict[str, Any] = {"sample": g.sample, "material": g.runs[0].material, "aspect_ratio": g.runs[0].aspect,
                               "omega_rad_s": g.runs[0].omega, "sigmas": sigmas,
                               "variants": [{"dt_fraction": k[0], "youngs_modulus_Pa": k[1], "compaction_dt_fraction": k[2],
                                             "runs": [r.id for r in rs]}
                                            for k, rs in g.variants.items()],
                               "costs": [_cost_row(r) for rs in g.variants.values() for r in rs], "comparisons": []}
        if g.reference is None:
            row["reference"] = None
            row["note"] = ("no run has the reference values (" + ", ".join(f"{k} = {_ref_text(ref_values[k])}" for k in keys)
                           + "): no comparison (give the reference with --check-reference KEY=VALUE)")
            out.append(row)
            continue
        ref_runs = g.variants[g.reference]
        pooled = {}  # quantity -> ({variant: Value}, pool): the seed variance of all the group's variants
        for qid, label, layer, what, unit in CHECK_QUANTITIES:
            vals, pool = pooled_means([[_quantity(r, layer, what) for r in rs] for rs in g.variants.values()], sigmas)
            pooled[qid] = (dict(zip(g.variants, vals)), pool)
        row["pooled"] = {qid: pool for qid, (_, pool) in pooled.items()}
        row["reference"] = {"dt_fraction": g.reference[0], "youngs_modulus_Pa": g.reference[1],
                            "compaction_dt_fraction": g.reference[2], "runs": [r.id for r in ref_runs],
                            "dirs": [str(r.dir) for r in ref_runs]}
        for v, rs in g.variants.items():
            if v == g.reference:
                continue
            diff_keys = [k for k, a, b in zip(keys, v, g.reference) if not _close(a, b)]
            check = " and ".join(CHECK_KEYS[k] for k in diff_keys)
            comp: dict[str, Any] = {"check": check, "keys": diff_keys, "variant": _variant_label(v), "reference": _variant_label(g.reference),
                                    "values": {k: v[keys.index(k)] for k in diff_keys},
                                    "reference_values": {k: g.reference[keys.index(k)] for k in diff_keys},
                                    "runs": [r.id for r in rs], "dirs": [str(r.dir) for r in rs], "quantities": {}}
            for qid, label, layer, what, unit in CHECK_QUANTITIES:
                vals, pool = pooled[qid]
                a, b = vals[g.reference], vals[v]
                q: dict[str, Any] = {"label": label, "unit": unit, "reference": a.as_dict(), "variant": b.as_dict()}
                if a.value is None or b.value is None:
                    q["verdict"] = NOT_MEASURED
                elif not a.error or not b.error:
                    q.update(difference=b.value - a.value, verdict="no error")
                else:
                    d, e, thr, dof = b.value - a.value, math.hypot(a.error, b.error), pool["threshold"], pool["dof"]
                    z = d / e
                    q.update(difference=d, error=e, z=z, dof=dof)
                    if not dof:  # no seed scatter: z on the own errors is listed, not judged (no threshold, p or bound)
                        q.update(threshold=None, p=None, bound=None, verdict=NO_SCATTER)
                    else:
                        q.update(threshold=thr, p=float(2 * student_t.sf(abs(z), dof)), bound=abs(d) + thr * e,
                                 verdict="two keys differ: no verdict" if len(diff_keys) > 1
                                 else ("insensitive" if abs(z) <= thr else "sensitive"))
                comp["quantities"][qid] = q
            row["comparisons"].append(comp)
        out.append(row)
    return out


def _check_claim(checks: list[dict], check: str, key: str, sigmas: float, reference: dict | None = None) -> dict:
    what = CHECK_WHAT[check]
    value = _num({**CHECK_REFERENCE, **(reference or {})}[key])
    whose = "the scenes'" if _close(value, CHECK_REFERENCE[key]) else "the reference (--check-reference)"
    row = _row(f"theta_insensitive_{check}", f"theta_av insensitive to {what}",
               f"- (a cost-saving choice of the simulation: {whose} {key} = {_ref_text(value)})",
               f"every surface and bulk theta_av difference of the seed means of a variant differing from the reference only in "
               f"{key}: abs(z) within the Student-t threshold at the seed dof pooled over the check's variants for a two-sided "
               f"{2 * norm.sf(sigmas):.2%} ({sigmas:g} normal sigma; errors max(pooled seed sd, mean own error) / sqrt(N)); with "
               f"n such differences a chance 'disagree' has probability at most 1 - {norm.cdf(sigmas) - norm.sf(sigmas):.3f}^n")
    row["rule"] = row["rule"].removesuffix(f" ({SEED_ERROR_RULE})")  # the checks pool the seed variance (pooled_means), not combine
    zs = []
    for g in checks:
        for c in g["comparisons"]:
            if c["check"] != check:
                continue
            for qid in ("theta_surface", "theta_bulk"):
                q = c["quantities"][qid]
                if q.get("z") is not None:
                    zs.append((q, c, qid))
    if not zs:
        return _missing(row, f"theta_av of runs differing from a reference only in {key} (campaigns/paper_checks.yaml)")
    judged = [t for t in zs if t[0].get("verdict") in ("insensitive", "sensitive")]
    unjudged = [t for t in zs if t not in judged]
    sensitive = [t for t in judged if t[0]["verdict"] == "sensitive"]
    q, c, qid = max(sensitive or judged or zs, key=lambda t: abs(t[0]["z"]))
    # run folders, not ids: an id (the campaign's run name) can repeat across campaigns' folders
    used = {d for g in checks for c_ in g["comparisons"] if c_["check"] == check for d in c_["dirs"] + g["reference"]["dirs"]}
    of = "judged " if judged else ""
    row.update(ours=q["difference"], ours_error=q["error"], n_runs=len(used),
               ours_label=(f"largest abs(z) of the {of}differences: {qid.replace('_', ' ')} ({c['variant']}) - ({c['reference']}), "
                           f"deg; {len(judged)} judged, {len(unjudged)} without a verdict"),
               statistic={"z": q["z"], "p": q.get("p"), "threshold": q.get("threshold"), "dof": q.get("dof"),
                          "comparisons": len(judged), "without_verdict": len(unjudged)},
               # agree only when every difference was judged and insensitive; one judged sensitive: disagree
               verdict="disagree" if sensitive else "agree" if judged and not unjudged else INCONCLUSIVE)
    if unjudged and not sensitive:
        where = sorted({t[1]["variant"] for t in unjudged})
        row["note"] = (f"{len(unjudged)} of {len(zs)} difference(s) without a verdict ({NO_SCATTER}: {'; '.join(where)}): one seed per variant gives no seed scatter to judge a difference by (the largest "
                       f"abs(z) on the own errors: {max(abs(t[0]['z']) for t in unjudged):.2f}). A run's own errors leave out the "
                       "fill-to-fill scatter (docs/paper.md, Checks: seed sd ~2x own errors in the plane shear ladders; the paper cell's surface "
                       "theta_av 1.5-9x), so a one-fill difference says nothing either way; needs two or more seeds of a variant "
                       "(campaigns/paper_checks.yaml runs two)")
    elif sensitive:
        row["note"] = (f"theta_av changes with {key} beyond the check's threshold (abs(z) {abs(q['z']):.2f} > {q['threshold']:.2f}): the scenes' choice shifts the result "
                       "(or the errors are underestimated); the figure set inherits the shift")
    return row


# ----------------------------------------------------------------------------- error against wall time


def _window(run: Run, layer: str | None) -> dict:
    """The averaging window of a quantity: the steady window for the layers, the torque plateau for
    M_inf (its rows x strain per row, in s through the steady window's strain rate)."""
    T = run.steady_time
    strain = run.value("steady.strain")[0]
    if layer is None:
        rows, spr = run.value("M_inf.rows")[0], run.value("M_inf.strain_per_row")[0]
        tau = _tau_value(_first(run.res, KEYS["M_inf.tau"]))
        if rows and spr and T and strain:
            g = rows * spr
            return {"window_s": g / (strain / T), "window_strain": g, "tau_strain": tau, "window": "torque plateau"}
        return {"window_s": T, "window_strain": strain, "tau_strain": tau, "window": "steady window (no plateau record)"}
    return {"window_s": T, "window_strain": strain, "tau_strain": None, "window": "steady window"}


def error_curve(runs: list[Run], layer: str | None, what: str, target: float | None = None) -> dict:
    """Error of a point (its runs' seeds combined) against the wall time to result when each run's
    window grows by a factor f: error(f) = e / sqrt(f) (valid once the window is long against the
    autocorrelation strain), wall(f) = sum over runs of (time to result - window x c) + f x window x c,
    c the run's wall seconds per simulated second. With target: f and the wall time for +-target."""
    val = combine([_quantity(r, layer, what) for r in runs])
    out: dict[str, Any] = {"value": val.as_dict(), "n_runs": val.n, "devices": sorted({r.device for r in runs})}
    per = []
    for r in runs:
        w = _window(r, layer)
        if layer is not None:
            w["tau_strain"] = r.tau(layer, what)
        total, source = r.time_to_result
        w.update(run=r.id, wall_per_sim_s=r.wall_per_sim_s, time_to_result_s=total, time_to_result_source=source, device=r.device)
        w["window_over_tau"] = w["window_strain"] / w["tau_strain"] if w["window_strain"] and w["tau_strain"] else None
        per.append(w)
    out["runs"] = per
    if val.value is None or not val.error or any(p["window_s"] is None or p["wall_per_sim_s"] is None or p["time_to_result_s"] is None for p in per):
        out["status"] = "no error, window or cost record"
        return out
    win_wall = sum(p["window_s"] * p["wall_per_sim_s"] for p in per)
    fixed = sum(p["time_to_result_s"] for p in per) - win_wall
    ratios = [p["window_over_tau"] for p in per if p["window_over_tau"]]
    f_valid = MIN_WINDOW_TAU / min(ratios) if len(ratios) == len(per) else None
    f_t = (val.error / target) ** 2 if target else None
    f_hi = max(100.0, 2 * (f_t or 0), 2 * (f_valid or 0))
    f_lo = min(0.25, 0.5 * (f_valid or 1.0))
    f = np.geomspace(f_lo, f_hi, 60)
    out.update(status="ok", error_now=val.error, wall_s_now=fixed + win_wall, fixed_wall_s=fixed, window_wall_s=win_wall,
               valid_from_factor=f_valid,
               curve={"window_factor": f.tolist(), "wall_s": (fixed + f * win_wall).tolist(), "error": (val.error / np.sqrt(f)).tolist()})
    if f_t is not None:  # a window shorter than MIN_WINDOW_TAU tau_int is not trusted: the cost is that of the longer one
        f_use = max(f_t, f_valid or 0.0)
        out["target"] = {"error": target, "window_factor": f_t, "window_factor_used": f_use, "wall_s": fixed + f_use * win_wall,
                         "met": val.error <= target, "set_by": "the target" if f_use == f_t else f"the window of {MIN_WINDOW_TAU:g} tau_int"}
    return out


def error_vs_time(fig_runs: list[Run], groups: list[CheckGroup], target: float = TARGET_DEG) -> list[dict]:
    """One series per figure point (seeds combined) and per check variant, each with a curve per quantity."""
    series = []
    in_checks = {id(r) for g in groups for r in g.runs}
    for (mat, ar, om), rs in group(fig_runs).items():
        if all(id(r) in in_checks for r in rs):  # a check's reference alone: drawn once, as that check's series
            continue
        series.append(({"kind": "figure point", "label": f"{mat} L/d {ar:g}, {om:g} rad/s (N = {len(rs)})" if ar is not None else mat,
                        "material": mat, "aspect_ratio": ar, "omega_rad_s": om}, rs))
    for g in groups:
        for v, rs in g.variants.items():
            series.append(({"kind": "check", "label": f"{g.sample}, {_variant_label(v)}" + (" (reference)" if v == g.reference else ""),
                            "material": g.runs[0].material, "aspect_ratio": g.runs[0].aspect, "omega_rad_s": g.runs[0].omega,
                            "dt_fraction": v[0], "youngs_modulus_Pa": v[1], "compaction_dt_fraction": v[2]}, rs))
    out = []
    for head, rs in series:
        qs = {}
        for qid, label, layer, what, unit in CHECK_QUANTITIES:
            c = error_curve(rs, layer, what, target if what == "theta" else None)
            if c["value"]["value"] is not None:
                qs[qid] = {"label": label, "unit": unit, **c}
        if qs:
            out.append({**head, "runs": [r.id for r in rs], "quantities": qs})
    return out


def plot_error_vs_time(series: list[dict], path: Path, target: float) -> str | None:
    """Log-log error against the wall time to result, one panel per quantity, one line per series
    (solid where the window is >= MIN_WINDOW_TAU autocorrelation strains, dotted below or where tau
    is unknown), the measured point marked, +-target on the theta_av panels."""
    drawn = [s for s in series if any(q.get("status") == "ok" for q in s["quantities"].values())]
    if not drawn:
        return None
    fig, ax = _fig(13, 7.6, 2, 3)
    panels = dict(zip([q[0] for q in CHECK_QUANTITIES], [ax[0][0], ax[0][1], ax[1][0], ax[1][1], ax[0][2]]))
    leg = ax[1][2]
    leg.axis("off")
    devices = set()
    for i, s in enumerate(drawn):
        c = f"C{i % 10}"
        for qid, q in s["quantities"].items():
            if q.get("status") != "ok":
                continue
            a = panels[qid]
            w, e, f = (np.asarray(q["curve"][k]) for k in ("wall_s", "error", "window_factor"))
            fv = q.get("valid_from_factor")
            ok = f >= fv if fv is not None else np.zeros(len(f), bool)
            a.loglog(w, e, ":", color=c, lw=1)
            if ok.any():
                a.loglog(w[ok], e[ok], "-", color=c, lw=1.6)
            a.loglog([q["wall_s_now"]], [q["error_now"]], "os^Dv<>p*h"[i % 10], color=c, ms=6)
            devices |= set(q["devices"])
    for qid, label, _, what, unit in CHECK_QUANTITIES:
        a = panels[qid]
        if what == "theta":
            a.axhline(target, color="k", ls="--", lw=1)
            a.text(0.02, target, f"+-{target:g} deg", transform=a.get_yaxis_transform(), fontsize=8, va="bottom")
        a.set_title(label, fontsize=10)
        a.set_xlabel("wall time to result (s)")
        a.set_ylabel(f"standard error ({unit})")
        a.grid(alpha=0.3, which="both")
    for i, s in enumerate(drawn):
        leg.plot([], [], "-" + "os^Dv<>p*h"[i % 10], color=f"C{i % 10}", label=s["label"])
    leg.plot([], [], "k:", label=f"window < {MIN_WINDOW_TAU:g} tau_int (or tau unknown)")
    leg.legend(loc="upper left", fontsize=7, frameon=False)
    fig.suptitle("Error against wall time: error ~ 1/sqrt(window), marker = the runs as made; costs measured on "
                 + ", ".join(sorted(devices)), fontsize=10)
    return _save(fig, path)


# ----------------------------------------------------------------------------- the claims table


NOT_MEASURED = "not measured"


SEED_ERROR_RULE = "seed-combined errors: the larger of the seed standard error and the runs' mean own error / sqrt(N)"


def _row(cid: str, claim: str, paper: str, rule: str) -> dict:
    return {"id": cid, "claim": claim, "paper": paper, "ours": None, "ours_error": None, "n_runs": None,
            "rule": f"{rule} ({SEED_ERROR_RULE})", "statistic": None, "verdict": NOT_MEASURED, "note": ""}


def _missing(row: dict, what: str) -> dict:
    row["note"] = f"needs {what}"
    return row


def _elongated(points: list[dict]) -> list[dict]:
    return [p for p in points if p["material"] != "spheres"]


def _omega_ref(points: list[dict]) -> float | None:
    """The rate of the L/d figures: the fastest rate (the paper's 4.2 rad/s, most seeds)."""
    oms = [p["omega_rad_s"] for p in points if p["omega_rad_s"] is not None]
    return max(oms) if oms else None


def claims(runs: list[Run], points: list[dict], *, k: float = K_ALIGN, neighbour_strain: float = NEIGHBOUR_STRAIN,
           checks: list[dict] | None = None, check_sigmas: float = CHECK_SIGMAS, check_reference: dict | None = None) -> list[dict]:
    """The claims table. `checks` (check_table) gives the rows of the cost-saving checks; None: found
    among `runs` (find_checks with `check_reference`, default the paper scenes' values)."""
    if checks is None:
        checks = check_table(find_checks(runs, check_reference), check_sigmas, check_reference)
    rows: list[dict] = []
    el = _elongated(points)
    om_ref = _omega_ref(el)
    at_ref = [p for p in el if p["omega_rad_s"] == om_ref]

    # 1. theta_av independent of the rate (per sample and layer: chi2 over the rates; both layers, no choice made)
    samples = sorted({(p["material"], p["aspect_ratio"]) for p in el}, key=lambda s: (s[0], s[1] or 0))
    for (mat, ar), lay in [(s, lay) for s in (samples or [("elongated", None)]) for lay in LAYERS]:
        row = _row(f"theta_rate_independent[{mat} {ar} {lay}]", f"{lay} theta_av independent of the rate ({mat} L/d {ar})",
                   "roughly constant across three decades of shear rate (0.26-4.2 rad/s; optical, surface)",
                   f"chi2 of the seed-combined {lay} theta_av over the rates about their weighted mean: agree if p >= {P_TREND} "
                   f"over at least {MIN_RATE_DECADES:g} decade(s) of Omega, else {INCONCLUSIVE}")
        ps = [p for p in el if (p["material"], p["aspect_ratio"]) == (mat, ar)]
        # a finite value with a finite error > 0 only (an error of 0, identical seeds, allows no test), and a
        # drive rate (a point without one, None or 0, has no place on the rate axis)
        ps = [p for p in ps if _measured(_V(p.get(f"{lay}_theta"))) and _num(p["omega_rad_s"])]
        if len(ps) < 2 or _distinct_rates([p["omega_rad_s"] for p in ps]) < 2:  # +-Omega: one rate, two senses
            rows.append(_missing(row, f"{lay} theta_av with errors at two or more rates (+-Omega count as one)"))
            continue
        vs = [_V(p[f"{lay}_theta"]) for p in ps]
        t = constancy_test([v.value for v in vs], [v.error for v in vs])
        row["ours"] = t["spread"]
        row["ours_label"] = ("spread (max - min) over Omega = "
                             + ", ".join(f"{p['omega_rad_s']:g}" for p in ps) + " rad/s: " + ", ".join(v.text() for v in vs) + " deg")
        row["n_runs"] = sum(v.n for v in vs)
        row["statistic"] = t
        row["verdict"] = "agree" if t["p"] >= P_TREND else "disagree"
        row["note"] = ("theta_av changes with the rate beyond its errors: in these runs the alignment angle depends on the "
                       "rate (inertial number), or the errors are underestimated") if row["verdict"] == "disagree" else ""
        # the points are compared by the drive rate Omega: its decades are the span (at a given radius the
        # shear rate scales with Omega where the flow profile does not change with the rate)
        oms = [abs(p["omega_rad_s"]) for p in ps]  # the sense of rotation is not a rate
        min_span_rule(row, math.log10(max(oms) / min(oms)),
                      spanned=f"the compared drive rates (Omega = {min(oms):g}-{max(oms):g} rad/s)",
                      rate="Omega (the drive rate compared here, not a band's shear rate, which scales with it)",
                      excluded=lambda: _slope_not_excluded([math.log10(om) for om in oms], vs, "a change", "deg per decade of Omega"),
                      needed=f"needs rates spanning at least {MIN_RATE_DECADES:g} decade(s) of Omega (the paper's 0.26-4.2 rad/s: "
                             f"{math.log10(4.2 / 0.26):.2g})")
        rows.append(row)

    # 1b. the same across the qualified surface bands: slope of theta_av against log10(shear rate)
    for mat, ar in samples:
        row = _row(f"theta_band_rate_slope[{mat} {ar}]", f"theta_av of the surface bands independent of the shear rate ({mat} L/d {ar})",
                   "theta_av roughly constant across three decades of shear rate",
                   f"weighted slope of band theta_av against log10(band shear rate), qualified bands of every rate (seeds "
                   f"combined per band); agree if the two-sided p of a nonzero slope >= {P_TREND} over at least "
                   f"{MIN_RATE_DECADES:g} decade(s), else {INCONCLUSIVE}")
        pts = []
        for om in sorted({r.omega for r in runs if (r.material, r.aspect) == (mat, ar) and r.omega is not None}):
            rs = [r for r in runs if (r.material, r.aspect, r.omega) == (mat, ar, om)]
            pts += [p for p in _band_points(rs, k, neighbour_strain, "band.gamma_dot") if _measured(p[1]) and p[0] > 0]
        t = (trend_test([math.log10(p[0]) for p in pts], [p[1].value for p in pts], [p[1].error for p in pts], +1)
             if len(pts) >= 3 and _distinct_rates([p[0] for p in pts]) >= 2 else None)
        if t is None:
            rows.append(_missing(row, "theta_av of three or more qualified surface bands with errors, at two or more shear rates"))
            continue
        p2 = float(2 * norm.sf(abs(t["z"])))
        t["p"] = p2
        span = math.log10(max(p[0] for p in pts) / min(p[0] for p in pts))
        row.update(ours=t["slope"], ours_error=t["slope_error"], statistic=t, n_runs=len(pts),
                   ours_label=f"deg per decade of shear rate over {span:.1f} decades, {len(pts)} bands",
                   verdict="agree" if p2 >= P_TREND else "disagree")
        min_span_rule(row, span, spanned="the qualified bands", rate="shear rate",
                      excluded=lambda: f"a slope of {2 * t['slope_error']:.2g} deg per decade",
                      needed="bands of another rate widen the span")
        if row["verdict"] == "disagree":
            row["note"] = "the bands' theta_av changes with the local shear rate beyond its errors: a rate (inertial number) dependence of the alignment in these runs"
        rows.append(row)

    # 2. theta_av falls with L/d, 4. S rises with L/d (per material, at the reference rate)
    for what, sign, cid, text in (("theta", -1, "theta_falls_with_aspect", "theta_av falls with L/d"),
                                  ("S", +1, "S_rises_with_aspect", "S rises with L/d")):
        for mat in ("rice", "pegs", "cylinders"):
            row = _row(f"{cid}[{mat}]", f"{text} ({mat})", "systematic " + ("decrease" if sign < 0 else "increase") + " with L/d",
                       f"weighted least-squares slope against L/d at Omega = {om_ref} rad/s; agree if the one-sided p of a "
                       f"{'falling' if sign < 0 else 'rising'} trend (z = slope / error) < {P_TREND}")
            ps = [p for p in at_ref if p["material"] == mat]
            lay = next((lay for lay in ("bulk", "surface")
                        if len({p["aspect_ratio"] for p in ps if _V(p.get(f"{lay}_{what}")).error}) >= 2), None)
            if lay is None:
                rows.append(_missing(row, f"{what} with errors at two or more L/d of {mat}"))
                continue
            ps = [p for p in ps if _V(p.get(f"{lay}_{what}")).error]
            vs = [_V(p[f"{lay}_{what}"]) for p in ps]
            t = trend_test([p["aspect_ratio"] for p in ps], [v.value for v in vs], [v.error for v in vs], sign)
            row.update(ours=t["slope"], ours_error=t["slope_error"], n_runs=sum(v.n for v in vs), statistic=t,
                       ours_label=f"{lay} slope d{what}/d(L/d) ({'deg' if what == 'theta' else '1'} per unit L/d)",
                       verdict="agree" if t["p"] < P_TREND else "disagree")
            if row["verdict"] == "disagree":
                row["note"] = (f"no {'falling' if sign < 0 else 'rising'} trend of {what} with L/d is resolved for {mat} at "
                               "these errors: more seeds, or the simulated grains' alignment does not follow the shape as in the experiment")
            rows.append(row)

    # 3. cylinders below rice at the same L/d
    row = _row("cylinders_below_rice", "theta_av of cylinders below rice at the same L/d",
               "cylinders (L/d 3.5) smaller than rice at comparable L/d",
               f"difference cylinders - rice (rice interpolated linearly in L/d, at Omega = {om_ref} rad/s); agree if "
               f"one-sided p of a negative difference < {P_TREND}")
    cyl = [p for p in at_ref if p["material"] == "cylinders"]
    rice = sorted([p for p in at_ref if p["material"] == "rice"], key=lambda p: p["aspect_ratio"])
    done = False
    for lay in ("bulk", "surface"):
        c = [p for p in cyl if _V(p.get(f"{lay}_theta")).error]
        rr = [p for p in rice if _V(p.get(f"{lay}_theta")).error]
        if not c or not rr:
            continue
        cv, ca = _V(c[0][f"{lay}_theta"]), c[0]["aspect_ratio"]
        xs = [p["aspect_ratio"] for p in rr]
        if len(rr) == 1 or ca <= xs[0] or ca >= xs[-1]:
            j = int(np.argmin([abs(x - ca) for x in xs]))
            rv, how = _V(rr[j][f"{lay}_theta"]), f"rice L/d {xs[j]:g} (nearest)"
        else:
            j = int(np.searchsorted(xs, ca))
            a, b = _V(rr[j - 1][f"{lay}_theta"]), _V(rr[j][f"{lay}_theta"])
            w = (ca - xs[j - 1]) / (xs[j] - xs[j - 1])
            rv = Value((1 - w) * a.value + w * b.value, math.hypot((1 - w) * a.error, w * b.error), a.n + b.n)
            how = f"rice interpolated between L/d {xs[j - 1]:g} and {xs[j]:g}"
        diff, err = cv.value - rv.value, math.hypot(cv.error, rv.error)
        z = -diff / err
        row.update(ours=diff, ours_error=err, n_runs=cv.n + rv.n, ours_label=f"{lay} theta_av cylinders L/d {ca:g} - {how} (deg)",
                   statistic={"z": z, "p": float(norm.sf(z))})
        row["verdict"] = "agree" if row["statistic"]["p"] < P_TREND else "disagree"
        if row["verdict"] == "disagree":
            row["note"] = "the cylinders are not resolved below rice: the shape difference of the simulated grains does not give the experiment's effective-aspect-ratio shift, or the errors are too large"
        done = True
        break
    rows.append(row if done else _missing(row, "theta_av of the cylinders and of rice at the reference rate"))

    # theta_av falls with S (all elongated samples)
    row = _row("theta_falls_with_S", "theta_av falls with increasing S", "decreasing theta_av(S), experiment and simulation",
               f"weighted slope of theta_av against S (errors of theta_av), at Omega = {om_ref} rad/s; agree if one-sided p < {P_TREND}")
    for lay in ("bulk", "surface"):
        ps = [p for p in at_ref if _V(p.get(f"{lay}_theta")).error and _V(p.get(f"{lay}_S")).value is not None]
        if len({p["aspect_ratio"] for p in ps}) >= 2:
            t = trend_test([_V(p[f"{lay}_S"]).value for p in ps], [_V(p[f"{lay}_theta"]).value for p in ps],
                           [_V(p[f"{lay}_theta"]).error for p in ps], -1)
            if t is None:
                continue
            row.update(ours=t["slope"], ours_error=t["slope_error"], statistic=t, n_runs=sum(_V(p[f"{lay}_theta"]).n for p in ps),
                       ours_label=f"{lay} slope d theta_av / dS (deg)", verdict="agree" if t["p"] < P_TREND else "disagree")
            if row["verdict"] == "disagree":
                row["note"] = "theta_av is not resolved to fall with S across the samples"
            break
    rows.append(row if row["ours"] is not None else _missing(row, "theta_av and S of two or more samples"))

    # 5. surface against bulk
    for what, sign, text, paper in (("theta", -1, "theta_av slightly smaller in the bulk than at the surface", "bulk < surface (X-ray, pegs)"),
                                    ("S", +1, "S slightly larger in the bulk than at the surface", "bulk > surface (X-ray, pegs)"),
                                    ("D", +1, "biaxiality D larger in the bulk than at the surface", "bulk D ~ 0.09 > surface D ~ 0.03")):
        row = _row(f"bulk_vs_surface_{what}", text, paper,
                   f"bulk - surface per sample at Omega = {om_ref} rad/s, inverse-variance mean over the samples; agree if the "
                   f"one-sided p of the paper's sign < {P_TREND}")
        diffs = []
        for p in at_ref:
            b, s = _V(p.get(f"bulk_{what}")), _V(p.get(f"surface_{what}"))
            if b.error and s.error:
                diffs.append((b.value - s.value, math.hypot(b.error, s.error), b.n + s.n))
        if not diffs:
            rows.append(_missing(row, f"bulk and surface {what} with errors"))
            continue
        w = np.array([1 / e**2 for _, e, _ in diffs])
        m = float(np.sum(w * [d for d, _, _ in diffs]) / np.sum(w))
        e = float(1 / math.sqrt(np.sum(w)))
        z = sign * m / e
        row.update(ours=m, ours_error=e, n_runs=sum(n for *_, n in diffs), statistic={"z": z, "p": float(norm.sf(z)), "samples": len(diffs)},
                   ours_label=f"mean bulk - surface {what} over {len(diffs)} sample(s)", verdict="agree" if norm.sf(z) < P_TREND else "disagree")
        if row["verdict"] == "disagree":
            row["note"] = f"the bulk/surface difference of {what} does not have the paper's sign at these errors: the layers' definitions (depths) or the free surface of the simulation differ from the X-ray data"
        rows.append(row)
    for layer in ("bulk", "surface"):
        key = f"D_{layer}"
        row = _row(f"D_{layer}", f"biaxiality D in the {layer}", f"D ~ {PAPER[key][0]:g}",
                   f"mean D over the elongated samples at Omega = {om_ref} rad/s against the paper's value +- {PAPER[key][1]:g} "
                   f"(one unit of its last digit); agree if within {SIGMAS:g} combined sigma")
        vals = [_V(p.get(f"{layer}_D")) for p in at_ref if _V(p.get(f"{layer}_D")).value is not None]
        if not vals:
            rows.append(_missing(row, f"{layer} D"))
            continue
        v = combine([(x.value, x.error) for x in vals]) if len(vals) > 1 else vals[0]
        v.method = f"mean over {len(vals)} sample(s)" if len(vals) > 1 else v.method
        zc = z_compare(v, PAPER[key])
        row.update(ours=v.value, ours_error=v.error, n_runs=sum(x.n for x in vals), ours_label=f"{layer} D ({v.method})")
        if zc is None:
            row["note"] = "no error on our value: no verdict"
            row["verdict"] = "no error"
        else:
            row["statistic"] = zc
            row["verdict"] = "agree" if abs(zc["z"]) <= SIGMAS else "disagree"
            if row["verdict"] == "disagree":
                row["note"] = f"our {layer} D differs from the paper's by {zc['z']:+.1f} combined sigma: the biaxiality of the simulated packing differs from the experiment's"
        rows.append(row)

    # 6. gamma_trans = 0.4 (L/d - 1) for rice
    row = _row("gamma_trans_rice", "gamma_trans = 0.4 (L/d - 1) for rice", "slope 0.4 (fit through L/d = 1)",
               f"weighted fit gamma_trans = a (L/d - 1) over the rice samples at Omega = {om_ref} rad/s; agree if a is within "
               f"{SIGMAS:g} combined sigma of 0.4 +- {PAPER['gamma_trans_slope'][1]:g}")
    ps = [p for p in at_ref if p["material"] == "rice" and _V(p.get("gamma_trans")).error]
    if ps:
        x = np.array([p["aspect_ratio"] - 1 for p in ps])
        y = np.array([_V(p["gamma_trans"]).value for p in ps])
        e = np.array([_V(p["gamma_trans"]).error for p in ps])
        w = 1 / e**2
        a = float(np.sum(w * x * y) / np.sum(w * x * x))
        ae = float(1 / math.sqrt(np.sum(w * x * x)))
        zc = z_compare(Value(a, ae, len(ps)), PAPER["gamma_trans_slope"])
        row.update(ours=a, ours_error=ae, n_runs=sum(_V(p["gamma_trans"]).n for p in ps), statistic=zc,
                   ours_label="fitted a over rice L/d " + ", ".join(f"{p['aspect_ratio']:g}" for p in ps),
                   verdict="agree" if abs(zc["z"]) <= SIGMAS else "disagree")
        if row["verdict"] == "disagree":
            row["note"] = f"our transient strain scales differently with L/d (a = {a:.2f}): the torque transient of the simulated rice is faster or slower than the experiment's"
        rows.append(row)
    else:
        rows.append(_missing(row, "gamma_trans with errors of rice samples"))

    # M_max / M_inf ~ 1.5 (per rate: the startup peak depends on the rate in our runs)
    oms = sorted({p["omega_rad_s"] for p in el if p["omega_rad_s"] is not None}) or [None]
    for om in oms:
        row = _row(f"M_max_ratio[{om}]", f"M_max/M_inf about 1.5 (Omega = {om} rad/s)", "M_max/M_inf ~ 1.5 (rice and cylinders)",
                   f"mean M_max/M_inf over the elongated samples at this rate; agree if within {SIGMAS:g} combined sigma of "
                   f"1.5 +- {PAPER['M_max_over_M_inf'][1]:g}")
        vals = [_V(p.get("M_max_over_M_inf")) for p in el if p["omega_rad_s"] == om and _V(p.get("M_max_over_M_inf")).value is not None]
        if not vals:
            rows.append(_missing(row, "a fitted M_max/M_inf"))
            continue
        v = combine([(x.value, x.error) for x in vals]) if len(vals) > 1 else vals[0]
        zc = z_compare(v, PAPER["M_max_over_M_inf"])
        row.update(ours=v.value, ours_error=v.error, n_runs=sum(x.n for x in vals), ours_label=f"M_max/M_inf, {len(vals)} sample(s)")
        if zc is None:
            row.update(verdict="no error", note="no error on our value: no verdict")
        else:
            row.update(statistic=zc, verdict="agree" if abs(zc["z"]) <= SIGMAS else "disagree")
            if row["verdict"] == "disagree":
                row["note"] = f"our torque excess of the unoriented start differs from the paper's by {zc['z']:+.1f} combined sigma (check whether it was fitted after the mustard subtraction and the inertia correction)"
        rows.append(row)

    # 7. equilibrium after 3-4 neighbours passed (orientation transient)
    row = _row("equilibrium_neighbours", "equilibrium alignment after 3-4 neighbours passed",
               "3-4 neighbours (Fig. 4, L/d 3.5)",
               f"first strain bin after which theta_av(strain) stays within {SIGMAS:g} combined sigma of its final value, "
               f"in neighbours passed ({neighbour_strain:g} strain per neighbour), error half a bin; agree if within "
               f"{SIGMAS:g} combined sigma of 3.5 +- 0.5")
    tr = transient_sample(runs)
    need = "an orientation transient (orientation_evolution) of an elongated sample"
    if tr is not None:
        # neighbours passed are a local strain (d of relative displacement between layers d apart): only
        # local-axis transients count; a nominal (disc-angle) or unrecorded axis has no exact conversion
        tr, _, left = same_axis_runs(tr, "local")
        eq = equilibrium_strain(tr) if tr else None
        if not tr:
            axes = " and ".join(STRAIN_AXIS_LABEL.get(a, a) for a in left)
            need = (f"an orientation transient on the local strain axis (neighbours passed = local strain / {neighbour_strain:g}); "
                    f"the runs' transient is on the {axes} axis, which has no exact conversion")
        if eq is not None:
            g, ge = eq
            v = Value(g / neighbour_strain, ge / neighbour_strain, len(tr))
            zc = z_compare(v, PAPER["equilibrium_neighbours"])
            extra = "".join(f"; {n} run(s) on the {a} strain axis left out" for a, n in left.items())
            row.update(ours=v.value, ours_error=v.error, n_runs=len(tr), statistic=zc,
                       ours_label=f"neighbours passed at equilibrium, {tr[0].sample} (strain {g:.2f}{extra})",
                       verdict="agree" if abs(zc["z"]) <= SIGMAS else "disagree")
            if row["verdict"] == "disagree":
                row["note"] = "the simulated orientation settles after a different number of neighbour passes than the experiment's"
    rows.append(row if row["ours"] is not None else _missing(row, need))

    # 8. the cost-saving choices: theta_av insensitive to dt and to the stiffness (campaigns/paper_checks.yaml)
    for key, check in CHECK_KEYS.items():
        rows.append(_check_claim(checks, check, key, check_sigmas, check_reference))
    return rows


# ----------------------------------------------------------------------------- the orientation transient


def transient_sample(runs: list[Run]) -> list[Run] | None:
    """The runs of the paper's transient sample: L/d 3.5 (cylinders) or else the closest L/d to
    3.5, at the fastest rate, that have an orientation_evolution."""
    cands = [r for r in runs if r.material != "spheres" and isinstance(_first(r.res, KEYS["oe"]), dict)
             and _first(r.res, KEYS["oe"]).get("theta_av_deg")]
    if not cands:
        return None
    best = min(cands, key=lambda r: (abs((r.aspect or 0) - 3.5), r.material != "cylinders", -(r.omega or 0)))
    return [r for r in cands if (r.material, r.aspect, r.omega) == (best.material, best.aspect, best.omega)]


def _oe_series(run: Run, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    oe = _first(run.res, KEYS["oe"])
    edges = np.asarray(oe.get("strain_edges") or [], float)
    mids = 0.5 * (edges[1:] + edges[:-1]) if len(edges) > 1 else np.array([])
    vals = oe.get(what) or []
    v = np.array([(_num(x.get("value")) if isinstance(x, dict) else _num(x)) for x in vals], dtype=float)
    e = np.array([(_num(x.get("error")) if isinstance(x, dict) else None) for x in vals], dtype=float)
    n = min(len(mids), len(v))
    return mids[:n], v[:n], e[:n]


def transient_curve(runs: list[Run], what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """theta_av or S against strain, combined over the runs (ensemble_curve where > 1 run)."""
    series = []
    for r in runs:
        x, v, e = _oe_series(r, what)
        ok = np.isfinite(v) & np.isfinite(e) & (e < 90)  # a Gaussian fit that failed reports huge errors
        if ok.sum() >= 2:
            series.append((x[ok], v[ok], e[ok]))
    if not series:
        return np.array([]), np.array([]), np.array([]), 0
    if len(series) == 1:
        return series[0][0], series[0][1], series[0][2], 1
    ec = ensemble_curve([(x, v) for x, v, _ in series])
    # error per point: the larger of the seed scatter / sqrt(N) and the runs' own rms error / sqrt(N)
    own = np.sqrt(np.nanmean([np.interp(ec.strain, x, e ** 2, left=np.nan, right=np.nan) for x, _, e in series], axis=0))
    err = np.fmax(np.nan_to_num(ec.se, nan=0.0), own / np.sqrt(np.maximum(ec.n, 1)))
    return ec.strain, ec.mean, err, len(series)


def equilibrium_strain(runs: list[Run]) -> tuple[float, float] | None:
    """First strain bin from which theta_av(strain) stays within SIGMAS combined sigma of the
    final value (mean of the last quarter of the bins, error the larger of their scatter and
    their own error, / sqrt(bins)); error of the strain: half a bin width."""
    x, v, e, _ = transient_curve(runs, "theta_av_deg")
    if len(x) < 4:
        return None
    q = max(2, len(x) // 4)
    final = float(np.mean(v[-q:]))
    ferr = max(float(np.std(v[-q:], ddof=1)), float(np.sqrt(np.nanmean(e[-q:] ** 2)))) / math.sqrt(q)
    ok = np.abs(v - final) <= SIGMAS * np.sqrt(np.nan_to_num(e, nan=0.0) ** 2 + ferr**2)
    for i in range(len(x)):
        if ok[i:].all():
            half = 0.5 * (x[1] - x[0])
            return float(x[i]), float(half)
    return None


# ----------------------------------------------------------------------------- figures


def _fig(w: float, h: float, nrows: int = 1, ncols: int = 1, **kw):
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, **kw)


def _save(fig: Figure, path: Path) -> str:
    fig.savefig(path, dpi=DPI)
    return str(path)


def _band_points(rs: list[Run], k: float, neighbour_strain: float, xkey: str) -> list[tuple]:
    """Band index -> seed-combined (x, theta, S) over the seeds in which that band qualifies."""
    per: dict[int, list] = {}
    for r in rs:
        q = qualify_bands(r, k, neighbour_strain)
        bands = _first(r.res, KEYS["bands"]) or []
        for b, qb in zip(bands, q["bands"]):
            if qb["qualifies"]:
                per.setdefault(qb["band"], []).append((_q(b, KEYS[xkey])[0], _q(b, KEYS["band.theta"]), _q(b, KEYS["band.S"])))
    out = []
    for i, items in sorted(per.items()):
        xs = [x for x, _, _ in items if x is not None]
        if not xs:
            continue
        out.append((float(np.mean(np.abs(xs))), combine([t for _, t, _ in items]), combine([s for _, _, s in items])))
    return out


def plot_rate(runs: list[Run], path: Path, xkey: str, k: float, neighbour_strain: float) -> str | None:
    """theta_av (top) and S (bottom) of the qualified surface bands against the band shear rate
    (or I), one column per elongated sample, one colour per Omega."""
    el = [r for r in runs if r.material != "spheres"]
    samples = sorted({(r.material, r.aspect) for r in el}, key=lambda s: (s[0], s[1] or 0))
    if not samples:
        return None
    oms = sorted({r.omega for r in el if r.omega is not None}, reverse=True)
    drawn = 0
    fig, ax = _fig(max(3.3 * len(samples) + 0.8, 6.4), 6.2, 2, len(samples), sharex=True)
    for j, (mat, ar) in enumerate(samples):
        a, b = ax[0][j], ax[1][j]
        for i, om in enumerate(oms):
            rs = [r for r in el if (r.material, r.aspect, r.omega) == (mat, ar, om)]
            if not rs:
                continue
            pts = [p for p in _band_points(rs, k, neighbour_strain, xkey) if p[1].value is not None]
            nq = sum(qualify_bands(r, k, neighbour_strain)["qualifying"] for r in rs)
            nb = sum(qualify_bands(r, k, neighbour_strain)["of"] for r in rs)
            c = OMEGA_COLOURS[i % len(OMEGA_COLOURS)]
            lab = f"{om:g} rad/s ({nq}/{nb} bands, {len(rs)} run{'s' if len(rs) > 1 else ''})"
            if pts:
                x = [p[0] for p in pts]
                a.errorbar(x, [p[1].value for p in pts], [p[1].error or 0 for p in pts], fmt="o", ms=5, color=c, capsize=2, label=lab)
                sp = [p for p in pts if p[2].value is not None]
                b.errorbar([p[0] for p in sp], [p[2].value for p in sp], [p[2].error or 0 for p in sp], fmt="s", ms=5, color=c, capsize=2)
                drawn += len(pts)
            else:
                a.plot([], [], "o", color=c, label=lab + ": none qualify")
        a.set_title(f"{mat}, L/d = {ar:g}", fontsize=10)
        a.set_xscale("log")
        b.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))  # 1, 2, 5 per decade, plain numbers
        b.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        b.xaxis.set_minor_formatter(NullFormatter())
        a.legend(fontsize=7, loc="best")
        b.set_xlabel(r"band shear rate $\dot\gamma$ (1/s)" if xkey == "band.gamma_dot" else "inertial number I")
        a.set_ylabel(r"$\theta_{av}$ (deg)")
        b.set_ylabel("S")
        a.grid(alpha=0.3)
        b.grid(alpha=0.3)
    if not drawn:
        return None
    fig.suptitle(f"Rate independence: surface bands with steady-window strain\n>= {k:g} alignment strains (seeds combined per band)", fontsize=10)
    return _save(fig, path)


def _layer_series(points: list[dict], what: str, x_of, om: float | None):
    """(material, layer) -> (x, y, yerr) for the points at rate om."""
    out: dict[tuple, tuple[list, list, list]] = {}
    for p in _elongated(points):
        if p["omega_rad_s"] != om:
            continue
        for layer in LAYERS:
            v = _V(p.get(f"{layer}_{what}"))
            x = x_of(p, layer)
            if v.value is None or x is None:
                continue
            s = out.setdefault((p["material"], layer), ([], [], []))
            s[0].append(x)
            s[1].append(v.value)
            s[2].append(v.error or 0.0)
    return out


def plot_theta_vs_aspect(points: list[dict], path: Path) -> str | None:
    om = _omega_ref(_elongated(points))
    ser = _layer_series(points, "theta", lambda p, lay: p["aspect_ratio"], om)
    ser_s = _layer_series(points, "S", lambda p, lay: p["aspect_ratio"], om)
    if not ser:
        return None
    fig, ax = _fig(10, 4.2, 1, 2)
    for axis, series, ylab in ((ax[0][0], ser, r"$\theta_{av}$ (deg)"), (ax[0][1], ser_s, "S")):
        for (mat, layer), (x, y, e) in sorted(series.items()):
            o = np.argsort(x)
            axis.errorbar(np.array(x)[o], np.array(y)[o], np.array(e)[o], fmt=LAYER_MARK[layer] + {"bulk": "-", "surface": "--", "optical": ":"}[layer],
                          ms=6, color=COLOURS.get(mat, "k"), capsize=3, mfc="none" if layer != "bulk" else COLOURS.get(mat, "k"),
                          label=f"{mat}, {layer}")
        xs = [x for x, _, _ in series.values() for x in x]
        axis.set_xlim(min(1.8, min(xs) - 0.3), max(5.2, max(xs) + 0.3))  # the paper's L/d range even for one sample
        axis.set_xlabel("aspect ratio L/d")
        axis.set_ylabel(ylab)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    fig.suptitle(f"theta_av and S against L/d at Omega = {om:g} rad/s (mean +- s.e. over seeds; one seed: its own error)", fontsize=10)
    return _save(fig, path)


def plot_theta_vs_S(points: list[dict], path: Path) -> str | None:
    om = _omega_ref(_elongated(points))
    Sval = {(id(p), lay): _V(p.get(f"{lay}_S")).value for p in points for lay in LAYERS}
    ser = _layer_series(points, "theta", lambda p, lay: Sval.get((id(p), lay)), om)
    if not ser:
        return None
    fig, ax = _fig(6.4, 4.6)
    a = ax[0][0]
    for (mat, layer), (x, y, e) in sorted(ser.items()):
        a.errorbar(x, y, e, fmt=LAYER_MARK[layer], ms=6, color=COLOURS.get(mat, "k"), capsize=3,
                   mfc="none" if layer != "bulk" else COLOURS.get(mat, "k"), label=f"{mat}, {layer}")
    a.set_xlabel("order parameter S")
    a.set_ylabel(r"$\theta_{av}$ (deg)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    a.set_title(f"theta_av against S, Omega = {om:g} rad/s", fontsize=10)
    return _save(fig, path)


def transient_fits(runs: list[Run]) -> list[dict]:
    """Each run's relaxation fit S(gamma) = S_inf - (S_inf - S_0) exp(-gamma / gamma_align) as the
    orientation-transient figure draws it: the analysis' own, read from results.json
    (orientation_evolution.alignment_strain for gamma_align, orientation_evolution.alignment_fit for
    S_0 and S_inf: AlignmentFit.record()), source "results.json"; for an older results.json without
    alignment_fit the same fit of its S bins here (transient.alignment_from_transient), source
    "refitted". A stored fit that resolved no gamma_align (value null) is not refitted: the run has
    no curve (source "not fitted", with the analysis' reason)."""
    out = []
    for r in runs:
        oe = _first(r.res, KEYS["oe"])
        if not isinstance(oe, dict):
            continue
        det = oe.get("alignment_fit")
        if isinstance(det, dict):
            g = r.value("alignment_strain")[0]  # KEYS: a {value, error} record or a plain number
            s0, sinf = _q(det, "S_0")[0], _q(det, "S_inf")[0]
            if g is not None and g > 0 and s0 is not None and sinf is not None:
                out.append({"run": r.id, "gamma_align": g, "S_0": s0, "S_inf": sinf, "source": "results.json"})
            else:
                out.append({"run": r.id, "gamma_align": None, "source": "not fitted", "reason": det.get("reason")})
            continue
        f = alignment_from_transient(oe)
        if f is not None and f.ok:
            out.append({"run": r.id, "gamma_align": f.gamma_align, "S_0": f.S_0, "S_inf": f.S_inf, "source": "refitted"})
        elif f is not None:
            out.append({"run": r.id, "gamma_align": None, "source": "not fitted", "reason": f.reason})
    return out


# the x label of a transient on each strain axis (orientation_evolution.strain); no key: "unknown"
STRAIN_AXIS_LABEL = {"local": "local strain", "nominal": "nominal strain", "unknown": "strain (axis not recorded)"}


def strain_axis(run: Run) -> str:
    """The strain axis of the run's orientation transient: orientation_evolution.strain ("local" where
    the shear-zone erf fit succeeded, "nominal" where it failed), "unknown" where the record has no
    such key (a results.json from before it: not assumed local)."""
    oe = _first(run.res, KEYS["oe"])
    a = oe.get("strain") if isinstance(oe, dict) else None
    return a if isinstance(a, str) and a else "unknown"


def same_axis_runs(runs: list[Run], axis: str | None = None) -> tuple[list[Run], str, dict[str, int]]:
    """The runs whose transients are averaged into one curve: those on one strain axis (curves on
    different axes, or on an unknown one beside known ones, mean nothing averaged), `axis` or else the
    axis with most runs (ties: local, nominal, unknown). Returns (runs, axis, {other axis: runs left
    out}); no run on a given axis: ([], axis, every run's axis)."""
    axes_ = [strain_axis(r) for r in runs]
    rank = {"local": 0, "nominal": 1, "unknown": 2}
    axis = axis or min(set(axes_), key=lambda a: (-axes_.count(a), rank.get(a, 3), a))
    left = {a: axes_.count(a) for a in sorted(set(axes_) - {axis})}
    return [r for r, a in zip(runs, axes_) if a == axis], axis, left


def plot_orientation_transient(runs: list[Run], path: Path, neighbour_strain: float) -> str | None:
    """The orientation distribution and theta_av, S against strain from the isotropic start (the
    transient sample's runs averaged: only those on one strain axis, same_axis_runs; the others are
    left out, said in the legend and the title)."""
    tr = transient_sample(runs)
    if tr is None:
        return None
    tr, axis, left = same_axis_runs(tr)
    oe = _first(tr[0].res, KEYS["oe"])
    dens = oe.get("density_per_deg")
    xlab = STRAIN_AXIS_LABEL.get(axis, f"{axis} strain")
    left_text = ", ".join(f"{n} run(s) on the {a} strain axis" for a, n in left.items())
    fig, ax = _fig(11, 4.4, 1, 2)
    a, b = ax[0]
    if left:
        b.plot([], [], " ", label=f"left out: {left_text} (axes not averaged)")
    if dens and oe.get("theta_edges_deg") and oe.get("strain_edges"):
        mats = [np.asarray(_first(r.res, KEYS["oe"]).get("density_per_deg"), float) for r in tr
                if np.shape(_first(r.res, KEYS["oe"]).get("density_per_deg")) == np.shape(dens)]
        m = np.mean(mats, axis=0)
        im = a.pcolormesh(oe["strain_edges"], oe["theta_edges_deg"], m.T, cmap="viridis", shading="flat")
        fig.colorbar(im, ax=a, label="probability density (1/deg)")
        a.set_xlabel(xlab)
        a.set_ylabel(r"orientation $\theta$ (deg)")
        a.set_title(f"{tr[0].sample}: orientation distribution ({len(mats)} run{'s' if len(mats) > 1 else ''})", fontsize=10)
    for what, axis, c, lab in (("theta_av_deg", b, "tab:blue", r"$\theta_{av}$ (deg)"), ("S", None, "tab:red", "S")):
        x, v, e, n = transient_curve(tr, what)
        if not len(x):
            continue
        axis = axis or b.twinx()
        axis.errorbar(x, v, np.nan_to_num(e), fmt="o-", ms=4, color=c, capsize=2, label=f"{lab} (N = {n})")
        if what == "S":  # each run's relaxation fit (the alignment strain of band qualification): the stored one
            fits = transient_fits(tr)
            g = np.linspace(0.0, float(x[-1]), 200)
            for src, ls, text in (("results.json", "--", "results.json"),
                                  ("refitted", ":", "refitted: no alignment_fit")):
                mine = [f for f in fits if f["source"] == src]
                for i, f in enumerate(mine):
                    axis.plot(g, f["S_inf"] - (f["S_inf"] - f["S_0"]) * np.exp(-g / f["gamma_align"]), ls, color=c, lw=0.8,
                              alpha=0.7, label=(r"fits: $\gamma_{align}$ = " + ", ".join(f"{q['gamma_align']:.2g}" for q in mine)
                                                + f" ({text})") if i == 0 else None)
            unfitted = sum(f["source"] == "not fitted" for f in fits)
            if unfitted:
                axis.plot([], [], " ", label=f"{unfitted} run(s) without a resolved fit")
        axis.set_ylabel(lab, color=c)
        axis.legend(fontsize=8, loc="center right" if what == "S" else "upper right")
    eq = equilibrium_strain(tr)
    if eq is not None:
        b.axvline(eq[0], color="k", ls=":")
    b.set_xlabel(xlab)
    b.set_title("from the isotropic start" + (f"; dotted: equilibrium at strain {eq[0]:.1f} ({eq[0] / neighbour_strain:.1f} neighbours)"
                                              if eq is not None else "") + (f"\n{left_text} left out" if left else ""), fontsize=9)
    b.grid(alpha=0.3)
    return _save(fig, path)


def _torque_excess(run: Run) -> tuple[np.ndarray, np.ndarray] | None:
    cur = _first(run.res, KEYS["torque.curve"])
    if not isinstance(cur, dict) or not cur.get("strain"):
        return None
    M = _first(cur, KEYS["torque.M"])
    ref = _first(cur, KEYS["torque.ref"])
    if M is None or ref is None:
        return None
    x = np.asarray(cur["strain"], float)
    y = np.asarray([np.nan if v is None else v for v in M], float) - np.asarray([np.nan if v is None else v for v in ref], float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2 or np.any(np.diff(x[ok]) <= 0):
        return None
    return x[ok], y[ok]


# strain bins of the torque-excess figure: a quarter strain unit up to 2 (the paper's gamma_trans is
# 0.4-1.6), then one unit (the plateau); per bin the mean of the excess rows and, as error, the
# fit's per-point error sigma sqrt(2 tau_int) / sqrt(rows) (the excess's own noise on the plateau)
EXCESS_FINE, EXCESS_FINE_TO, EXCESS_COARSE = 0.25, 2.0, 1.0


def excess_bins(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The run's M~ - M~_ref binned in local strain: (bin centres, means, errors). The error is
    sigma sqrt(2 tau_int) / sqrt(rows in the bin) (correlated rows count as 1 / (2 tau_int)
    independent ones), sigma sqrt(2 tau_int) being torque.fit.per_point_sigma (the excess's noise on
    the plateau) or, where the run has no such record (a failed fit, an older run), the same from the
    later half of the run's own excess rows with a line fitted out (transient.plateau_noise); NaN with
    fewer than 16 rows there."""
    cur = _torque_excess(run)
    if cur is None:
        return None
    x, y = cur
    sig = _num(_get(run.res, "torque.fit.per_point_sigma"))
    if sig is None:
        sig = _point_sigma(x[len(x) // 2:], y[len(y) // 2:])
    edges = np.r_[np.arange(0.0, EXCESS_FINE_TO, EXCESS_FINE),
                  np.arange(EXCESS_FINE_TO, math.floor(float(x.max())) + 1.0 + EXCESS_COARSE, EXCESS_COARSE)]
    idx = np.searchsorted(edges, x, side="right") - 1
    mids, means, errs = [], [], []
    for i in range(len(edges) - 1):
        yi = y[idx == i]
        if not len(yi):
            continue
        mids.append(0.5 * (edges[i] + edges[i + 1]))
        means.append(float(np.mean(yi)))
        errs.append(sig / math.sqrt(len(yi)) if sig is not None else math.nan)
    return np.asarray(mids), np.asarray(means), np.asarray(errs)


def _point_sigma(x: np.ndarray, y: np.ndarray) -> float | None:
    """sigma sqrt(2 tau_int) of rows y at strains x (a line fitted out: transient.plateau_noise, the
    noise the fit's per_point_sigma comes from): the per-row error of correlated rows; None with
    fewer than 16 rows."""
    if len(y) < 16:
        return None
    nz = plateau_noise(x, y, float(x[0]))
    v = math.sqrt(nz.S / nz.spacing)
    return v if math.isfinite(v) and v > 0 else None


def excess_points(rs: list[Run]) -> tuple[np.ndarray, list[Value]]:
    """The seeds' binned excesses combined per bin (paper.combine: the mean, its error the larger of
    the seed standard error and the runs' mean own error / sqrt(N)), over every bin any run has,
    each from the runs that have it (Value.n: how many; runs of other lengths or with gaps)."""
    per = [b for b in (excess_bins(r) for r in rs) if b is not None]
    if not per:
        return np.array([]), []
    centres = sorted(set().union(*[set(np.round(m, 6)) for m, _, _ in per]))
    vals = []
    for c in centres:
        pairs = []
        for m, v, e in per:
            j = np.flatnonzero(np.isclose(m, c, rtol=0.0, atol=1e-6))
            if len(j):
                pairs.append((float(v[j[0]]), None if not math.isfinite(e[j[0]]) else float(e[j[0]])))
        vals.append(combine(pairs))
    return np.asarray(centres, float), vals


def plot_torque_excess(runs: list[Run], path: Path) -> str | None:
    """M~ - M~_mustard against local strain per sample and rate, binned (EXCESS_* bins) with errors,
    seeds combined, and the fitted (M~_max - 1) exp(-gamma / gamma_trans) of the seed-combined
    M_max/M_inf and gamma_trans (the values of points.json), from the fit's start. Top: linear, with
    zero (a deficit shows as such); bottom: log-lin of the positive bins, as the paper's Fig. 5b."""
    el = [r for r in runs if r.material != "spheres"]
    samples = sorted({(r.material, r.aspect) for r in el}, key=lambda s: (s[0], s[1] or 0))
    oms = sorted({r.omega for r in el if r.omega is not None}, reverse=True)
    fig, ax = _fig(7.5, 6.4, 2, 1, sharex=True)
    a, b = ax[0][0], ax[1][0]
    drawn, top, logged = 0, 0.0, 0
    for (mat, ar, om), rs in group(el).items():
        x, vals = excess_points(rs)
        if not len(x):
            continue
        y = np.array([v.value for v in vals], float)
        e = np.array([np.nan if v.error is None else v.error for v in vals], float)
        c = f"C{samples.index((mat, ar)) % 10}"
        mk = "osD^v"[oms.index(om) % 5] if om in oms else "o"  # marker: the rate; colour: the sample
        n_lo, n_hi = min(v.n for v in vals), max(v.n for v in vals)
        a.errorbar(x, y, np.nan_to_num(e), fmt=mk, ms=4, color=c, capsize=2, lw=1,
                   label=f"{mat} L/d {ar:g}, {om:g} rad/s (N = {n_hi if n_lo == n_hi else f'{n_lo}-{n_hi} by bin'})")
        pos = y > 0
        if pos.any():
            lo = np.minimum(np.nan_to_num(e[pos]), 0.9 * y[pos])  # a bar crossing zero is cut at 0.1 y on the log axis
            b.errorbar(x[pos], y[pos], [lo, np.nan_to_num(e[pos])], fmt=mk, ms=4, color=c, capsize=2, lw=1)
            top = max(top, float(np.max(y[pos])))
            logged += 1
        mm = combine([_q(r.res, KEYS["M_max_over_M_inf"]) for r in rs])
        gt = combine([_q(r.res, KEYS["gamma_trans"]) for r in rs])
        f0 = [_num(_get(r.res, "torque.fit.from_strain")) for r in rs]
        f0 = [v for v in f0 if v is not None]
        if mm.value is not None and gt.value is not None and gt.value > 0:
            g = np.linspace(min(f0) if f0 else float(x[0]), float(x[-1]), 200)
            amp = mm.value - 1.0
            fit = amp * np.exp(-g / gt.value)
            lab = f"fit: M~_max = {_pm(mm.value, mm.error, '.2f', '.2f')}, gamma_trans = {_pm(gt.value, gt.error, '.2f', '.2f')}"
            a.plot(g, fit, "-", color=c, lw=1.2, alpha=0.8, label=lab)
            if amp > 0:
                b.semilogy(g, fit, "-", color=c, lw=1.2, alpha=0.8)
        drawn += 1
    if not drawn:
        return None
    a.axhline(0.0, color="k", lw=0.8)
    a.set_ylabel(r"$\widetilde M - \widetilde M_{mustard}$")
    a.set_title("Torque excess over the mustard reference (binned, seeds combined; lines: the fits)", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=7)
    b.set_yscale("log")
    if logged:
        b.set_ylim(bottom=1e-2 * top, top=2.0 * top)  # two decades below the largest excess
    else:
        b.text(0.5, 0.5, "no positive excess in any bin", transform=b.transAxes, ha="center", va="center")
    b.set_xlabel("local strain")
    b.set_ylabel("positive bins (log)")
    b.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_gamma_trans(points: list[dict], path: Path) -> str | None:
    el = [p for p in _elongated(points) if _V(p.get("gamma_trans")).value is not None]
    if not el:
        return None
    fig, ax = _fig(6.4, 4.4)
    a = ax[0][0]
    oms = sorted({p["omega_rad_s"] for p in el}, reverse=True)
    for mat in ("rice", "cylinders", "pegs"):
        for k, om in enumerate(oms):
            ps = [p for p in el if p["material"] == mat and p["omega_rad_s"] == om]
            if ps:
                a.errorbar([p["aspect_ratio"] for p in ps], [_V(p["gamma_trans"]).value for p in ps],
                           [_V(p["gamma_trans"]).error or 0 for p in ps], fmt="os^D"[k % 4], ms=6, color=COLOURS[mat], capsize=3,
                           label=f"{mat}, {om:g} rad/s")
    xs = np.linspace(1, 5.5, 50)
    a.plot(xs, 0.4 * (xs - 1), "k--", label="paper: 0.4 (L/d - 1), rice")
    a.set_xlabel("aspect ratio L/d")
    a.set_ylabel(r"$\gamma_{trans}$ (strain)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    return _save(fig, path)


def plot_mmax(points: list[dict], path: Path) -> str | None:
    el = [p for p in _elongated(points) if _V(p.get("M_max_over_M_inf")).value is not None]
    if not el:
        return None
    fig, ax = _fig(7.0, 4.4)
    a = ax[0][0]
    labels = sorted({(p["material"], p["aspect_ratio"]) for p in el}, key=lambda s: (s[0], s[1]))
    oms = sorted({p["omega_rad_s"] for p in el}, reverse=True)
    for k, om in enumerate(oms):
        ps = [p for p in el if p["omega_rad_s"] == om]
        xs = [labels.index((p["material"], p["aspect_ratio"])) + 0.12 * (k - (len(oms) - 1) / 2) for p in ps]
        a.errorbar(xs, [_V(p["M_max_over_M_inf"]).value for p in ps], [_V(p["M_max_over_M_inf"]).error or 0 for p in ps],
                   fmt="os^D"[k % 4], ms=6, color=OMEGA_COLOURS[k % len(OMEGA_COLOURS)], capsize=3, label=f"{om:g} rad/s")
    a.axhline(1.5, color="k", ls="--", label="paper: about 1.5")
    a.set_xticks(range(len(labels)), [f"{m}\nL/d {ar:g}" for m, ar in labels], fontsize=8)
    a.set_xlim(-0.6, len(labels) - 0.4)
    a.set_ylabel(r"$M_{max}/M_\infty$")
    a.grid(alpha=0.3, axis="y")
    a.legend(fontsize=8)
    return _save(fig, path)


# ----------------------------------------------------------------------------- the whole set


def _fmt(x: Any, f: str = ".3g") -> str:
    return "-" if x is None else (f"{x:{f}}" if isinstance(x, (int, float)) else str(x))


def claims_markdown(rows: list[dict]) -> str:
    out = ["| claim | paper | ours | rule | statistic | verdict | what a disagreement says |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        ours = NOT_MEASURED if r["ours"] is None else (_fmt(r["ours"]) + (f" +- {_fmt(r['ours_error'], '.2g')}" if r["ours_error"] is not None else "")
                                                     + (f" ({r.get('ours_label')})" if r.get("ours_label") else "") + (f", N = {r['n_runs']}" if r["n_runs"] else ""))
        st = r["statistic"] or {}
        stat = ", ".join(f"{k} = {_fmt(v)}" for k, v in st.items() if k in ("z", "p", "chi2", "dof", "threshold")) or "-"
        out.append(f"| {r['claim']} | {r['paper']} | {ours} | {r['rule']} | {stat} | **{r['verdict']}** | {r['note'] or '-'} |")
    return "\n".join(out)


def make_paper(paths: list[str | Path], out: str | Path, *, k: float = K_ALIGN, neighbour_strain: float = NEIGHBOUR_STRAIN,
               target: float = TARGET_DEG, label: str | None = None, command: str | None = None,
               check_sigmas: float = CHECK_SIGMAS, check_reference: dict | None = None) -> dict:
    """Read the runs, write the figures, claims.json, bands.json, budget.json, checks.json,
    error_vs_time.json and README.md into out."""
    for name, v, unit in (("--k", k, "strain units"), ("--neighbour-strain", neighbour_strain, "strain units"),
                          ("--target", target, "deg"), ("--check-sigmas", check_sigmas, "standard errors")):
        if not (math.isfinite(v) and v > 0):  # nan and inf pass a plain v <= 0
            raise PaperError(f"{name} {v:g}: must be a finite number > 0 ({unit}); e.g. --k 3, --neighbour-strain 1, "
                             "--target 0.5, --check-sigmas 2 (the defaults)")
    ref = {**CHECK_REFERENCE, **(check_reference or {})}
    bad = [k_ for k_ in ref if k_ not in CHECK_KEYS]
    if bad:
        raise PaperError(f"--check-reference {bad[0]}: not a checked key; allowed: {', '.join(CHECK_KEYS)} (e.g. run.dt_fraction=0.1)")
    bad = [k_ for k_, v in ref.items() if not (v is None and k_ in CHECK_NULLABLE) and not (v is not None and math.isfinite(v) and v > 0)]
    if bad:
        raise PaperError(f"--check-reference {bad[0]}={ref[bad[0]]:g}: must be a finite number > 0 (e.g. run.dt_fraction=0.1, "
                         "material.youngs_modulus=5e6 in Pa)")
    all_runs = find_runs(paths)
    groups = find_checks(all_runs, ref)
    runs, check_only = split_checks(all_runs, groups)
    checks = check_table(groups, check_sigmas, ref)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = point_table(runs)
    figs: dict[str, str | None] = {
        "rate_theta_S_vs_shear_rate.png": plot_rate(runs, out / "rate_theta_S_vs_shear_rate.png", "band.gamma_dot", k, neighbour_strain),
        "rate_theta_S_vs_I.png": plot_rate(runs, out / "rate_theta_S_vs_I.png", "band.I", k, neighbour_strain),
        "theta_S_vs_aspect.png": plot_theta_vs_aspect(points, out / "theta_S_vs_aspect.png"),
        "theta_vs_S.png": plot_theta_vs_S(points, out / "theta_vs_S.png"),
        "orientation_transient.png": plot_orientation_transient(runs, out / "orientation_transient.png", neighbour_strain),
        "torque_excess.png": plot_torque_excess(runs, out / "torque_excess.png"),
        "gamma_trans_vs_aspect.png": plot_gamma_trans(points, out / "gamma_trans_vs_aspect.png"),
        "M_max_ratio.png": plot_mmax(points, out / "M_max_ratio.png"),
    }
    evt = error_vs_time(runs, groups, target)
    figs["error_vs_time.png"] = plot_error_vs_time(evt, out / "error_vs_time.png", target)
    for name, p in figs.items():  # a figure without data this time: no stale file from an earlier set
        if p is None and (out / name).exists():
            (out / name).unlink()
    rows = claims(runs, points, k=k, neighbour_strain=neighbour_strain, checks=checks, check_sigmas=check_sigmas, check_reference=ref)
    bands = [qualify_bands(r, k, neighbour_strain) for r in runs]
    budget = time_budget(runs, target)
    in_checks = {str(r.dir) for g in groups for r in g.runs}
    inputs = [{"run": r.id, "dir": str(r.dir), "sample": r.sample, "omega_rad_s": r.omega, "seed": r.seed, "device": r.device,
               "wall_s": r.value("wall_s")[0],
               "use": "checks only" if str(r.dir) in check_only else ("figures and checks" if str(r.dir) in in_checks else "figures")}
              for r in all_runs]
    meta = {"inputs": inputs, "k_alignment": k, "neighbour_strain": neighbour_strain, "target_deg": target,
            "sigmas": SIGMAS, "p_trend": P_TREND, "label": label, "command": command, "check_sigmas": check_sigmas,
            "check_reference": ref, "min_window_tau": MIN_WINDOW_TAU}
    (out / "claims.json").write_text(json.dumps({"meta": meta, "claims": rows}, indent=1, default=float))
    (out / "points.json").write_text(json.dumps(points, indent=1, default=float))
    (out / "bands.json").write_text(json.dumps(bands, indent=1, default=float))
    (out / "budget.json").write_text(json.dumps(budget, indent=1, default=float))
    (out / "checks.json").write_text(json.dumps({"meta": {"reference": ref, "sigmas": check_sigmas, "keys": CHECK_KEYS,
                                                          "ignored": CHECK_IGNORED}, "groups": checks}, indent=1, default=float))
    (out / "error_vs_time.json").write_text(json.dumps({"meta": {"target_deg": target, "min_window_tau": MIN_WINDOW_TAU,
                                                                 "model": "error(f) = error / sqrt(f), wall(f) = fixed + f x window wall; "
                                                                          "f: every run's averaging window times f"},
                                                        "series": evt}, indent=1, default=float))
    (out / "README.md").write_text(readme(meta, rows, points, bands, budget, figs, checks, evt))
    return {"figures": {k_: v for k_, v in figs.items() if v}, "claims": rows, "bands": bands, "budget": budget, "points": points,
            "checks": checks, "error_vs_time": evt}


def readme(meta: dict, rows: list[dict], points: list[dict], bands: list[dict], budget: list[dict], figs: dict,
           checks: list[dict] | None = None, evt: list[dict] | None = None) -> str:
    L = ["# The paper's figure set (generated: do not edit by hand)", ""]
    if meta.get("label"):
        L += [meta["label"], ""]
    L += [f"Regenerate: `{meta.get('command') or 'splitcell paper RUN_DIRS --out docs/paper'}` (from results.json, "
          "summary.json and campaign_run.json of the runs; docs/paper.md describes the rules).", "",
          "## Inputs", "", "| run | sample | Omega (rad/s) | seed | device | wall (s) | used for |", "| --- | --- | --- | --- | --- | --- | --- |"]
    L += [f"| {i['run']} | {i['sample']} | {_fmt(i['omega_rad_s'])} | {_fmt(i['seed'])} | {i['device']} | {_fmt(i['wall_s'], '.0f')} | "
          f"{i.get('use', 'figures')} |" for i in meta["inputs"]]
    L += ["", "## The paper's statements", "",
          f"Agreement rules: values within {meta['sigmas']:g} combined standard errors (the paper's 'about' values carry one "
          f"unit of their last digit); trends one-sided with p < {meta['p_trend']:g}. Seeds of one point: mean +- standard "
          "error over N seeds; one seed keeps the run's own error. 'not measured' means the runs lack the data.", "",
          claims_markdown(rows), "", "## Figures", ""]
    for name, p in figs.items():
        L.append(f"- `{name}`" + ("" if p else ": not drawn (no data)"))
    L += ["", "## Points (seed-combined)", "",
          "optical: the surface tracers (orientation.surface_optical, like the camera); surface / bulk: the layers' order "
          "tensor of every grain (like the X-ray surface region and bulk).", "",
          "| sample | Omega | N | optical theta_av (deg) | surface theta_av (deg) | bulk theta_av (deg) | optical S | surface S | bulk S | "
          "surface D | bulk D | gamma_trans | M_max/M_inf (fit) | M_max/M_inf (measured) |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in points:
        L.append(f"| {p['material']} L/d {_fmt(p['aspect_ratio'])}{' (**' + p['warning'] + '**)' if p.get('warning') else ''} | "
                 f"{_fmt(p['omega_rad_s'])} | {len(p['runs'])} | "
                 + " | ".join(_V(p[c]).text() for c in ("optical_theta", "surface_theta", "bulk_theta", "optical_S", "surface_S", "bulk_S",
                                                         "surface_D", "bulk_D", "gamma_trans", "M_max_over_M_inf", "M_max_measured")) + " |")
    L += ["", f"## Band qualification (k = {meta['k_alignment']:g} alignment strains in the steady window)", "",
          "| run | alignment strain (source) | required strain | bands qualifying | extra wall for all bands (s) |", "| --- | --- | --- | --- | --- |"]
    for b in bands:
        L.append(f"| {b['run']} | {_fmt(b['alignment_strain'])} ({b['alignment_source']}) | {_fmt(b['required_strain'])} | "
                 f"{b['qualifying']} of {b['of']} | {'>= ' if b.get('costs_are_lower_bounds') else ''}{_fmt(b['extra_wall_s_all_bands'], '.0f')} ({b['device']}) |")
    L += ["", f"## Error against run time (theta_av to +-{meta['target_deg']:g} deg, error ~ 1/sqrt(steady window))", "",
          "| sample | Omega | layer | theta_av (deg) | N | wall now (s) | wall needed (s) | met |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for b in budget:
        L.append(f"| {b['material']} L/d {_fmt(b['aspect_ratio'])} | {_fmt(b['omega_rad_s'])} | {b['layer']} | {_V(b['theta_av_deg']).text()} | "
                 f"{b['n_runs']} | {_fmt(b.get('wall_s_now'), '.0f')} | {_fmt(b.get('wall_s_needed'), '.0f')} | {b.get('met', b['status'])} |")
    L += checks_markdown(checks or [], meta) + evt_markdown(evt or [], meta)
    return "\n".join(L) + "\n"


def checks_markdown(checks: list[dict], meta: dict) -> list[str]:
    ref = meta.get("check_reference") or CHECK_REFERENCE
    ks = meta.get('check_sigmas', CHECK_SIGMAS)
    L = ["", f"## Checks of the cost-saving choices (insensitive: |z| <= the Student-t threshold for a two-sided {2 * norm.sf(ks):.2%}, {ks:g} normal sigma)", "",
         "Runs that differ from a reference (" + ", ".join(f"{k} = {_ref_text(v)}" for k, v in ref.items()) + ") only in one of these keys "
         "and the seed (their scene.yaml compared); campaigns/paper_checks.yaml makes them. Errors: each variant's seed mean +- "
         "max(seed sd pooled over the check's variants, the runs' mean own error) / sqrt(N); combined error sqrt(e_ref^2 + e_var^2) "
         "(the runs are independent fills: same seed and protocol, but the trajectories part with dt or E); z judged against the "
         "Student-t quantile at the pooled degrees of freedom (the threshold column); one seed per variant: no pooled scatter "
         "and no verdict (the own errors leave out the fill scatter; z on them is listed, no threshold or p)."]
    if not checks:
        return L + ["", "No such runs among the inputs: not measured (`splitcell campaign campaigns/paper_checks.yaml`)."]
    for g in checks:
        L += ["", f"### {g['sample']}", ""]
        if g.get("reference") is None:
            L.append(g["note"])
            continue
        L += ["| check | variant | quantity | reference | variant | difference | z | threshold (dof) | verdict |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for c in g["comparisons"]:
            for q in c["quantities"].values():
                d = "-" if q.get("difference") is None else _fmt(q["difference"]) + (f" +- {_fmt(q['error'], '.2g')}" if q.get("error") else "")
                L.append(f"| {c['check']} | {c['variant']} | {q['label']} ({q['unit']}) | {_V(q['reference']).text()} | "
                         f"{_V(q['variant']).text()} | {d} | {_fmt(q.get('z'), '.2f')} | "
                         + (f"{q['threshold']:.2f} ({q['dof']})" if q.get("threshold") is not None else "-") + f" | **{q['verdict']}** |")
        L += ["", "| run | dt_fraction | E (Pa) | compaction dt_fraction | dt (s) | steps | loop wall (s) | time to result (s) | "
              "wall s per simulated s | max overlap / d | device |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in g["costs"]:
            cdt = "run's" if r.get("compaction_dt_fraction") is None else _fmt(r["compaction_dt_fraction"])
            L.append(f"| {r['run']} | {_fmt(r['dt_fraction'])} | {_fmt(r['youngs_modulus_Pa'])} | {cdt} | {_fmt(r['dt_s'])} | {_fmt(r['steps'], '.0f')} | "
                     f"{_fmt(r['wall_s'], '.0f')} | {_fmt(r['time_to_result_s'], '.0f')} | {_fmt(r['wall_per_sim_s'])} | "
                     f"{_fmt(r['max_overlap_ratio'])} | {r['device']} |")
    return L


def evt_markdown(evt: list[dict], meta: dict) -> list[str]:
    t = meta["target_deg"]
    devs = sorted({d for s in evt for q in s["quantities"].values() for d in q["devices"]})
    L = ["", "## Error against wall time (error_vs_time.png, error_vs_time.json)", "",
         f"Each series' error scaled as 1/sqrt(window) (every run's averaging window times f), its wall time to result as "
         f"the fixed part (setup, preparation, transient, analysis) plus f x the window's wall (window x the run's wall s per "
         f"simulated s). Valid once the window is >= {meta.get('min_window_tau', MIN_WINDOW_TAU):g} autocorrelation strains "
         "(the 'valid from f' column; '-' where tau is not recorded). **The costs are those of the cards the runs record: "
         + (", ".join(devs) if devs else "none") + ".**", "",
         f"| series | quantity | error now | wall now (s) | valid from f | f for +-{t:g} deg | wall for +-{t:g} deg (s), set by |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in evt:
        for q in s["quantities"].values():
            tg = q.get("target") or {}
            L.append(f"| {s['label']} | {q['label']} ({q['unit']}) | {_fmt(q.get('error_now'), '.2g')} | {_fmt(q.get('wall_s_now'), '.0f')} | "
                     f"{_fmt(q.get('valid_from_factor'), '.2g')} | {_fmt(tg.get('window_factor'), '.2g')} | "
                     + (f"{tg['wall_s']:.0f}, {tg['set_by']} |" if tg else "- |"))
    return L


def main_paper(paths: list[str], out: str, *, k: float, neighbour_strain: float, target: float, label: str | None, command: str,
               check_sigmas: float = CHECK_SIGMAS, check_reference: dict | None = None) -> int:
    res = make_paper(paths, out, k=k, neighbour_strain=neighbour_strain, target=target, label=label, command=command,
                     check_sigmas=check_sigmas, check_reference=check_reference)
    for p in res["points"]:
        if p.get("warning"):
            print(f"warning: {p['material']} L/d {p['aspect_ratio']} at {p['omega_rad_s']} rad/s: {p['warning']}", file=sys.stderr)
    n = {v: sum(r["verdict"] == v for r in res["claims"]) for v in ("agree", "disagree", INCONCLUSIVE, NOT_MEASURED)}
    print(f"{len(res['figures'])} figure(s), {len(res['claims'])} claims ({n['agree']} agree, {n['disagree']} disagree, "
          f"{n[INCONCLUSIVE]} inconclusive, {n[NOT_MEASURED]} not measured) -> {out}/README.md")
    for g in res["checks"]:
        verdicts = [q["verdict"] for c in g["comparisons"] for q in c["quantities"].values()]
        print(f"checks at {g['sample']}: {len(g['comparisons'])} variant(s) against the reference, "
              f"{verdicts.count('insensitive')} insensitive, {verdicts.count('sensitive')} sensitive"
              + (f", {verdicts.count(NO_SCATTER)} without a verdict (one seed per variant)" if NO_SCATTER in verdicts else "")
              + (f"; {g['note']}" if g.get("note") else ""))
    return 0
