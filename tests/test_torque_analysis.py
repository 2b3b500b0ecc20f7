"""The torque transient of issue 15 through analyze_run on synthetic run folders (no simulation):
the inertial correction M - dL_z/dt, the plateau's drift test, the paper's fit (gamma_trans,
M~_max fitted and measured), the surface optical and bulk X-ray orientation, seed ensembles and
the campaign's seed averages, and the bands plot's log axis. Every number is recovered from
data generated with it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from splitcell.analysis import AnalysisError, analyze_run, ensemble_runs
from test_analysis import BULK, D, RC_TRUE, SURF, W_TRUE, erf_field, scene_dict, within, write_run

M_INF, AMP, GT = 0.3, 0.5, 0.5  # wall torque M_w = M_INF (1 + AMP exp(-gamma / GT)), nominal strain
T_DRIVE = 0.5  # write_run's drive start, s


def wall(g):
    return M_INF * (1 + AMP * np.exp(-g / GT))


def spin_up(t, L0=0.02, tau=0.3):
    """The grains' L_z spinning up after the drive start (kg m^2/s): its dL_z/dt is up to
    L0 / tau = 0.067 N m, a fifth of the plateau torque, in the raw disc torque."""
    s = np.clip(np.asarray(t) - T_DRIVE, 0, None)
    return L0 * (1 - np.exp(-s / tau))


def test_spin_up_corrected_curve_is_the_wall_torque(tmp_path):
    """drive_torque = wall torque + dL_z/dt (the interval mean the runner writes): the corrected
    curve equals the wall torque row by row, the fit of the corrected curve (the headline)
    recovers gamma_trans and M~_max within its errors, and the raw fit, with the spin-up inside,
    does not."""
    p = write_run(tmp_path / "run", scene_dict(torque=True), seed=21, torque=wall, n_series=400, torque_noise=0.01,
                  with_rows=False, lz=spin_up)
    m_wall = write_run.M_wall[20:]  # the driven rows (write_run: 20 settling rows)
    res = analyze_run(p, plots=True)
    tq = res["torque"]
    assert tq["headline"] == "corrected" and tq["gamma_trans"]["curve"] == "corrected"
    cor = np.array(tq["curve"]["M_corrected_Nm"], float)
    raw = np.array(tq["curve"]["M_Nm"], float)
    assert np.allclose(cor, m_wall, rtol=1e-6, atol=1e-9)
    assert np.max(raw - cor) > 0.15 * M_INF  # the spin-up is in the raw torque
    within(tq["M_inf_corrected_Nm"], M_INF)
    q = tq["M_inf_corrected_Nm"]  # the block cross-check (>= 10 tau_int blocks) agrees with the tau_int error
    assert q["error_blocks"] is not None and 0.5 < q["error_blocks"] / q["error"] < 2.0
    within(tq["gamma_trans"], GT)
    within(tq["M_max_over_M_inf"], 1 + AMP)
    assert tq["gamma_trans"]["error"] < 0.1 * GT
    assert 0.5 < tq["fit"]["chi2_red"] < 2.0
    # the measured M~_max: a smoothed maximum near the start, below the fitted 1.5 (it averages the decay)
    mm = tq["M_max_measured"]
    assert mm["at_strain"] < GT and 1 + 0.5 * AMP < mm["value"] < 1 + AMP + 3 * mm["error"]
    # the raw fit carries the spin-up: its M~_max is high by many errors
    rw = tq["raw"]["M_max_fit"]
    assert rw["value"] - (1 + AMP) > 3 * rw["error"]
    assert tq["corrected"]["plateau"]["found"] and tq["tau_int"]["strain"]["value"] > 0
    assert (p / "plots" / "torque.png").exists()


def test_run_without_angular_momentum_reports_raw_only(tmp_path):
    p = write_run(tmp_path / "run", scene_dict(torque=True), seed=22, torque=wall, n_series=400, with_rows=False)
    tq = analyze_run(p, plots=False)["torque"]
    assert tq["headline"] == "raw" and "M_corrected_Nm" not in tq["curve"]
    assert "angular_momentum_z" in tq["corrected"]["note"] and "M_inf_corrected_Nm" not in tq
    within(tq["gamma_trans"], GT)
    within(tq["M_max_over_M_inf"], 1 + AMP)
    within(tq["M_inf_Nm"], M_INF)


def test_no_plateau_is_said(tmp_path):
    """A torque that keeps rising (10% across the drive) has no plateau: results.json says so and
    the fit carries a warning."""
    p = write_run(tmp_path / "run", scene_dict(torque=True), seed=23, torque=lambda g: M_INF * (1 + 0.015 * g),
                  n_series=400, torque_noise=0.005, with_rows=False)
    tq = analyze_run(p, plots=False)["torque"]
    pl = tq["raw"]["plateau"]
    assert pl["found"] is False and "drift" in pl["reason"] and "no plateau" in pl["note"].lower()
    assert "NO plateau" in tq["M_inf_Nm"]["method"]


def test_flat_torque_has_a_plateau_from_near_the_start(tmp_path):
    p = write_run(tmp_path / "run", scene_dict(torque=True), seed=24, torque=lambda g: M_INF + 0 * g, n_series=400,
                  with_rows=False)
    tq = analyze_run(p, plots=False)["torque"]
    assert tq["raw"]["plateau"]["found"] and tq["raw"]["plateau"]["start_strain"] < 0.5 * tq["curve"]["strain"][-1]
    within(tq["M_inf_Nm"], M_INF)


def test_surface_optical_and_bulk_xray_orientation(tmp_path):
    """orientation.surface_optical: the tracers' Gaussian centre; bulk_xray: the bulk order
    tensor's director; each with its error, tau_int and label; preparation and drive_start copied."""
    prep = {"orientation": "poured", "settle_energy": 1e-6}
    ds = {"S": 0.21, "D": 0.03, "l_z2": 0.3}
    sc = scene_dict(shear_zone=True, tracers=0.06, order=True)
    p = write_run(tmp_path / "run", sc, seed=25, fields=erf_field,
                  order={"zone": (RC_TRUE - W_TRUE, RC_TRUE + W_TRUE), 0: SURF, 1: BULK},
                  tracers=SURF + (600, RC_TRUE - 8 * D, RC_TRUE + 8 * D), summary_extra={"preparation": prep, "drive_start": ds})
    res = analyze_run(p, plots=False)
    o = res["orientation"]
    assert "optical" in o["surface_optical"]["method"] and "X-ray" in o["bulk_xray"]["method"]
    within(o["surface_optical"]["theta_av_deg"], SURF[0])
    within(o["bulk_xray"]["theta_av_deg"], BULK[0])
    q = o["surface_optical"]["theta_av_deg"]
    assert q["error"] >= q["error_fit"] and q["tau_int"]["samples"] > 0
    assert o["bulk_xray"]["theta_av_deg"] == res["bulk"]["theta_av_deg"]
    for layer in ("surface", "bulk"):
        for k in ("S", "D", "theta_av_deg"):
            assert "autocorrelation" in res[layer][k]["method"] and res[layer][k]["tau_int"]["strain"]["value"] is not None
    assert res["preparation"] == prep and res["drive_start"] == ds
    old = write_run(tmp_path / "old", sc, seed=25, fields=erf_field)
    r_old = analyze_run(old, plots=False)
    assert "not recorded" in r_old["preparation"]["note"] and "not recorded" in r_old["drive_start"]["note"]


