"""Analysis of a run folder, through its cell: results.json and plots; and the comparison of runs.

`analyze_run(run_dir)` asks the run's cell (geometry.cell of the saved scene) for its `analyze`:
the split-bottom cell's measurements live in cells/split_bottom_analysis.py (ShearZone, Bands,
Order, Torque, Orientation), every other cell's in its own cells/<name>_analysis.py. Each writes
RUN_DIR/results.json and PNG plots in RUN_DIR/plots/ and returns the results.
`compare_runs(run_dirs, out_dir)` gathers several runs into theta_av against L/d and against S.

Every quantity is a dict {"value", "error", "unit"} (SI units; angles in degrees), with
"method" where the error method is not the default. docs/measurements.md lists every key.

The names that lived here before the move stay importable from here (re-exports below).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .cells import cell_named
from .cells.split_bottom_analysis import (  # noqa: F401 (re-exported: the old place)
    BOOTSTRAP, MIN_BIN_COUNT, MIN_TRACERS_FIT, MIN_WIDTH_DEG, SIGMA_FLOOR, STRAIN_BINS, THETA_EDGES,
    Bands, Measurement, Order, Orientation, Profile, Run, ShearZone, Torque, TorqueCurve, Tracers,
    _band_mean, _band_propagated, _block_sums, _exp_model, _exp_model_ref, _fd_borders, _fd_rate,
    _gauss, _gauss_jac, _profile, _propagate, _read_table, _resolve_reference, _smooth, _torque_curve,
    _tracer_stats, _tracers, bands_section, erf_profile, fit_erf, fit_theta, fitted_borders,
    fitted_shear_rate, load_run, order_section, orientation_section, shear_zone, torque_section,
)
from .drive import effective_time  # noqa: F401
from .order import moment_from_sums as _moment_from_sum  # noqa: F401 (the old private names)
from .order import order_from_axes, order_parameters, order_tensor, wrap_deg  # noqa: F401
from .quantities import clean as _clean
from .quantities import finite as _f  # noqa: F401
from .quantities import json_default as _json_default  # noqa: F401
from .quantities import not_fitted as _not_fitted  # noqa: F401
from .quantities import quantity as _q  # noqa: F401
from .quantities import rounded_list as _list  # noqa: F401
from .stats import jackknife as _jackknife  # noqa: F401
from .scene import diff_keys
from .stats import max_err as _max_err  # noqa: F401
from .stats import se as _se  # noqa: F401
from .runfolder import AnalysisError, cell_of_run as _cell_of, scene_get as _scene_get  # noqa: F401
from .steady import N_BLOCKS, MIN_BLOCKS, Window, steady_window  # noqa: F401


# --------------------------------------------------------------------------- analyze_run


def analyze_run(
    run_dir: str | Path,
    *,
    reference: str | Path | None = None,
    bands: int | None = None,
    plots: bool = True,
    steady_fraction: float | None = None,
    write: bool = True,
) -> dict:
    """Analyse a run folder through its cell's `analyze`; write RUN_DIR/results.json and
    RUN_DIR/plots/*.png; return the results.

    reference: run folder of the reference torque transient, subtracted from M~ (split bottom;
        default: measurements.torque_reference); relative paths are taken from RUN_DIR.
    bands: number of surface bands (split bottom; default: measurements.bands.count, 15).
    plots: write the PNG plots.
    steady_fraction: override measurements.steady_fraction (the last fraction of the samples).
    write: write results.json (off for re-analyses such as the convergence ladder).
    A cell ignores the options it has no use for.
    """
    return cell_named(_cell_of(run_dir)).analyze(run_dir, reference=reference, bands=bands, plots=plots,
                                                 steady_fraction=steady_fraction, write=write)


# --------------------------------------------------------------------------- compare_runs


def _wmean(items) -> tuple[float | None, float | None, int]:
    """Inverse-variance weighted mean of (value, error) pairs; error: the larger of the internal
    1/sqrt(sum w) and the scatter std/sqrt(n)."""
    v = np.array([x[0] for x in items if x[0] is not None and x[1] is not None and x[1] > 0], float)
    e = np.array([x[1] for x in items if x[0] is not None and x[1] is not None and x[1] > 0], float)
    if len(v) == 0:
        return None, None, 0
    w = 1 / e**2
    mean = float(np.sum(w * v) / np.sum(w))
    err = math.sqrt(1 / np.sum(w))
    if len(v) >= 2:
        err = max(err, float(np.std(v, ddof=1) / math.sqrt(len(v))))
    return mean, err, len(v)


COMPARE_COLUMNS = [
    "run", "scene", "shape", "aspect_ratio",
    "surface_theta_av_deg", "surface_theta_av_err", "surface_S", "surface_S_err",
    "bulk_theta_av_deg", "bulk_theta_av_err", "bulk_S", "bulk_S_err",
    "bands_theta_av_deg", "bands_theta_av_err", "bands_S", "bands_S_err", "bands_used",
    "surface_optical_theta_av_deg", "surface_optical_theta_av_err", "bulk_xray_theta_av_deg", "bulk_xray_theta_av_err",
]


def _compare_row(res: dict, run_dir: Path) -> dict:
    row = {k: None for k in COMPARE_COLUMNS}
    row.update(run=str(run_dir), scene=res.get("run", {}).get("scene"), shape=res.get("run", {}).get("shape"),
               aspect_ratio=res.get("run", {}).get("aspect_ratio"))
    for layer in ("surface", "bulk"):
        sec = res.get(layer) or {}
        th, S = sec.get("theta_av_deg") or {}, sec.get("S") or {}
        row[f"{layer}_theta_av_deg"], row[f"{layer}_theta_av_err"] = th.get("value"), th.get("error")
        row[f"{layer}_S"], row[f"{layer}_S_err"] = S.get("value"), S.get("error")
    bl = (res.get("bands") or {}).get("bands") or []
    th = [((b.get("tracers") or {}).get("theta_av_deg") or {}) for b in bl]
    ss = [((b.get("tracers") or {}).get("S") or {}) for b in bl]
    mt, et, nt = _wmean([(x.get("value"), x.get("error")) for x in th])
    ms, es, _ = _wmean([(x.get("value"), x.get("error")) for x in ss])
    row.update(bands_theta_av_deg=mt, bands_theta_av_err=et, bands_S=ms, bands_S_err=es, bands_used=nt)
    for name in ("surface_optical", "bulk_xray"):  # the paper's optical surface and X-ray bulk values
        q = _get_q(res, ("orientation", name), "theta_av_deg") or {}
        row[f"{name}_theta_av_deg"], row[f"{name}_theta_av_err"] = q.get("value"), q.get("error")
    return row


def compare_runs(run_dirs, out_dir: str | Path) -> dict:
    """Gather several runs' results.json (analysing runs that have none) into a table of theta_av
    (deg) and S (surface, bulk, band mean) against L/d; write comparison.csv, comparison.json,
    theta_vs_aspect.png and theta_vs_S.png in out_dir and return {"rows", "columns", "files"}.

    The band mean is the inverse-variance weighted mean over bands with a fitted theta_av, its
    error the larger of the internal error and the band-to-band scatter / sqrt(n)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for rd in run_dirs:
        rd = Path(rd)
        rj = rd / "results.json"
        res = json.loads(rj.read_text()) if rj.exists() else analyze_run(rd, plots=False)
        rows.append(_compare_row(res, rd))
    with open(out / "comparison.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COMPARE_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    table = {"columns": COMPARE_COLUMNS, "rows": rows, "units": {"theta": "deg", "S": "1", "aspect_ratio": "1 (L/d)"},
             "band_mean": "inverse-variance weighted mean over bands; error: larger of internal and scatter/sqrt(n)"}
    (out / "comparison.json").write_text(json.dumps(_clean(table), indent=1))
    from .plots import plot_comparison

    files = {"csv": str(out / "comparison.csv"), "json": str(out / "comparison.json")}
    files.update(plot_comparison(rows, out))
    table["files"] = files
    return table


# --------------------------------------------------------------------------- seed ensembles

ENSEMBLE_VALUES = [  # (name, section path, key, unit): scalars combined over seeds
    ("M_inf_Nm", ("torque",), "M_inf_Nm", "N m"),
    ("M_inf_corrected_Nm", ("torque",), "M_inf_corrected_Nm", "N m"),
    ("gamma_trans", ("torque",), "gamma_trans", "1"),  # a strain
    ("M_max_over_M_inf", ("torque",), "M_max_over_M_inf", "1"),
    ("M_max_measured", ("torque",), "M_max_measured", "1"),
    ("gamma_trans_raw", ("torque", "raw"), "gamma_trans", "1"),
    ("M_max_fit_raw", ("torque", "raw"), "M_max_fit", "1"),
    ("alignment_strain", ("orientation_evolution",), "alignment_strain", "1"),  # a strain: the S relaxation fit
    ("surface_optical_theta_av_deg", ("orientation", "surface_optical"), "theta_av_deg", "deg"),
    ("bulk_xray_theta_av_deg", ("orientation", "bulk_xray"), "theta_av_deg", "deg"),
    ("surface_S", ("surface",), "S", "1"),
    ("surface_D", ("surface",), "D", "1"),
    ("surface_theta_av_deg", ("surface",), "theta_av_deg", "deg"),
    ("bulk_S", ("bulk",), "S", "1"),
    ("bulk_D", ("bulk",), "D", "1"),
    ("bulk_theta_av_deg", ("bulk",), "theta_av_deg", "deg"),
    ("R_c_m", ("shear_zone",), "R_c_m", "m"),
    ("W_m", ("shear_zone",), "W_m", "m"),
    ("packing_fraction_bulk", ("shear_zone",), "packing_fraction_bulk", "1"),  # over the steady window
    # the state the drive starts from (summary.json drive_start, copied into results.json)
    ("drive_start_packing_fraction_bulk", ("drive_start",), "packing_fraction_bulk", "1"),
    ("drive_start_S", ("drive_start", "order"), "S", "1"),
    ("drive_start_lz2", ("drive_start", "order"), "lz2", "1"),
]


def _get_q(res: dict, path: tuple, key: str, unit: str = "1") -> dict | None:
    """The quantity at path/key: a {value, ...} mapping, or a bare number (drive_start.order.S) given `unit`."""
    sec = res
    for p in path:
        sec = sec.get(p) if isinstance(sec, dict) else None
    q = sec.get(key) if isinstance(sec, dict) else None
    if isinstance(q, (int, float)) and not isinstance(q, bool):
        return {"value": float(q), "unit": unit}
    return q if isinstance(q, dict) and "value" in q else None


def _scene_of(run_dir: Path) -> dict:
    from .runfolder import run_scene

    scene = run_scene(run_dir)
    if scene is None:
        raise AnalysisError(f"ensemble: {run_dir} has neither run.h5 nor scene.yaml: the scene of the run is unknown")
    return scene


def _scene_without_seed(scene: dict) -> dict:
    """The scene less what may differ between the seeds of one point: fill.seed, the name, the
    prose (description, assumptions), the device, the output folder and the torque reference
    (each seed refers to the mustard run of its own seed: a campaign writes ../mustard__seed=N)."""
    sc = json.loads(json.dumps(scene, default=str))
    (sc.get("fill") or {}).pop("seed", None)
    for k in ("name", "description", "assumptions", "device"):
        sc.pop(k, None)
    (sc.get("output") or {}).pop("dir", None)
    (sc.get("measurements") or {}).pop("torque_reference", None)
    return sc


def ensemble_runs(run_dirs, out_dir: str | Path | None = None) -> dict:
    """Combine runs that differ only in the fill seed (and in what _scene_without_seed leaves out):
    the ensemble mean torque curve (the headline: M - dL_z/dt where every run has it, else the
    raw M~) with its standard error over seeds, and every scalar of ENSEMBLE_VALUES as mean +-
    standard error over seeds with N stated (transient.ensemble_curve, ensemble_value). Runs whose
    scenes differ otherwise are refused (AnalysisError naming the keys). Writes ensemble.json and
    ensemble_torque.png in out_dir when given; returns the dict."""
    from .transient import ensemble_curve, ensemble_value

    dirs = [Path(d) for d in run_dirs]
    if len(dirs) < 2:
        raise AnalysisError(f"ensemble: {len(dirs)} run folder(s); give at least 2 runs that differ only in fill.seed")
    scenes = [_scene_of(d) for d in dirs]
    base = _scene_without_seed(scenes[0])
    for d, scene in zip(dirs[1:], scenes[1:]):
        diff = diff_keys(base, _scene_without_seed(scene))
        if diff:
            raise AnalysisError(f"ensemble: {d} differs from {dirs[0]} in more than fill.seed: {', '.join(diff[:8])}; "
                                "combine only the seeds of one point (compare the others with `splitcell compare`)")
    results = []
    for d in dirs:
        rj = d / "results.json"
        results.append(json.loads(rj.read_text()) if rj.exists() else analyze_run(d, plots=False))
    seeds = [(sc.get("fill") or {}).get("seed") for sc in scenes]
    out: dict = {"runs": [str(d) for d in dirs], "seeds": seeds, "n": len(dirs),
                 "error": "standard error over the seeds (sample sd / sqrt(N)); +-se is a Student-t interval of N - 1 degrees of freedom",
                 "values": {}}
    for name, path, key, unit in ENSEMBLE_VALUES:
        qs = [_get_q(r, path, key, unit) for r in results]
        vals = [q.get("value") if q else None for q in qs]
        if all(v is None for v in vals):
            continue
        ev = ensemble_value(vals)
        unit = next((q["unit"] for q in qs if q and q.get("unit")), unit)  # the results' own, else the table's
        out["values"][name] = {"value": ev.mean, "error": ev.se, "unit": unit, "spread": ev.spread, "n": ev.n,
                               "per_run": vals, "text": ev.describe(unit)}
    curves, kinds = [], []
    for r in results:
        cv = (r.get("torque") or {}).get("curve") or {}
        kinds.append("corrected" if cv.get("M_tilde_corrected") else "raw")
    kind = "corrected" if all(k == "corrected" for k in kinds) else "raw"
    for r in results:
        cv = (r.get("torque") or {}).get("curve") or {}
        y = cv.get("M_tilde_corrected") if kind == "corrected" else cv.get("M_tilde")
        if cv.get("strain") and y:
            x, yy = np.array([np.nan if v is None else v for v in cv["strain"]], float), np.array([np.nan if v is None else v for v in y], float)
            ok = np.isfinite(x) & np.isfinite(yy)
            x, yy = x[ok], yy[ok]
            keep = np.concatenate([[True], np.diff(x) > 0]) if len(x) else np.zeros(0, bool)
            curves.append((x[keep], yy[keep]))
    if len(curves) >= 2:
        ec = ensemble_curve(curves)
        out["torque_curve"] = {"curve": kind, "quantity": "M~ - dL_z/dt over its M_inf" if kind == "corrected" else "M~ = M / M_inf (raw disc torque)",
                               "strain": _list(ec.strain), "mean": _list(ec.mean), "se": _list(ec.se), "spread": _list(ec.spread),
                               "n": [int(v) for v in ec.n], "strain_axis": (results[0].get("torque") or {}).get("strain")}
        if kind == "raw" and any(k == "corrected" for k in kinds):
            out["torque_curve"]["note"] = "not every run has angular_momentum_z: the raw curves are combined"
    else:
        out["torque_curve"] = {"note": f"{len(curves)} run(s) with a torque curve: no ensemble curve"}
    out = _clean(json.loads(json.dumps(out, default=_json_default)))
    if out_dir is not None:
        od = Path(out_dir)
        od.mkdir(parents=True, exist_ok=True)
        (od / "ensemble.json").write_text(json.dumps(out, indent=1))
        from .plots import plot_ensemble_torque

        p = plot_ensemble_torque(out, od / "ensemble_torque.png")
        out["files"] = {"json": str(od / "ensemble.json"), **({"torque": p} if p else {})}
    return out
