"""`splitcell paper`: the figure set and the claims table from synthetic results.json sets with
known trends (CPU, no simulation). What is checked: a falling trend of theta_av with L/d is
detected and a flat one is not; a rate-independent theta_av agrees and a rate-dependent one does
not; missing data say "not measured"; band qualification and the run-time budget against their
closed forms; the figures are drawn (pixels of the series' colours); the committed campaign file
plans every combination with the mustard reference linked."""

import json
import math
from pathlib import Path

import pytest

from plotcheck import assert_drawn
from splitcell import paper
from splitcell.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _q(v, e=None, unit="1"):
    return {"value": v, "error": e, "unit": unit}


def write_run(root: Path, name: str, *, shape="rice", aspect=3.4, omega=4.2, seed=1, theta=(16.0, 15.0), S=(0.65, 0.72),
              D=(0.05, 0.07), err=0.3, bands=None, t_window=(1.0, 2.0), wall=100.0, steps=10000, dt=1e-4, torque=None, oe=None,
              layers=True, new_keys=False):
    """A results.json + summary.json + campaign_run.json of one split-bottom run."""
    d = root / name
    d.mkdir(parents=True)
    res = {"run": {"shape": shape, "aspect_ratio": aspect, "omega_rad_s": omega, "diameter_m": 0.002},
           "steady_window": {"t_start_s": t_window[0], "t_end_s": t_window[1]}}
    if layers and shape != "sphere":
        for i, layer in enumerate(("surface", "bulk")):
            res[layer] = {"theta_av_deg": _q(theta[i], err, "deg"), "S": _q(S[i], 0.01), "D": _q(D[i], 0.005)}
        if new_keys:  # the issue-15 labels: the optical tracers and the X-ray-like bulk (= bulk)
            th = {"value": theta[0] + 1.0, "error": err, "unit": "deg", "tau_int": {"samples": 3.0, "strain": 0.4}}
            res["orientation"] = {"surface_optical": {"theta_av_deg": th, "S_tracers": S[0] - 0.05},
                                  "bulk_xray": {"theta_av_deg": _q(theta[1], err, "deg"), "S": _q(S[1], 0.01), "D": _q(D[1], 0.005)}}
    if bands is not None:
        res["bands"] = {"bands": [{"r_m": _q(0.06 + 0.002 * i), "gamma_dot_per_s": _q(g, 0.1 * g), "I": _q(g / 50, g / 500),
                                   "tracers": {"theta_av_deg": _q(theta[0], 1.0), "S": _q(S[0], 0.02)}} for i, g in enumerate(bands)]}
    if torque is not None:
        res["torque"] = torque
    if oe is not None:
        res["orientation_evolution"] = oe
    (d / "results.json").write_text(json.dumps(res))
    (d / "summary.json").write_text(json.dumps({"wall_s": wall, "steps": steps, "dt_s": dt, "device": "cpu (test)"}))
    (d / "campaign_run.json").write_text(json.dumps({"id": name, "overrides": {"drive.omega": omega, "fill.seed": seed}}))
    return d


def _claim(rows, cid):
    (row,) = [r for r in rows if r["id"] == cid]
    return row


def _rice_set(tmp_path, theta_of, omegas=(4.2,), seeds=(1, 2, 3)):
    for ar in (2.0, 3.4, 4.5):
        for om in omegas:
            for s in seeds:
                th = theta_of(ar, om) + 0.2 * (s - 2)  # seed scatter: se over 3 seeds = 0.2/sqrt(3)
                write_run(tmp_path, f"rice{ar}_{om}_{s}", aspect=ar, omega=om, seed=s, theta=(th, th - 1.0),
                          S=(0.4 + 0.07 * ar + 0.01 * (s - 2), 0.45 + 0.07 * ar))
    return paper.find_runs([tmp_path])


def test_falling_trend_detected_flat_not(tmp_path):
    runs = _rice_set(tmp_path / "fall", lambda ar, om: 30.0 - 4.0 * ar)
    rows = paper.claims(runs, paper.point_table(runs))
    r = _claim(rows, "theta_falls_with_aspect[rice]")
    assert r["verdict"] == "agree" and r["statistic"]["p"] < 1e-6
    assert r["ours"] == pytest.approx(-4.0, abs=1e-9)  # bulk slope: the seed offsets cancel in the mean
    assert _claim(rows, "S_rises_with_aspect[rice]")["verdict"] == "agree"
    assert _claim(rows, "theta_falls_with_aspect[pegs]")["verdict"] == "not measured"

    runs = _rice_set(tmp_path / "flat", lambda ar, om: 20.0)
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_falls_with_aspect[rice]")
    assert r["verdict"] == "disagree" and r["ours"] == pytest.approx(0.0, abs=1e-9) and r["statistic"]["p"] == pytest.approx(0.5)
    assert r["note"]  # the disagreement sentence is filled


def test_rate_independence_and_combined_errors(tmp_path):
    runs = _rice_set(tmp_path / "flat", lambda ar, om: 30.0 - 4.0 * ar, omegas=(4.2, 0.26))  # 1.2 decades of Omega
    pts = paper.point_table(runs)
    p = next(p for p in pts if p["aspect_ratio"] == 3.4 and p["omega_rad_s"] == 4.2)
    assert p["bulk_theta"]["n_runs"] == 3
    # seed se 0.2/sqrt(3) is below the runs' own 0.3/sqrt(3): the larger counts
    assert p["bulk_theta"]["error"] == pytest.approx(0.3 / math.sqrt(3))
    rows = paper.claims(runs, pts)
    assert _claim(rows, "theta_rate_independent[rice 3.4 bulk]")["verdict"] == "agree"
    assert _claim(rows, "theta_rate_independent[rice 3.4 surface]")["verdict"] == "agree"

    runs = _rice_set(tmp_path / "rate", lambda ar, om: 30.0 - 4.0 * ar + 3.0 * math.log10(om), omegas=(4.2, 0.52))
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_rate_independent[rice 3.4 bulk]")
    assert r["verdict"] == "disagree" and r["statistic"]["p"] < 1e-6 and r["note"]