def _seed_runs(tmp_path, seeds=(31, 32, 33)):
    dirs = []
    for s in seeds:
        sc = scene_dict(torque=True)
        sc["fill"]["seed"] = s
        sc["measurements"]["torque_reference"] = f"../mustard__seed={s}"  # as a campaign writes it
        sc["description"] = f"fill {s}"
        ds = {"time_s": 0.2, "order": {"S": 0.01 * (s - 30), "lz2": 0.33 + 0.002 * (s - 30)},
              "packing_fraction_bulk": {"value": 0.5 + 0.001 * (s - 30), "error": 1e-4, "unit": "1"}}
        dirs.append(write_run(tmp_path / f"seed{s}", sc, seed=s, torque=wall, n_series=400, torque_noise=0.01,
                              with_rows=False, lz=spin_up, summary_extra={"drive_start": ds}))
    return dirs


def test_ensemble_values_name_their_units():
    """A bare number (no {value, unit} mapping) takes the table's unit, not "1" for all: metres for R_c_m."""
    from splitcell.analysis import ENSEMBLE_VALUES, _get_q

    for name, path, key, unit in ENSEMBLE_VALUES:
        res: dict = {}
        sec = res
        for p in path:
            sec = sec.setdefault(p, {})
        sec[key] = 0.5
        assert _get_q(res, path, key, unit) == {"value": 0.5, "unit": unit}
        want = "m" if name.endswith("_m") else "N m" if name.endswith("_Nm") else "deg" if name.endswith("_deg") else "1"
        assert unit == want, name