def test_rate_independence_short_span_inconclusive(tmp_path):
    """theta_rate_independent compares the points by Omega: over 4.2 and 0.52 rad/s (log10(4.2/0.52) =
    0.907 decades < MIN_RATE_DECADES) an undetected difference is inconclusive, the note giving the
    span and what is needed (the bands' rule, min_span_rule); a detected one stays "disagree"."""
    span = math.log10(4.2 / 0.52)
    runs = _rice_set(tmp_path / "flat", lambda ar, om: 30.0 - 4.0 * ar, omegas=(4.2, 0.52))
    rows = paper.claims(runs, paper.point_table(runs))
    for lay in ("surface", "bulk"):
        r = _claim(rows, f"theta_rate_independent[rice 3.4 {lay}]")
        assert r["statistic"]["p"] >= paper.P_TREND  # the chi2 alone would say "agree"
        assert r["verdict"] == paper.INCONCLUSIVE and r["statistic"]["span_decades"] == pytest.approx(span)
        # the change not excluded: 2 x the error of the slope against log10(Omega), two points of error 0.3/sqrt(3)
        e_slope = math.hypot(0.3 / math.sqrt(3), 0.3 / math.sqrt(3)) / span
        assert f"span {span:.2g} decades of Omega" in r["note"] and f"{2 * e_slope:.2g} deg per decade" in r["note"]
        assert "at least 1 decade" in r["note"]
    runs = _rice_set(tmp_path / "rate", lambda ar, om: 30.0 - 4.0 * ar + 3.0 * math.log10(om), omegas=(4.2, 0.52))
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_rate_independent[rice 3.4 bulk]")
    assert r["verdict"] == "disagree" and r["statistic"]["span_decades"] == pytest.approx(span)


def test_rate_independence_skips_a_point_without_its_rate(tmp_path):
    """A point without its drive rate (omega_rad_s None: a run whose scene states none) is left off
    the rate axis rather than stopping the table; a clockwise drive (Omega < 0) spans by |Omega|."""
    import copy

    runs = _rice_set(tmp_path / "flat", lambda ar, om: 30.0 - 4.0 * ar, omegas=(4.2, 0.52))
    pts = paper.point_table(runs)
    ref = _claim(paper.claims(runs, pts), "theta_rate_independent[rice 3.4 surface]")
    extra = copy.deepcopy(next(p for p in pts if p["aspect_ratio"] == 3.4))
    extra["omega_rad_s"] = None
    r = _claim(paper.claims(runs, pts + [extra]), "theta_rate_independent[rice 3.4 surface]")
    assert r["statistic"] == ref["statistic"] and r["verdict"] == ref["verdict"] == paper.INCONCLUSIVE
    neg = copy.deepcopy(pts)
    for p in neg:
        p["omega_rad_s"] = -p["omega_rad_s"]
    r = _claim(paper.claims(runs, neg), "theta_rate_independent[rice 3.4 surface]")
    assert r["statistic"]["span_decades"] == pytest.approx(math.log10(4.2 / 0.52)) and r["verdict"] == paper.INCONCLUSIVE


def test_rate_independence_bad_points_left_out(tmp_path):
    """theta_rate_independent takes only points with a finite value and a finite error > 0: a negative
    or NaN error, or an error without a value, is left out (it stopped the table, or gave p = NaN and a
    silent "disagree"); +0.52 and -0.52 rad/s are one rate: with no other the row is "not measured"
    (it stopped the table in the slope), with another both points enter the chi2."""
    import copy

    runs = _rice_set(tmp_path / "flat", lambda ar, om: 30.0 - 4.0 * ar, omegas=(4.2, 0.52))
    pts = paper.point_table(runs)
    cid = "theta_rate_independent[rice 3.4 surface]"
    ref = _claim(paper.claims(runs, pts), cid)
    assert ref["verdict"] == paper.INCONCLUSIVE
    for bad in ({"error": -0.3}, {"error": float("nan")}, {"value": None}):
        extra = copy.deepcopy(next(p for p in pts if p["aspect_ratio"] == 3.4))
        extra["omega_rad_s"] = 1.0
        extra["surface_theta"].update(bad)
        r = _claim(paper.claims(runs, pts + [extra]), cid)
        assert r["statistic"] == ref["statistic"] and r["verdict"] == ref["verdict"], bad
    sym = [p for p in copy.deepcopy(pts) if p["omega_rad_s"] == 0.52]
    mirrored = copy.deepcopy(sym)
    for p in mirrored:
        p["omega_rad_s"] = -0.52
    r = _claim(paper.claims(runs, sym + mirrored), cid)
    assert r["verdict"] == paper.NOT_MEASURED and "two or more rates" in r["note"]
    r = _claim(paper.claims(runs, pts + mirrored), cid)  # 4.2, 0.52, -0.52: three points, two rates
    assert r["statistic"]["dof"] == 2 and r["statistic"]["span_decades"] == pytest.approx(math.log10(4.2 / 0.52))
    assert r["verdict"] == paper.INCONCLUSIVE


def test_band_rate_slope_bad_points_left_out(tmp_path):
    """The bands' rate slope takes the same points as theta_rate_independent (paper._measured): a band
    with a negative error is left out, not a reason to drop the row; bands all at one shear rate are
    "not measured" (no slope)."""
    def bands_set(root, rates, bad=None):  # one seed: each band keeps its run's own error
        d = write_run(root, "r1", bands=rates, t_window=(0.0, 10.0))
        res = json.loads((d / "results.json").read_text())
        for i, b in enumerate(res["bands"]["bands"]):
            b["tracers"]["theta_av_deg"] = _q(15.0, -0.5 if i == bad else 0.5)
        (d / "results.json").write_text(json.dumps(res))
        runs = paper.find_runs([root])
        return _claim(paper.claims(runs, paper.point_table(runs)), "theta_band_rate_slope[rice 3.4]")

    rates = [2.0, 4.0, 8.0, 16.0, 32.0]
    r = bands_set(tmp_path / "bad", rates, bad=2)  # the 8/s band's errors are negative: 4 bands, 2-32/s
    assert r["verdict"] == "agree" and r["n_runs"] == 4 and r["statistic"]["span_decades"] == pytest.approx(math.log10(16.0))
    r = bands_set(tmp_path / "one", [8.0, 8.0, 8.0])
    assert r["verdict"] == paper.NOT_MEASURED and "two or more shear rates" in r["note"]


def test_min_span_rule_one_rule():
    """The shared rule: under MIN_RATE_DECADES an "agree" becomes inconclusive, a "disagree" stands,
    at or above it nothing changes."""
    def row(verdict):
        return {"verdict": verdict, "statistic": {}, "note": ""}

    kw = dict(spanned="x", rate="y", excluded="z", needed="w")
    assert paper.min_span_rule(row("agree"), 0.99, **kw)["verdict"] == paper.INCONCLUSIVE
    assert paper.min_span_rule(row("disagree"), 0.1, **kw)["verdict"] == "disagree"
    r = paper.min_span_rule(row("agree"), 1.0, **kw)
    assert r["verdict"] == "agree" and r["note"] == "" and r["statistic"]["span_decades"] == 1.0


def test_combine_seeds_that_agree_keep_own_errors():
    """Three seeds that agree exactly, each with its own error of 1 deg: the combined error is
    1/sqrt(3), not the seed standard error 0 (which the z and chi2 tests would take as known)."""
    v = paper.combine([(20.0, 1.0), (20.0, 1.0), (20.0, 1.0)])
    assert v.value == 20.0 and v.n == 3 and v.error == pytest.approx(1 / math.sqrt(3))
    # a seed scatter larger than the own errors counts: values 19, 20, 21 (sd 1) with own errors 0.1
    v = paper.combine([(19.0, 0.1), (20.0, 0.1), (21.0, 0.1)])
    assert v.error == pytest.approx(1 / math.sqrt(3))
    assert paper.z_compare(paper.combine([(20.0, 1.0)] * 3), (21.0, 0.0))["z"] == pytest.approx(-math.sqrt(3))


def test_combine_drops_own_errors_that_are_not_positive():
    """A run's own error that is negative, zero or NaN (a damaged record) counts as no error: one
    such run has no error, and among seeds it does not enter the mean own error."""
    for bad in (-1.0, 0.0, float("nan")):
        v = paper.combine([(20.0, bad)])
        assert v.value == 20.0 and v.error is None
        v = paper.combine([(19.5, 1.0), (20.5, bad), (20.0, 1.0)])
        # seed se 0.5 / sqrt(3) below the good own errors' 1 / sqrt(3) (a bad error averaged in:
        # 0.67 / sqrt(3) for 0, the seed se for -1, NaN: kept out already)
        assert v.n == 3 and v.error == pytest.approx(1.0 / math.sqrt(3))


def test_missing_data_not_measured(tmp_path):
    write_run(tmp_path, "mustard", shape="sphere", aspect=1.0)
    write_run(tmp_path, "rice34", layers=False, bands=[1.0, 2.0])
    runs = paper.find_runs([tmp_path])
    rows = paper.claims(runs, paper.point_table(runs))
    assert rows and all(r["verdict"] == "not measured" and r["ours"] is None and r["note"].startswith("needs") for r in rows)


def test_new_layer_keys_read(tmp_path):
    """orientation.surface_optical is the optical layer (S_tracers as its S, tau_int.strain), bulk_xray the bulk."""
    write_run(tmp_path, "a", new_keys=True, theta=(17.0, 15.0), S=(0.6, 0.7))
    (run,) = paper.find_runs([tmp_path])
    assert run.layer_value("optical", "theta") == (18.0, 0.3) and run.layer_value("optical", "S") == (pytest.approx(0.55), None)
    assert run.layer_value("surface", "theta") == (17.0, 0.3) and run.layer_value("bulk", "theta") == (15.0, 0.3)
    assert run.tau("optical", "theta") == 0.4 and run.tau("bulk", "theta") is None
    assert run.layer_value("optical", "D") == (None, None)


def test_band_qualification_and_cost(tmp_path):
    # steady window 1 s; no alignment strain in results: one neighbour = strain 1, k = 3 -> 3 needed
    d = write_run(tmp_path, "r", bands=[0.5, 2.0, 5.0], wall=100.0, steps=10000, dt=1e-4)
    q = paper.qualify_bands(paper.load_run(d), k=3.0, neighbour_strain=1.0)
    assert q["required_strain"] == 3.0 and [b["qualifies"] for b in q["bands"]] == [False, False, True]
    assert q["qualifying"] == 1 and q["of"] == 3
    b0 = q["bands"][0]  # strain 0.5 of 3: 2.5 more at 0.5/s = 5 s = 5e4 steps at 0.01 s of wall per step
    assert b0["extra_strain"] == pytest.approx(2.5) and b0["extra_sim_s"] == pytest.approx(5.0)
    assert b0["extra_steps"] == pytest.approx(5e4) and b0["extra_wall_s"] == pytest.approx(500.0)
    assert q["extra_wall_s_all_bands"] == pytest.approx(500.0)
    # a measured alignment strain is used instead: 0.5 -> 1.5 needed, band 1 (strain 2) qualifies
    res = json.loads((d / "results.json").read_text())
    res["orientation_evolution"] = {"alignment_strain": _q(0.5)}
    (d / "results.json").write_text(json.dumps(res))
    q = paper.qualify_bands(paper.load_run(d), k=3.0)
    assert q["alignment_source"].startswith("measured") and q["qualifying"] == 2


def _relax_oe(ga=1.5, S0=0.05, Sinf=0.65, err=0.03, edges=None):
    """An orientation transient of an older results.json (no alignment_strain): 20 strain bins of
    0.9 whose S are the bin means of S_inf - (S_inf - S_0) exp(-gamma / ga)."""
    import numpy as np

    edges = np.linspace(0.0, 18.0, 21) if edges is None else edges
    S = [float(np.mean(Sinf - (Sinf - S0) * np.exp(-np.linspace(a, b, 2001) / ga))) for a, b in zip(edges[:-1], edges[1:])]
    return {"strain": "local", "strain_edges": list(edges), "S": [_q(x, err) for x in S]}