def test_ensemble_of_three_seeds(tmp_path):
    from splitcell.cli import main

    dirs = _seed_runs(tmp_path)
    ens = ensemble_runs(dirs, tmp_path / "ens")
    assert ens["n"] == 3 and ens["seeds"] == [31, 32, 33]
    res = [json.loads((d / "results.json").read_text()) for d in dirs]
    g = [r["torque"]["gamma_trans"]["value"] for r in res]
    v = ens["values"]["gamma_trans"]
    assert v["n"] == 3 and v["value"] == pytest.approx(np.mean(g)) and v["error"] == pytest.approx(np.std(g, ddof=1) / math.sqrt(3))
    assert abs(v["value"] - GT) < 4.3 * v["error"]  # Student t, 2 dof, 95%
    # the drive-start state: a {value} mapping (packing) and bare numbers (order S) alike
    assert ens["values"]["drive_start_packing_fraction_bulk"]["value"] == pytest.approx(0.502)
    assert ens["values"]["drive_start_S"]["per_run"] == pytest.approx([0.01, 0.02, 0.03])
    assert ens["values"]["drive_start_S"]["error"] == pytest.approx(0.01 / math.sqrt(3))
    assert ens["values"]["drive_start_S"]["unit"] == "1" and ens["values"]["gamma_trans"]["unit"] == "1"
    lz2 = ens["values"]["drive_start_lz2"]  # drive_start.order.lz2, a bare number like S
    assert lz2["n"] == 3 and lz2["per_run"] == pytest.approx([0.332, 0.334, 0.336]) and lz2["value"] == pytest.approx(0.334)
    assert lz2["error"] == pytest.approx(0.002 / math.sqrt(3)) and lz2["unit"] == "1"
    tc = ens["torque_curve"]
    assert tc["curve"] == "corrected" and set(tc["n"]) == {3}
    x = np.array(tc["strain"])
    curves = [np.interp(x, r["torque"]["curve"]["strain"], r["torque"]["curve"]["M_tilde_corrected"]) for r in res]
    assert np.allclose(tc["mean"], np.mean(curves, axis=0), rtol=1e-5)
    assert np.allclose(tc["se"], np.std(curves, axis=0, ddof=1) / math.sqrt(3), rtol=1e-4, atol=1e-7)
    assert (tmp_path / "ens" / "ensemble.json").exists() and (tmp_path / "ens" / "ensemble_torque.png").exists()
    assert main(["ensemble", *map(str, dirs), "--out", str(tmp_path / "ens2")]) == 0
    # a run of another point is refused, naming the key
    sc = scene_dict(torque=True, omega=2.0)
    other = write_run(tmp_path / "other", sc, seed=9, torque=wall, n_series=100, with_rows=False)
    with pytest.raises(AnalysisError, match="drive.omega"):
        ensemble_runs([dirs[0], other])


def test_ensemble_combines_the_alignment_strain(tmp_path):
    """orientation_evolution.alignment_strain (the S relaxation fit) is combined over seeds; a seed whose
    fit gave only a bound (value None) is left out and N says so."""
    dirs = _seed_runs(tmp_path)
    for d, g in zip(dirs, (1.3, 1.6, None)):
        rj = d / "results.json"
        res = analyze_run(d, plots=False)
        res.setdefault("orientation_evolution", {})["alignment_strain"] = {"value": g, "error": None if g is None else 0.3,
                                                                           "unit": "1", "upper_bound": None if g else 0.9}
        rj.write_text(json.dumps(res))
    v = ensemble_runs(dirs)["values"]["alignment_strain"]
    assert v["n"] == 2 and v["per_run"] == [1.3, 1.6, None] and v["unit"] == "1"
    assert v["value"] == pytest.approx(1.45) and v["error"] == pytest.approx(np.std([1.3, 1.6], ddof=1) / math.sqrt(2))


def test_campaign_seed_average_is_the_ensemble_value():
    from splitcell.campaign import aggregate
    from splitcell.transient import ensemble_value

    rows = [{"run": f"r{s}", "scene": "x", "status": "done", "overrides": {"fill.seed": s}, "gamma_trans": v, "gamma_trans_err": 0.01}
            for s, v in ((1, 0.40), (2, 0.55), (3, 0.47))]
    a = aggregate(rows)[0]
    ev = ensemble_value([0.40, 0.55, 0.47])
    assert a["gamma_trans"] == pytest.approx(ev.mean) and a["gamma_trans_err"] == pytest.approx(ev.se) and a["gamma_trans_n"] == 3
    one = aggregate(rows[:1])[0]
    assert one["gamma_trans"] == 0.40 and one["gamma_trans_err"] == 0.01