def test_alignment_strain_prefers_the_measured_relaxation(tmp_path):
    """The band qualification's alignment strain: results.json's alignment_strain first, else the
    same fit (transient.alignment_from_transient) of an older results.json's S bins, else its
    bound; the torque gamma_trans only for a run with no orientation transient; one neighbour last."""
    from splitcell.transient import alignment_from_transient

    tq = {"gamma_trans": _q(0.4, 0.05), "reference_M_inf_Nm": 0.1}  # a rice run's torque after the mustard subtraction
    oe = _relax_oe()
    d = write_run(tmp_path, "r", torque=tq, oe={**oe, "alignment_strain": _q(2.0, 0.1)})
    g, src = paper.alignment_strain(paper.load_run(d))
    assert g == 2.0 and src.startswith("measured") and "(results.json)" in src and "local strain" in src
    # an older results.json: the bins fitted here, the same number as the analysis' fit
    d = write_run(tmp_path, "old", torque=tq, oe=oe)
    g, src = paper.alignment_strain(paper.load_run(d))
    fit = alignment_from_transient(oe)
    assert fit.ok and g == fit.gamma_align and g == pytest.approx(1.5, rel=1e-4) and "fitted here" in src
    q = paper.qualify_bands(paper.load_run(d), k=3.0)
    assert q["required_strain"] == pytest.approx(3 * fit.gamma_align) and q["alignment_source"] == src
    # S at its plateau from the first bin: the upper bound (the first bin's end), not the torque's 0.4
    flat = {**oe, "S": [_q(0.65, 0.03)] * 20}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "flat", torque=tq, oe=flat)))
    assert g == pytest.approx(0.9) and src.startswith("upper bound")
    # results.json saying "not measured" with a lower bound: the bound
    lb = {**oe, "alignment_strain": {"value": None, "error": None, "unit": "1", "note": "not measured: x", "lower_bound": 18.0}}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "lb", torque=tq, oe=lb)))
    assert g == 18.0 and src.startswith("lower bound") and "not measured: x" in src
    # ... and its bands' extra costs are minimums, said so (measured alignment above: not)
    assert paper.qualify_bands(paper.load_run(tmp_path / "lb"), k=3.0)["costs_are_lower_bounds"] is True
    assert q["costs_are_lower_bounds"] is False
    # too few bins to fit: one neighbour, with the fit's reason (not the torque: the run has a transient)
    short = {"strain_edges": oe["strain_edges"][:4], "S": oe["S"][:3]}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "short", torque=tq, oe=short)), neighbour_strain=1.0)
    assert g == 1.0 and "at least 5" in src
    # no orientation transient: the torque gamma_trans; spheres: one neighbour
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "no_oe", torque=tq)))
    assert g == 0.4 and "torque gamma_trans" in src
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "mustard", shape="sphere", aspect=1.0, torque=tq)),
                                    neighbour_strain=1.0)
    assert g == 1.0 and "spheres" in src


def test_alignment_strain_fits_an_old_record_once(tmp_path, monkeypatch):
    """alignment_strain tests for S bins without fitting them: a results.json from before
    alignment_strain is fitted once (it was fitted twice, the first only to test for bins), one with
    the stored alignment_strain or without S bins not at all; the result is that of the fit."""
    calls = []
    real = paper.alignment_from_transient

    def counting(oe):
        calls.append(1)
        return real(oe)

    monkeypatch.setattr(paper, "alignment_from_transient", counting)
    old = paper.find_runs([write_run(tmp_path, "old", oe=_relax_oe(ga=1.5))])[0]
    v, src = paper.alignment_strain(old)
    assert len(calls) == 1 and "fitted here" in src and v == real(_relax_oe(ga=1.5)).gamma_align
    calls.clear()
    oe = {**_relax_oe(ga=1.5), "alignment_strain": _q(2.0, 0.1)}
    assert paper.alignment_strain(paper.find_runs([write_run(tmp_path, "new", oe=oe)])[0])[0] == 2.0 and not calls
    none = paper.find_runs([write_run(tmp_path, "none", oe={"theta_av_deg": [_q(20.0, 1.0)]})])[0]
    assert "no orientation transient" in paper.alignment_strain(none)[1] and not calls


def test_nominal_axis_alignment_strain_not_used(tmp_path):
    """An orientation transient on the nominal strain axis (the shear-zone erf fit failed) is not
    compared with the bands' local strain: neither its measured alignment strain, nor a refit of its
    bins, nor its bounds; the chain goes on to the torque gamma_trans on the local axis, else one
    neighbour, saying why. The same bins on the local axis are used (the control)."""
    tq = {"strain": "local", "gamma_trans": _q(0.4, 0.05), "reference_M_inf_Nm": 0.1}
    nom = {**_relax_oe(), "strain": "nominal", "alignment_strain": {**_q(2.0, 0.1), "strain": "nominal"}}
    run = paper.load_run(write_run(tmp_path, "nom", torque=tq, oe=nom, bands=[0.5, 2.0, 5.0]))
    g, src = paper.alignment_strain(run)
    assert g == 0.4 and src.startswith("torque gamma_trans") and "nominal strain axis" in src
    q = paper.qualify_bands(run, k=3.0)  # 3 x 0.4 = 1.2 needed (with the nominal 2.0: 6, no band would qualify)
    assert q["required_strain"] == pytest.approx(1.2) and q["qualifying"] == 2
    # the torque on the nominal axis too (what a failed erf fit gives): one neighbour
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "nom_tq", torque={**tq, "strain": "nominal"}, oe=nom)),
                                    neighbour_strain=1.0)
    assert g == 1.0 and src.startswith("one neighbour") and "nominal strain axis" in src and "torque.strain" in src
    # an older results.json (no alignment_strain) on the nominal axis: its bins are not refitted either
    old = {k: v for k, v in nom.items() if k != "alignment_strain"}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "nom_old", oe=old)), neighbour_strain=1.0)
    assert g == 1.0 and "nominal strain axis" in src
    # nor its bounds: "not measured" with an upper bound on the nominal axis
    ub = {**nom, "alignment_strain": {"value": None, "error": None, "note": "not measured: y", "upper_bound": 0.9, "strain": "nominal"}}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "nom_ub", oe=ub)), neighbour_strain=1.0)
    assert g == 1.0 and "nominal strain axis" in src
    # the control: the same record on the local axis is the measured value
    loc = {**nom, "strain": "local", "alignment_strain": {**_q(2.0, 0.1), "strain": "local"}}
    g, src = paper.alignment_strain(paper.load_run(write_run(tmp_path, "loc", torque=tq, oe=loc)))
    assert g == 2.0 and src.startswith("measured")


def test_transient_figure_draws_the_stored_fit(tmp_path, monkeypatch):
    """The orientation-transient figure draws each run's stored relaxation fit (alignment_strain's
    gamma_align, alignment_fit's S_0 and S_inf: AlignmentFit.record()), refits only an older
    results.json without alignment_fit (said in the legend) and never refits a stored fit that
    resolved nothing. The stored parameters here (3.0, 0.1, 0.6) differ from what the bins give
    (1.5, 0.05, 0.65), so a refit would show."""
    import numpy as np

    from splitcell.transient import alignment_from_transient

    th = {"theta_av_deg": [_q(20.0, 0.5)] * 20}
    stored = {**_relax_oe(), **th, "alignment_strain": {**_q(3.0, 0.2), "strain": "local"},
              "alignment_fit": {"reason": "", "S_0": _q(0.1, 0.01), "S_inf": _q(0.6, 0.01)}}
    failed = {**_relax_oe(), **th, "alignment_strain": {**_q(None), "note": "not measured: x"},
              "alignment_fit": {"reason": "not measured: x", "S_0": _q(None), "S_inf": _q(None)}}
    write_run(tmp_path, "new", seed=1, oe=stored)
    write_run(tmp_path, "old", seed=2, oe={**_relax_oe(), **th})
    write_run(tmp_path, "failed", seed=3, oe=failed)
    runs = paper.find_runs([tmp_path])
    fits = {f["run"]: f for f in paper.transient_fits(runs)}
    assert fits["new"] == {"run": "new", "gamma_align": 3.0, "S_0": 0.1, "S_inf": 0.6, "source": "results.json"}
    ref = alignment_from_transient(_relax_oe())
    assert fits["old"]["source"] == "refitted" and fits["old"]["gamma_align"] == ref.gamma_align == pytest.approx(1.5, rel=1e-4)
    assert fits["failed"]["source"] == "not fitted" and fits["failed"]["gamma_align"] is None
    # the figure's curves: the stored model dashed, the refit dotted, the legend saying which is which
    figs = []
    monkeypatch.setattr(paper, "_save", lambda fig, path: figs.append(fig) or str(path))
    assert paper.plot_orientation_transient(runs, tmp_path / "t.png", 1.0)
    lines = {ln.get_label(): ln for a in figs[0].axes for ln in a.get_lines()}
    (lab_s,) = [k for k in lines if "(results.json)" in k]
    (lab_r,) = [k for k in lines if "(refitted: no alignment_fit)" in k]
    assert "3" in lab_s and lines[lab_s].get_linestyle() == "--" and lines[lab_r].get_linestyle() == ":"
    g = np.asarray(lines[lab_s].get_xdata())
    assert np.allclose(lines[lab_s].get_ydata(), 0.6 - 0.5 * np.exp(-g / 3.0))
    assert np.allclose(lines[lab_r].get_ydata(), ref.S_inf - (ref.S_inf - ref.S_0) * np.exp(-g / ref.gamma_align))
    assert any("1 run(s) without a resolved fit" in k for k in lines)
    assert {a.get_xlabel() for a in figs[0].axes if a.get_xlabel()} == {"local strain"}  # _relax_oe's axis
    # a transient on the nominal axis (the erf fit failed) is labelled so
    nom = tmp_path / "nominal"
    write_run(nom, "n", oe={**_relax_oe(), **th, "strain": "nominal"})
    assert paper.plot_orientation_transient(paper.find_runs([nom]), tmp_path / "n.png", 1.0)
    assert {a.get_xlabel() for a in figs[1].axes if a.get_xlabel()} == {"nominal strain"}


def test_transient_axes_not_mixed(tmp_path, monkeypatch):
    """A transient without orientation_evolution.strain is on an unknown axis, not assumed local; the
    averaged transient (curve, fits, equilibrium) takes only the runs of one axis (the most runs, ties
    local first), the others left out and said so; transient_fits reads gamma_align through KEYS, so a
    plain-number alignment_strain is a fit, not "not fitted"."""
    import numpy as np

    th = {"theta_av_deg": [_q(20.0, 0.5)] * 20}
    write_run(tmp_path / "u", "u1", oe={k: v for k, v in {**_relax_oe(), **th}.items() if k != "strain"})
    figs = []
    monkeypatch.setattr(paper, "_save", lambda fig, path: figs.append(fig) or str(path))
    assert paper.plot_orientation_transient(paper.find_runs([tmp_path / "u"]), tmp_path / "u.png", 1.0)
    assert {a.get_xlabel() for a in figs[0].axes if a.get_xlabel()} == {"strain (axis not recorded)"}

    write_run(tmp_path / "m", "loc", seed=1, oe={**_relax_oe(ga=1.5), **th})
    write_run(tmp_path / "m", "nom", seed=2, oe={**_relax_oe(ga=6.0, S0=0.3), **th, "strain": "nominal"})
    runs = paper.find_runs([tmp_path / "m"])
    averaged = []
    real = paper.transient_curve
    monkeypatch.setattr(paper, "transient_curve", lambda rs, what: averaged.append([r.id for r in rs]) or real(rs, what))
    assert paper.plot_orientation_transient(runs, tmp_path / "m.png", 1.0)
    assert averaged and all(ids == ["loc"] for ids in averaged)
    assert {a.get_xlabel() for a in figs[1].axes if a.get_xlabel()} == {"local strain"}
    labels = [ln.get_label() for a in figs[1].axes for ln in a.get_lines()]
    assert any("1 run(s) on the nominal strain axis" in k for k in labels)
    (fit_label,) = [k for k in labels if k.startswith("fits:")]
    assert "," not in fit_label.split("(")[0] and "1.5" in fit_label  # the local run's fit only (gamma_align 1.5, not 6)
    x, v, _, n = real([r for r in runs if r.id == "loc"], "S")
    assert n == 1 and np.allclose(v, [p["value"] for p in _relax_oe(ga=1.5)["S"]])
    r = _claim(paper.claims(runs, paper.point_table(runs)), "equilibrium_neighbours")
    assert r["n_runs"] == 1 and "nominal strain axis left out" in r["ours_label"]
    # more nominal-axis runs than local ones: the equilibrium still comes from the local run alone
    write_run(tmp_path / "m", "nom2", seed=3, oe={**_relax_oe(ga=6.0, S0=0.3), **th, "strain": "nominal"})
    r = _claim(paper.claims(paper.find_runs([tmp_path / "m"]), []), "equilibrium_neighbours")
    assert r["n_runs"] == 1 and r["ours"] is not None and "2 run(s) on the nominal strain axis left out" in r["ours_label"]
    # only nominal-axis transients: neighbours passed (a local strain) are not measured, not converted
    runs = [r for r in runs if r.id == "nom"]
    r = _claim(paper.claims(runs, paper.point_table(runs)), "equilibrium_neighbours")
    assert r["ours"] is None and r["verdict"] == "not measured" and "on the nominal strain axis" in r["note"], r

    oe = {**_relax_oe(), **th, "alignment_strain": 2.5, "alignment_fit": {"reason": "", "S_0": _q(0.1), "S_inf": _q(0.6)}}
    (f,) = paper.transient_fits(paper.find_runs([write_run(tmp_path / "p", "p", oe=oe)]))
    assert f["source"] == "results.json" and f["gamma_align"] == 2.5