@pytest.mark.parametrize("lo,hi", [(3.0, 20.0), (0.5, 1.6), (0.01, 40.0), (1e-3, 1e4)])
def test_bands_log_axis_tick_labels_do_not_overlap(lo, hi):
    from splitcell.plots import _bands_fig

    gd = np.geomspace(lo, hi, 13)
    bands = [{"gamma_dot_per_s": {"value": g, "error": 0.05 * g},
              "tracers": {"theta_av_deg": {"value": 10.0, "error": 1.0}, "S": {"value": 0.5, "error": 0.02}}} for g in gd]
    fig = _bands_fig({"bands": {"bands": bands}})
    canvas = fig.canvas
    canvas.draw()
    rend = canvas.get_renderer()
    for ax in fig.axes:
        x0, x1 = ax.get_xlim()
        labels = [t for t in ax.get_xticklabels(which="both") if t.get_visible() and t.get_text()
                  and x0 <= t.get_position()[0] <= x1]
        assert len(labels) >= 2, [t.get_text() for t in labels]
        boxes = sorted((t.get_window_extent(rend) for t in labels), key=lambda b: b.x0)
        for b1, b2 in zip(boxes, boxes[1:]):
            assert b1.x1 <= b2.x0, f"overlapping tick labels over {lo}..{hi} 1/s"


def test_reference_subtracted_on_the_local_strain_axis(tmp_path):
    """The paper's fit M~ - M~_ref = (M~_max - 1) exp(-gamma / gamma_trans) with both curves
    corrected for dL_z/dt, on the local strain (gamma_dot_max t_eff of each run's own fit), the
    reference interpolated: gamma_trans comes back in local strain units."""
    from test_analysis import H, R_P

    ref = lambda g: 1 + 0.3 * np.exp(-g / 0.2)  # noqa: E731  (the reference's own transient, nominal strain)
    sc_ref = scene_dict(shear_zone=True, torque=True)
    write_run(tmp_path / "ref", sc_ref, seed=41, fields=erf_field, torque=lambda g: 0.1 * ref(g), n_series=400,
              torque_noise=0.005, lz=lambda t: 0.5 * spin_up(t))
    sc = scene_dict(shear_zone=True, torque=True, reference="../ref")
    write_run(tmp_path / "run", sc, seed=42, fields=erf_field, torque=lambda g: 0.25 * (ref(g) + AMP * np.exp(-g / 0.8)),
              n_series=400, torque_noise=0.005, lz=spin_up)
    res = analyze_run(tmp_path / "run", plots=False)
    tq = res["torque"]
    assert tq["strain"] == "local" and tq["headline"] == "corrected" and tq["fitted"].startswith("M~ - M~_ref")
    assert "reference_M_tilde_corrected" in tq["curve"]
    gd = res["shear_zone"]["gamma_dot_max_surface_per_s"]
    k = gd["value"] * H / (abs(1.0) * R_P)  # local strain per nominal strain
    gt, e = tq["gamma_trans"]["value"], tq["gamma_trans"]["error"]
    e_tot = math.hypot(e, 0.8 * k * gd["error"] / gd["value"])
    assert abs(gt - 0.8 * k) < 3 * e_tot, (gt, 0.8 * k, e_tot)
    print(f"local gamma_trans {gt:.4g} +- {e:.2g} (true {0.8 * k:.4g}), M_max {tq['M_max_over_M_inf']['value']:.4g} +- {tq['M_max_over_M_inf']['error']:.2g}, chi2_red {tq['fit']['chi2_red']:.3g}")
    within(tq["M_max_over_M_inf"], 1 + AMP)  # M~ - M~_ref = AMP exp(-g / 0.8) exactly


def test_ensemble_of_folders_kept_without_run_h5(tmp_path):
    """A folder kept without its run.h5 (docs/examples: results.json, summary.json) combines
    through its scene.yaml; with neither, the ensemble names the folder and what is missing."""
    import shutil

    import yaml

    from splitcell.runfolder import run_scene

    dirs = _seed_runs(tmp_path, seeds=(41, 42))
    full = ensemble_runs(dirs)
    kept = tmp_path / "kept"
    kept.mkdir()
    for f in ("results.json", "summary.json"):
        shutil.copy(dirs[1] / f, kept / f)
    (kept / "scene.yaml").write_text(yaml.safe_dump(run_scene(dirs[1])))
    ens = ensemble_runs([dirs[0], kept])
    assert ens["seeds"] == [41, 42]
    assert ens["values"]["gamma_trans"] == full["values"]["gamma_trans"]
    (kept / "scene.yaml").unlink()
    with pytest.raises(AnalysisError, match="neither run.h5 nor scene.yaml"):
        ensemble_runs([dirs[0], kept])