def test_time_budget(tmp_path):
    # one run, theta error 1 deg, window 1 s of 2 s simulated (wall 100 s, 2e4 steps of 1e-4 s: 50 wall s per sim s)
    write_run(tmp_path, "r", err=1.0, t_window=(1.0, 2.0), wall=100.0, steps=20000, dt=1e-4)
    rows = paper.time_budget(paper.find_runs([tmp_path]), target=0.5)
    b = next(r for r in rows if r["layer"] == "bulk")
    assert b["window_factor"] == pytest.approx(4.0)
    assert b["wall_s_needed"] == pytest.approx(100.0 - 50.0 + 4 * 50.0) and b["met"] is False
    assert b["taus_strain"] == [None] and b["window_over_tau_min"] is None  # no autocorrelation time recorded


def test_time_budget_reads_tau(tmp_path):
    d = write_run(tmp_path, "r", err=0.25)
    res = json.loads((d / "results.json").read_text())
    res["bulk"]["theta_av_deg"]["tau_strain"] = 0.5
    res["steady_window"]["strain_span"] = _q(10.0)
    (d / "results.json").write_text(json.dumps(res))
    b = next(r for r in paper.time_budget(paper.find_runs([tmp_path])) if r["layer"] == "bulk")
    assert b["taus_strain"] == [0.5] and b["window_over_tau_min"] == pytest.approx(20.0)
    assert b["met"] is True and b["window_factor"] == pytest.approx(0.25)
    # the 10 tau_int floor (error_curve's): a window of 20 tau may shrink to 10 tau, f = 0.5, not 0.25;
    # wall 100 s for 1e4 steps of 1e-4 s: 100 wall s per simulated s, the window (1 s) all of it: 0.5 x 100
    assert b["window_factor_used"] == pytest.approx(0.5) and b["wall_s_needed"] == pytest.approx(50.0) and "tau_int" in b["set_by"]


def test_time_budget_is_error_curves(tmp_path):
    """budget.json and error_vs_time.json give one cost for +-0.5 deg: the time to result
    (timings_s.total_s, 150 s here, not the loop's wall_s 100 s) and the same window factor."""
    d = write_run(tmp_path, "r", err=1.0)
    summ = json.loads((d / "summary.json").read_text())
    summ["timings_s"] = {"total_s": 150.0}
    (d / "summary.json").write_text(json.dumps(summ))
    runs = paper.find_runs([tmp_path])
    for b in paper.time_budget(runs, target=0.5):
        c = paper.error_curve(runs, b["layer"], "theta", target=0.5)
        assert b["wall_s_now"] == pytest.approx(c["wall_s_now"]) == pytest.approx(150.0)
        assert b["wall_s_needed"] == pytest.approx(c["target"]["wall_s"]) == pytest.approx(50.0 + 4 * 100.0)  # window wall 100 s


def _transient_oe():
    edges = [0.5 * i for i in range(21)]
    th = [12.0 + 40.0 * math.exp(-(0.5 * i + 0.25) / 0.8) for i in range(20)]
    return {"strain": "local", "strain_edges": edges, "theta_edges_deg": [-90 + 5 * i for i in range(37)],
            "density_per_deg": [[1 / 180] * 36 for _ in range(20)],
            "theta_av_deg": [_q(t, 0.5) for t in th], "S": [_q(0.3 + 0.02 * i, 0.02) for i in range(20)]}


def test_figures_written(tmp_path):
    runs_dir = tmp_path / "runs"
    for om in (4.2, 0.52):
        for s in (1, 2):
            write_run(runs_dir, f"mustard_{om}_{s}", shape="sphere", aspect=1.0, omega=om, seed=s)
            for mat, ar in (("rice", 2.0), ("rice", 3.4), ("cylinder", 3.5)):
                strain = [0.1 * i for i in range(1, 60)]
                tq = {"curve": {"strain": strain, "M_tilde": [1 + 0.5 * math.exp(-g / (0.4 * (ar - 1))) for g in strain],
                                "reference_M_tilde": [1.0] * len(strain)},
                      "gamma_trans": _q(0.4 * (ar - 1) * (1 + 0.05 * (s - 1.5)), 0.05), "M_max_over_M_inf": _q(1.5 + 0.04 * (s - 1.5), 0.05)}
                th = 25 - 3 * ar + 0.3 * (s - 1.5)  # seed scatter
                write_run(runs_dir, f"{mat}{ar}_{om}_{s}", shape=mat, aspect=ar, omega=om, seed=s, bands=[2.0, 5.0, 9.0],
                          theta=(th, th - 1), torque=tq, oe=_transient_oe() if mat == "cylinder" else None,
                          wall=60.0)
    out = tmp_path / "paper"
    assert main(["paper", str(runs_dir), "--out", str(out), "--verbose"]) == 0
    for name in ("claims.json", "bands.json", "budget.json", "points.json", "README.md"):
        assert (out / name).is_file()
    c = json.loads((out / "claims.json").read_text())["claims"]
    assert _claim(c, "gamma_trans_rice")["verdict"] == "agree" and _claim(c, "gamma_trans_rice")["ours"] == pytest.approx(0.4)
    assert _claim(c, "M_max_ratio[4.2]")["verdict"] == "agree"
    eq = _claim(c, "equilibrium_neighbours")
    # theta - 12 = 40 exp(-g/0.8) falls below 2 combined sigma (~1.0 deg) at g = 0.8 ln(40) ~ 3.0: bin centre 3.25
    assert eq["ours"] == pytest.approx(3.25) and eq["verdict"] == "agree"
    readme = (out / "README.md").read_text()
    assert "| theta_av falls with L/d (rice) |" in readme and "not measured" in readme  # pegs: no runs
    dpi = paper.DPI
    # rate figure: 3 sample columns, the two Omega colours (tab:blue, tab:orange) drawn
    assert_drawn(out / "rate_theta_S_vs_shear_rate.png", (max(3.3 * 3 + 0.8, 6.4), 6.2), dpi, colours=("tab:blue", "tab:orange"))
    assert_drawn(out / "rate_theta_S_vs_I.png", (max(3.3 * 3 + 0.8, 6.4), 6.2), dpi, colours=("tab:blue", "tab:orange"))
    assert_drawn(out / "theta_S_vs_aspect.png", (10, 4.2), dpi, colours=("tab:blue",))  # rice; cylinders are one point
    assert_drawn(out / "theta_vs_S.png", (6.4, 4.6), dpi, colours=("tab:blue", "tab:red"))
    assert_drawn(out / "gamma_trans_vs_aspect.png", (6.4, 4.4), dpi, colours=("tab:blue", "tab:red"))
    assert_drawn(out / "M_max_ratio.png", (7.0, 4.4), dpi, colours=("tab:blue", "tab:orange"))
    assert_drawn(out / "torque_excess.png", (7.5, 6.4), dpi, colours=("C0", "C1"))
    assert_drawn(out / "orientation_transient.png", (11, 4.4), dpi, colours=("tab:blue", "tab:red"))


def _excess_run(root, name, seed, amp, gt, sigma, tau_rows=2.0):
    """A rice run whose torque curve is M~ = 1 + amp exp(-g / gt) + noise over a reference of 1:
    AR(1) noise of standard deviation sigma and correlation time tau_rows rows, its per-point fit
    error sigma sqrt(2 tau) recorded as torque.fit.per_point_sigma (what the analysis writes)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    g = np.arange(1, 800) * 0.02  # local strain 0.02-16
    rho = math.exp(-1.0 / tau_rows)
    e = np.zeros(len(g))
    for i in range(1, len(g)):
        e[i] = rho * e[i - 1] + math.sqrt(1 - rho**2) * rng.normal()
    M = 1 + amp * np.exp(-g / gt) + sigma * e
    tau_int = (1 + rho) / (2 * (1 - rho))  # the AR(1) integrated autocorrelation time, rows
    tq = {"curve": {"strain": list(g), "M_tilde": list(M), "reference_M_tilde": [1.0] * len(g)},
          "fit": {"per_point_sigma": sigma * math.sqrt(2 * tau_int), "from_strain": 0.1},
          "gamma_trans": _q(gt, 0.05), "M_max_over_M_inf": _q(1 + amp, 0.05)}
    return write_run(root, name, seed=seed, torque=tq)


def test_excess_bins_read_back_the_model(tmp_path):
    """The binned torque excess of the figure: each bin's mean is the model's mean over the bin
    within 3 of its stated errors in nearly every bin (a decaying excess and a deficit), and the
    stated error is the noise's: the bins' pulls have a spread near 1. Expected about 0.95 (the
    variance of the mean of 12-50 AR(1) rows is 0.84-0.98 of 2 tau_int sigma^2 / n), measured 0.87
    over 2 x 3 runs of 22 bins; the spread of 132 pulls is uncertain by about 6%, so 0.7-1.15 holds
    at 3-4 of those. An error too small by sqrt(2) gives about 1.23, one without the sqrt(2 tau) of
    the correlated rows 1.76."""
    import numpy as np

    pulls = []
    for k, amp in enumerate((0.5, -0.6)):
        for s in (1, 2, 3):
            d = _excess_run(tmp_path, f"r{k}_{s}", 10 * k + s, amp, 0.8, 0.05)
            (run,) = paper.find_runs([d])
            x, m, e = paper.excess_bins(run)
            edges = np.r_[np.arange(0, 2, 0.25), np.arange(2, 17, 1.0)]  # the figure's bins (EXCESS_*)
            g = np.arange(1, 800) * 0.02
            for lo, hi in zip(edges[:-1], edges[1:]):
                (j,) = np.flatnonzero(np.isclose(x, 0.5 * (lo + hi)))
                pulls.append((m[j] - np.mean(amp * np.exp(-g[(g >= lo) & (g < hi)] / 0.8))) / e[j])
    pulls = np.asarray(pulls)
    assert len(pulls) > 100
    assert np.mean(np.abs(pulls) < 3) > 0.97
    assert 0.7 < np.std(pulls) < 1.15


def test_excess_points_combine_seeds(tmp_path):
    """Seeds combined per bin (paper.combine) over every bin any run has: two runs to strain 16
    and one to strain 8 without a recorded fit error give N = 3 up to strain 8 and N = 2 beyond,
    each bin the mean of the runs that have it. The short run's error comes from its own excess
    rows (sigma sqrt(2 tau_int) of their later half): within a factor 2 of the recorded one of the
    same noise (a tau_int from ~200 rows is uncertain by ~25% in sqrt; without the sqrt(2 tau)
    the ratio would be 1 / 2.02)."""
    import numpy as np

    for s in (1, 2, 3):
        d = _excess_run(tmp_path, f"r{s}", s, 0.5, 0.8, 0.05)
        if s == 3:
            res = json.loads((d / "results.json").read_text())
            cur = res["torque"]["curve"]
            keep = [i for i, g in enumerate(cur["strain"]) if g < 8.0]
            for k in ("strain", "M_tilde", "reference_M_tilde"):
                cur[k] = [cur[k][i] for i in keep]
            del res["torque"]["fit"]["per_point_sigma"]
            (d / "results.json").write_text(json.dumps(res))
    runs = {r.dir.name: r for r in paper.find_runs([tmp_path])}
    x, vals = paper.excess_points(list(runs.values()))
    per = {k: paper.excess_bins(r) for k, r in runs.items()}
    assert len(x) == len(per["r1"][0]) and len(per["r3"][0]) < len(x)
    for xi, v in zip(x, vals):
        have = [p for p in per.values() if np.any(np.isclose(p[0], xi))]
        assert v.n == len(have) == (3 if xi < 8 else 2)
        assert v.value == pytest.approx(np.mean([p[1][np.isclose(p[0], xi)][0] for p in have]))
    short, full = per["r3"][2], per["r1"][2][: len(per["r3"][2])]
    assert np.all(np.isfinite(short)) and np.all((short / full > 0.5) & (short / full < 2.0))


def test_one_value_error_formatter(tmp_path, monkeypatch):
    """One formatter (_pm) for every 'value +- error' of paper.py: its formats are arguments, a
    missing error says so; the torque-excess legend is written by it (.2f), the alignment source (.3g/.2g)."""
    assert paper._pm(1.2345, 0.0567) == "1.23 +- 0.057"
    assert paper._pm(1.2345, 0.0567, ".2f", ".2f") == "1.23 +- 0.06"
    assert paper._pm(1.5, None, ".2f", ".2f") == "1.50 (no error)" and paper._pm(0.5, None) == "0.5 (no error)"
    _excess_run(tmp_path, "r1", 1, 0.5, 0.8, 0.05)
    runs = paper.find_runs([tmp_path])
    figs = []
    monkeypatch.setattr(paper, "_save", lambda fig, path: figs.append(fig) or str(path))
    assert paper.plot_torque_excess(runs, tmp_path / "t.png")
    (lab,) = [ln.get_label() for a in figs[0].axes for ln in a.get_lines() if ln.get_label().startswith("fit:")]
    assert lab == "fit: M~_max = 1.50 +- 0.05, gamma_trans = 0.80 +- 0.05"  # _excess_run's M_max/M_inf and gamma_trans


def test_bad_input_refused(tmp_path, capsys):
    assert main(["paper", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["paper", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "no results.json" in capsys.readouterr().err


def test_paper_figures_campaign_plans():
    """Every combination of campaigns/paper_figures.yaml (and the optional 0.26 rad/s file, and
    campaigns/paper.yaml: all three rates) validates; >= 3 seeds at 4.2 rad/s; each elongated sample subtracts the mustard run of its own
    rate and seed; the output intervals scale with 1/Omega, so that rows and samples per unit of
    strain match across the rates (within the 2 significant digits of the intervals)."""
    from splitcell.campaign import plan

    base = {"mustard", "rice20", "rice34", "rice45", "glass35", "peg33", "peg50"}
    for fname, n_runs, rates in (("paper_figures.yaml", 7 * 2 * 3, {4.2, 0.52}), ("paper_figures_026.yaml", 4 * 3, {0.26}),
                                 ("paper.yaml", 7 * 3 * 3, {4.2, 0.52, 0.26})):
        pl = plan(ROOT / "campaigns" / fname)
        assert len(pl.runs) == n_runs
        assert {r.scene.drive.omega for r in pl.runs} == rates
        fast = {r.scene.fill.seed for r in pl.runs if r.scene.drive.omega == 4.2}
        assert len(fast) >= 3 or 4.2 not in rates
        for r in pl.runs:
            om = r.scene.drive.omega
            suffix = "" if om == 4.2 else f"_{round(om * 100):03d}"
            assert r.scene_name.removesuffix(suffix) in base and r.scene_name.endswith(suffix)
            out, ms = r.scene.outputs, r.scene.measurements
            for got, at_fast in ((out.hdf5.series_every, 0.002), (ms.sample_every, 0.004), (out.checkpoint_every, 0.1)):
                assert got * om == pytest.approx(at_fast * 4.2, rel=0.02), (r.id, got)
            if r.scene_name.startswith("mustard"):
                assert r.is_reference and r.reference is None
            else:
                assert r.reference == f"mustard{suffix}__seed={r.scene.fill.seed}"
                assert r.scene.measurements.torque_reference == f"../{r.reference}"


def test_band_rate_slope_and_raw_torque_left_out(tmp_path):
    """Bands: theta_av flat in the shear rate agrees, theta_av = 15 + 4 log10(rate) does not.
    A torque fitted without the mustard subtraction does not enter gamma_trans."""
    rates = [2.0, 4.0, 8.0, 16.0, 32.0]  # 1.2 decades: enough span for a verdict (paper.MIN_RATE_DECADES)
    for s in (1, 2):
        d = write_run(tmp_path / "flat", f"r{s}", seed=s, bands=rates, t_window=(0.0, 10.0),
                      torque={"gamma_trans": _q(1.0, 0.1), "M_max_over_M_inf": _q(2.5, 0.1)})
        res = json.loads((d / "results.json").read_text())
        for b, g in zip(res["bands"]["bands"], rates):
            b["tracers"]["theta_av_deg"] = _q(15.0 + 0.3 * (s - 1.5), 0.5)
        (d / "results.json").write_text(json.dumps(res))
        d2 = write_run(tmp_path / "rate", f"r{s}", seed=s, bands=rates, t_window=(0.0, 10.0))
        res = json.loads((d2 / "results.json").read_text())
        for b, g in zip(res["bands"]["bands"], rates):
            b["tracers"]["theta_av_deg"] = _q(15.0 + 4.0 * math.log10(g) + 0.3 * (s - 1.5), 0.5)
        (d2 / "results.json").write_text(json.dumps(res))
    runs = paper.find_runs([tmp_path / "flat"])
    pts = paper.point_table(runs)
    rows = paper.claims(runs, pts)
    r = _claim(rows, "theta_band_rate_slope[rice 3.4]")
    assert r["verdict"] == "agree" and r["ours"] == pytest.approx(0.0, abs=1e-9) and r["n_runs"] == 5
    assert pts[0]["gamma_trans"]["value"] is None and "without the mustard subtraction" in pts[0]["gamma_trans"]["method"]
    assert _claim(rows, "gamma_trans_rice")["verdict"] == "not measured"
    runs = paper.find_runs([tmp_path / "rate"])
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_band_rate_slope[rice 3.4]")
    assert r["verdict"] == "disagree" and r["ours"] == pytest.approx(4.0) and r["statistic"]["p"] < 1e-6


def test_band_rate_slope_short_span_inconclusive(tmp_path):
    """Flat bands over 0.6 decades of shear rate: no slope detected, but too short a lever arm for 'agree'."""
    rates = [4.0, 6.0, 9.0, 16.0]
    for s in (1, 2):
        d = write_run(tmp_path, f"r{s}", seed=s, bands=rates, t_window=(0.0, 10.0))
        res = json.loads((d / "results.json").read_text())
        for b in res["bands"]["bands"]:
            b["tracers"]["theta_av_deg"] = _q(15.0 + 0.3 * (s - 1.5), 0.5)
        (d / "results.json").write_text(json.dumps(res))
    runs = paper.find_runs([tmp_path])
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_band_rate_slope[rice 3.4]")
    assert r["statistic"]["p"] >= paper.P_TREND and r["statistic"]["span_decades"] == pytest.approx(math.log10(4.0))
    assert r["verdict"] == paper.INCONCLUSIVE and "0.6 decades" in r["note"]


def test_duplicate_seed_warned(tmp_path, capsys):
    """Two folders of one sample, rate and seed (two protocols, or a copy) are flagged, not silently averaged as seeds."""
    write_run(tmp_path / "a", "rice34", seed=1)
    write_run(tmp_path / "b", "rice34", seed=1)
    assert main(["paper", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "o")]) == 0
    assert "same seed" in capsys.readouterr().err
    assert "same seed" in (tmp_path / "o" / "README.md").read_text()
