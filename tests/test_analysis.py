"""analysis.analyze_run and compare_runs on synthetic run folders (no simulation).

The fake folders follow the run.h5 layout the runner and measure.Sampler write: /provenance
(scene_yaml), /series, /measure (attrs, rows, fields, order, tracers) and summary.json. Every
test recovers values the data were generated with.
"""

from __future__ import annotations

import csv
import json
import math

import h5py
import numpy as np
import pytest
import yaml
from scipy.special import erf

from plotcheck import assert_drawn, count_colour
from splitcell.analysis import analyze_run, compare_runs, fitted_borders, order_parameters, order_tensor
from physics_setup import true_order

D = 0.004  # grain diameter, m
RHO = 1450.0  # kg/m^3
R_P = 0.08  # disc radius, m (D_p = 40 d)
R_CONT = 0.14  # container radius, m
H = 0.044  # fill height, m
Z_S = 0.042  # surface height (centres of the top grains), m
PHI = 0.6
V_GRAIN = math.pi / 6 * D**3  # grain volume used for the fake volume sums, m^3
RC_TRUE, W_TRUE = 0.08, 0.008  # surface erf profile of the fake fields, m


def scene_dict(*, shear_zone=False, bands=None, tracers=None, order=False, torque=False, reference=None,
               omega=1.0, aspect=3.4, steady=0.5) -> dict:
    return {
        "name": "fake", "device": "cpu",
        "geometry": {"container_diameter": 2 * R_CONT, "disc_diameter": 2 * R_P, "fill_height": H},
        "material": {"density": RHO},
        "particles": {"shape": "rice", "diameter": D, "aspect_ratio": aspect},
        "fill": {"packing_fraction": PHI},
        "drive": {"omega": omega, "start": 0.0, "ramp": 0.0},
        "run": {"gravity": 9.81},
        "measurements": {"shear_zone": shear_zone, "bands": bands, "tracers": tracers, "order": order,
                         "torque_transient": torque, "torque_reference": reference, "sample_every": None,
                         "steady_fraction": steady, "surface_depth": 2.0, "bulk_depth": 4.0},
    }


def draw_axes(rng, n, theta_deg, s_phi_deg, s_psi_deg):
    """Unit axes (flow, in, z) with in-plane angle theta + N(0, s_phi) and elevation N(0, s_psi),
    head or tail at random."""
    phi = np.radians(theta_deg + s_phi_deg * rng.standard_normal(n))
    psi = np.radians(s_psi_deg * rng.standard_normal(n))
    ell = np.column_stack([np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)])
    return ell * rng.choice([-1.0, 1.0], size=(n, 1))


def fold(l_local):
    lf, li = l_local[:, 0], l_local[:, 1]
    flip = np.where(lf < 0, -1.0, 1.0)
    th = np.degrees(np.arctan2(li * flip, lf * flip))
    return np.where(th <= -90.0, th + 180.0, th)


def erf_field(r, z):
    return np.broadcast_to((0.5 + 0.5 * erf((RC_TRUE - r) / W_TRUE))[:, None], (len(r), len(z)))


def write_run(path, scene, *, seed=0, n_samples=40, duration=4.0, fields=None, omega_noise=0.05,
              order=None, tracers=None, torque=None, n_series=200, torque_noise=0.02, with_rows=True, lz=None,
              summary_extra=None, packing=None, tracer_mix=None):
    """Write RUN_DIR/run.h5 and summary.json.

    fields(r, z) -> omega/Omega (nr, nz) on the field bin centres; order: {"zone": (lo, hi),
    0: (theta, s_phi, s_psi), 1: (...)} for the two layers (isotropic outside the zone);
    tracers: (theta, s_phi, s_psi, count, r_lo, r_hi); torque(gamma_nominal) -> M (N m), the
    torque on the static walls; lz(t) -> the grains' L_z (kg m^2/s): then the series gets
    angular_momentum_z and drive_torque = torque + (L[i] - L[i-1]) / (t[i] - t[i-1]) (the interval
    mean of dL_z/dt, the first row without); packing(t) -> the bed's packing fraction at the
    samples' times (default PHI throughout): the fields' volume_sum is scaled to it; tracer_mix(t_eff)
    -> the fraction of the tracers drawn from the tracers' distribution at the sample (driven time
    t_eff = t - t_drive, the scenes' ramp is 0), the others isotropic (default: all of them)."""
    rng = np.random.default_rng(seed)
    path.mkdir(parents=True, exist_ok=True)
    omega = scene["drive"]["omega"]
    t_drive, dt_step = 0.5, 1e-4
    settle_rows = 20
    t_set = np.linspace(0.0, t_drive, settle_rows, endpoint=False)
    t_drv = t_drive + duration * np.arange(1, n_series + 1) / n_series
    ts = np.concatenate([t_set, t_drv])
    phase = np.concatenate([np.zeros(settle_rows), np.ones(n_series)])
    g_nom = abs(omega) * R_P * np.clip(ts - t_drive, 0, None) / H
    M = np.zeros_like(ts)
    if torque is not None:
        M = torque(g_nom) * (1 + torque_noise * rng.standard_normal(len(ts)))
        M[phase == 0] = 0.0
    M_wall = M.copy()
    if lz is not None:
        L = np.asarray(lz(ts), float)
        M[1:] += np.diff(L) / np.diff(ts)
    t_s = t_drive + duration * np.arange(1, n_samples + 1) / n_samples
    steps = np.round(t_s / dt_step).astype(np.int64)
    with h5py.File(path / "run.h5", "w") as f:
        f.create_group("provenance").attrs.update({"scene_yaml": yaml.safe_dump(scene), "device": "cpu (fake)"})
        s = f.create_group("series")
        s["time"], s["phase"], s["drive_torque"] = ts, phase, M
        if lz is not None:
            s["angular_momentum_z"] = L
        s["disc_omega"] = np.where(phase > 0, omega, 0.0)
        s["kinetic_energy"] = np.zeros_like(ts)
        s["step"] = np.round(ts / dt_step).astype(np.int64)
        if not with_rows:
            pass
        else:
            g = f.create_group("measure")
            g.attrs.update({"field_dr": D / 2, "field_dz": D, "order_dr": D, "surface_depth": 2 * D,
                            "bulk_depth": 4 * D, "omega_sign": 1.0 if omega >= 0 else -1.0,
                            "tracer_count": 0 if tracers is None else tracers[3]})
            rows = g.create_group("rows")
            rows["step"], rows["time"] = steps, t_s
            rows["strain"] = abs(omega) * R_P * (t_s - t_drive) / H
            rows["surface_height"] = Z_S + 1e-5 * rng.standard_normal(n_samples)
            if fields is not None:
                nr, nz = int(math.ceil(R_CONT / (D / 2))), 33
                r = (np.arange(nr) + 0.5) * D / 2
                z = (np.arange(nz) + 0.5) * D
                vol = np.pi * ((np.arange(nr) + 1) ** 2 - np.arange(nr) ** 2) * (D / 2) ** 2 * D
                lam = np.where(z[None, :] < Z_S + D / 2, PHI * vol[:, None] / V_GRAIN, 0.0)
                mean = omega * fields(r, z)
                cnt = rng.poisson(lam, size=(n_samples, nr, nz)).astype(float)
                sig = omega_noise * abs(omega)
                noise_sum = np.sqrt(cnt) * sig * rng.standard_normal(cnt.shape)
                fg = g.create_group("fields")
                fg["step"] = steps
                fg["count"] = cnt.astype(np.float32)
                fg["omega_sum"] = cnt * mean + noise_sum
                fg["omega2_sum"] = cnt * mean**2 + 2 * mean * noise_sum + cnt * sig**2
                scale = np.ones(n_samples) if packing is None else np.asarray(packing(t_s), float) / PHI
                fg["volume_sum"] = cnt * V_GRAIN * scale[:, None, None]
            if order is not None:
                nr_o = int(math.ceil(R_CONT / D))
                rc = (np.arange(nr_o) + 0.5) * D
                cnt = np.zeros((n_samples, nr_o, 2), np.float32)
                ll = np.zeros((n_samples, nr_o, 2, 6))
                lo, hi = order["zone"]
                comps = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
                for i in range(n_samples):
                    for k in range(nr_o):
                        for layer in (0, 1):
                            n = 30 + 30 * layer
                            if lo <= rc[k] <= hi:
                                ell = draw_axes(rng, n, *order[layer])
                            else:
                                v = rng.standard_normal((n, 3))
                                ell = v / np.linalg.norm(v, axis=1, keepdims=True)
                            cnt[i, k, layer] = n
                            ll[i, k, layer] = [np.sum(ell[:, a] * ell[:, b]) for a, b in comps]
                og = g.create_group("order")
                og["step"], og["count"], og["ll_sum"] = steps, cnt, ll
            if tracers is not None:
                th, sp, ss, n_tr, r_lo, r_hi = tracers
                r_tr = rng.uniform(r_lo, r_hi, n_tr)
                cols = {k: [] for k in ("step", "grain", "r", "depth", "theta_deg", "inplane_length", "l_local")}
                for i in range(n_samples):
                    ell = draw_axes(rng, n_tr, th, sp, ss)
                    if tracer_mix is not None:
                        iso = rng.random(n_tr) >= tracer_mix(t_s[i] - t_drive)
                        v = rng.standard_normal((int(iso.sum()), 3))
                        ell[iso] = v / np.linalg.norm(v, axis=1, keepdims=True)
                    cols["step"].append(np.full(n_tr, steps[i]))
                    cols["grain"].append(np.arange(n_tr, dtype=np.int32))
                    cols["r"].append(r_tr.astype(np.float32))
                    cols["depth"].append(rng.uniform(-0.5 * D, 2 * D, n_tr).astype(np.float32))
                    cols["theta_deg"].append(fold(ell).astype(np.float32))
                    cols["inplane_length"].append(np.hypot(ell[:, 0], ell[:, 1]).astype(np.float32))
                    cols["l_local"].append(ell.astype(np.float32))
                tg = g.create_group("tracers")
                for k, v in cols.items():
                    tg[k] = np.concatenate(v)
    (path / "summary.json").write_text(json.dumps({
        "scene": scene["name"], "device": "cpu (fake)", "wall_s": 12.5, "sphere_steps": 123456,
        "drive_start_s": t_drive, "end_time_s": float(ts[-1]), **(summary_extra or {})}))
    write_run.M_wall = M_wall  # the wall torque per series row, for the tests
    return path


def within(q, truth, k=3.0):
    """|value - truth| <= k error, with a finite positive error."""
    assert q["error"] is not None and q["error"] > 0, q
    assert abs(q["value"] - truth) <= k * q["error"], (q, truth)


SURF = (12.0, 15.0, 10.0)  # theta, in-plane spread, out-of-plane spread (deg)
BULK = (8.0, 10.0, 5.0)


def mirror(spec):
    return (-spec[0],) + tuple(spec[1:])


@pytest.fixture(scope="module")
def oriented_runs(tmp_path_factory):
    """Two full fake runs: director at +12 deg and at -12 deg (mirrored) to the flow."""
    out = {}
    for sign in (1, -1):
        surf, bulk = (SURF, BULK) if sign > 0 else (mirror(SURF), mirror(BULK))
        sc = scene_dict(shear_zone=True, bands={"count": 15, "width": None}, tracers=0.06, order=True, torque=True,
                        aspect=3.4 if sign > 0 else 5.0)
        p = write_run(tmp_path_factory.mktemp(f"orient{sign:+d}"), sc, seed=1 + sign % 3, fields=erf_field,
                      order={"zone": (RC_TRUE - W_TRUE, RC_TRUE + W_TRUE), 0: surf, 1: bulk},
                      tracers=surf + (600, RC_TRUE - 8 * D, RC_TRUE + 8 * D),
                      torque=lambda g: 0.2 * (1 + 0.5 * np.exp(-g / 0.5)))
        out[sign] = (p, analyze_run(p, plots=sign > 0))
    return out


@pytest.mark.parametrize("sign", [1, -1])
def test_order_tensor_recovers_S_D_and_signed_angle(oriented_runs, sign):
    _, res = oriented_runs[sign]
    for layer, spec in (("surface", SURF), ("bulk", BULK)):
        spec = spec if sign > 0 else mirror(spec)
        tru = true_order(*spec)
        sec = res[layer]
        within(sec["S"], tru["S"])
        within(sec["D"], tru["D"])
        within(sec["theta_av_deg"], spec[0])
        assert np.sign(sec["theta_av_deg"]["value"]) == sign
        # the block error is the sampling error of n independent grains (10 blocks: +-25%)
        rng = np.random.default_rng(9)
        s_sets = [order_parameters(order_tensor(ell.T @ ell / len(ell)))["S"]
                  for ell in (draw_axes(rng, sec["samples"], *spec) for _ in range(200))]
        assert 0.4 < sec["S"]["error"] / np.std(s_sets) < 2.5
        assert sec["zone"]["r_min_m"] == pytest.approx(RC_TRUE - W_TRUE, abs=3e-4)


@pytest.mark.parametrize("sign", [1, -1])
def test_band_tracers_theta_S_and_width(oriented_runs, sign):
    _, res = oriented_runs[sign]
    spec = SURF if sign > 0 else mirror(SURF)
    tru = true_order(*spec)
    bl = res["bands"]["bands"]
    assert len(bl) == 15
    fitted = [b["tracers"] for b in bl if b["tracers"]["theta_av_deg"]["value"] is not None]
    assert len(fitted) >= 13
    for t in fitted:
        within(t["theta_av_deg"], spec[0], 4)
        within(t["S"], tru["S"], 4)
        within(t["width_deg"], spec[1], 4)
    mean_theta = np.mean([t["theta_av_deg"]["value"] for t in fitted])
    assert mean_theta == pytest.approx(spec[0], abs=1.5)
    oe = res["orientation_evolution"]
    assert oe["strain"] == "local"
    dens = np.array(oe["density_per_deg"], float)
    np.testing.assert_allclose(np.nansum(dens * 5.0, axis=1)[np.array(oe["counts"]).sum(1) > 0], 1.0, rtol=1e-4)
    th = [q["value"] for q in oe["theta_av_deg"] if q["value"] is not None]
    assert len(th) >= 5 and abs(np.mean(th) - spec[0]) < 3


def test_orientation_evolution_alignment_strain(oriented_runs):
    """The analysis writes orientation_evolution.alignment_strain from its own S bins (the fit the
    paper applies to older results.json): these tracers are aligned from the first sample, so S is
    at its plateau from the first strain bin on: no value, the first bin's end as an upper bound."""
    from splitcell.transient import alignment_from_transient

    _, res = oriented_runs[1]
    oe = res["orientation_evolution"]
    q, fit = oe["alignment_strain"], alignment_from_transient(oe)
    assert not fit.ok and q["value"] is None and q["note"] == fit.reason and "relaxes within the first bin" in q["note"]
    assert q["upper_bound"] == pytest.approx(oe["strain_edges"][1]) and q["strain"] == "local" and q["unit"] == "1"
    assert oe["alignment_fit"]["bins"] == len(oe["S"]) and oe["alignment_fit"]["plateau_S"]["value"] == pytest.approx(fit.plateau)


def test_orientation_evolution_alignment_strain_of_a_relaxing_start(tmp_path):
    """Tracers isotropic at the drive start that align as 1 - exp(-gamma / 6) (gamma the local strain
    gamma_dot_max t_eff, gamma_dot_max = |Omega| R_c / (sqrt(pi) W) of the fake fields: 5.6/s, 23 of
    strain over the run): S = S_aligned (1 - exp(-gamma / 6)) and the analysis' alignment_strain is 6
    within 3 of its errors, S_inf the aligned tracers' S within 3 of its errors."""
    ga = 6.0
    gdm = RC_TRUE / (math.sqrt(math.pi) * W_TRUE)
    sc = scene_dict(shear_zone=True, tracers=0.06)
    p = write_run(tmp_path / "relax", sc, seed=5, fields=erf_field, tracers=SURF + (600, RC_TRUE - 8 * D, RC_TRUE + 8 * D),
                  tracer_mix=lambda t: 1.0 - math.exp(-gdm * t / ga))
    oe = analyze_run(p, plots=False)["orientation_evolution"]
    q = oe["alignment_strain"]
    assert q["strain"] == "local" and q["value"] is not None, q
    within(q, ga)
    within(oe["alignment_fit"]["S_inf"], true_order(*SURF)["S"])


def test_erf_fit_phi_and_borders(oriented_runs):
    p, res = oriented_runs[1]
    sz = res["shear_zone"]
    within(sz["R_c_m"], RC_TRUE)
    within(sz["W_m"], W_TRUE)
    assert sz["R_c_m"]["error"] < 0.05 * W_TRUE and sz["W_m"]["error"] < 0.05 * W_TRUE
    assert sz["R_c_m"]["error"] >= sz["R_c_m"]["error_fit"]
    within(sz["packing_fraction_bulk"], PHI)
    inner, outer, _ = fitted_borders(RC_TRUE, W_TRUE)
    within(sz["borders_fit"]["inner_m"], inner)
    within(sz["borders_fit"]["outer_m"], outer)
    assert abs(sz["borders_fd"]["inner_m"]["value"] - inner) < 2 * D
    assert abs(sz["borders_fd"]["outer_m"]["value"] - outer) < 2 * D
    within(sz["gamma_dot_max_surface_per_s"], RC_TRUE / (math.sqrt(math.pi) * W_TRUE))
    fitted_depths = [e for e in sz["depths"] if e["R_c_m"]["value"] is not None]
    assert len(fitted_depths) >= 8
    for e in fitted_depths:
        within(e["R_c_m"], RC_TRUE, 4)
    # results.json on disk equals the returned dict; plots written
    assert json.loads((p / "results.json").read_text())["shear_zone"]["R_c_m"] == sz["R_c_m"]
    # the plots show the data: pixel size of the figure and the marks: the depth profiles'
    # colours (shear zone), 2 x 13 fitted bands' black markers (bands), the red fit line
    # (torque), the viridis density map (orientation evolution)
    plot = p / "plots"
    assert_drawn(plot / "shear_zone.png", (11, 4.2), 120, colours=("tab:blue", "tab:orange", "tab:green"))
    assert_drawn(plot / "bands.png", (9, 3.8), 120, black_marks=2 * 13, ms=4)
    img = assert_drawn(plot / "torque.png", (11, 4.0), 120, colours=("red", "tab:grey"))
    assert count_colour(img, "tab:orange", 0.08) > 20  # the measured M_max marker
    img = assert_drawn(plot / "orientation_evolution.png", (6.4, 6.0), 120)
    assert sum(count_colour(img, c, 0.06) for c in ("#440154", "#21918c", "#fde725", "#3b528b", "#5ec962")) > 0.01 * img[..., 0].size
    assert res["cost"]["wall_s"]["value"] == 12.5 and res["cost"]["sphere_steps"]["value"] == 123456
    assert res["torque"]["strain"] == "local"


def test_packing_evolution_follows_a_compacting_bed(tmp_path):
    """shear_zone.packing_evolution: a bed whose packing rises linearly in time from 0.52 to 0.58
    is read back per strain bin (local strain = gamma_dot_max x t_eff) within 4 standard errors
    (of about ten samples each) of the truth at the bin's samples, in the bulk and in the zone; a constant bed shows no trend."""
    t0, dur, N = 0.5, 4.0, 200  # write_run's drive start and duration; 10 samples per strain bin

    def rising(t):
        return 0.52 + 0.06 * (np.asarray(t) - t0) / dur

    sc = scene_dict(shear_zone=True)
    p = write_run(tmp_path / "rising", sc, seed=3, fields=erf_field, packing=rising, n_samples=N,
                  summary_extra={"drive_start": {"packing_fraction_bulk": {"value": 0.50, "unit": "1"}}})
    res = analyze_run(p)
    pe = res["shear_zone"]["packing_evolution"]
    # plots/packing.png: the bulk (black) and zone (red) points, the drive start (blue) and steady (grey) lines
    assert_drawn(p / "plots" / "packing.png", (6.4, 4.0), 120, colours=("tab:red", "tab:blue", "tab:grey"), black_marks=10, ms=3)
    assert pe["strain"] == "local" and pe["samples"] == N
    gdm = res["shear_zone"]["gamma_dot_max_surface_per_s"]["value"]
    edges = np.array(pe["strain_edges"])
    t_s = t0 + dur * np.arange(1, N + 1) / N
    g_s = gdm * (t_s - t0)
    ib = np.clip(np.searchsorted(edges, g_s, side="right") - 1, 0, len(edges) - 2)
    for layer in ("bulk", "zone"):
        vals = pe[layer]
        assert len(vals) == len(edges) - 1
        for k, q in enumerate(vals):
            truth = float(np.mean(rising(t_s[ib == k])))
            assert abs(q["value"] - truth) < 4 * q["error"] + 1e-3, (layer, k, q, truth)
        assert vals[-1]["value"] - vals[0]["value"] > 0.04  # the rise is seen
    flat = write_run(tmp_path / "flat", sc, seed=4, fields=erf_field, n_samples=N)
    pf = analyze_run(flat, plots=False)["shear_zone"]["packing_evolution"]["bulk"]
    assert abs(pf[-1]["value"] - pf[0]["value"]) < 4 * math.hypot(pf[-1]["error"], pf[0]["error"])
    within(pf[0], PHI)


def test_packing_evolution_errors_count_correlated_samples(tmp_path):
    """A steady bed whose packing fluctuates about 0.55 with AR(1) noise of correlation time 5
    samples (tau_int 5.0): the per-bin errors carry sqrt(2 tau_int), so the bins' pulls about 0.55
    spread near 1: 1.02 over these 3 runs x 20 bins, 1.13 over 8 runs (above 1: tau_int is
    estimated low from 200 samples, and each bin's own scatter of ~10 correlated samples is low).
    The spread of 60 pulls is uncertain by about 9%, so 0.75-1.3 holds at about 3 of those; an
    error with sqrt(tau_int) for sqrt(2 tau_int) gives 1.45, the plain standard error 2.44 (8 runs).
    The recorded tau_int is above 1 (8 runs: 1.6-3.8, below 5: the counts' Poisson noise is
    independent between samples, and 200 samples are few)."""
    rho, sd, N = math.exp(-1.0 / 5.0), 0.004, 200
    pulls, taus = [], []
    for seed in (1, 2, 3):
        rng = np.random.default_rng(100 + seed)
        e = np.zeros(N)
        e[0] = rng.normal()
        for i in range(1, N):
            e[i] = rho * e[i - 1] + math.sqrt(1 - rho**2) * rng.normal()
        p = write_run(tmp_path / f"r{seed}", scene_dict(shear_zone=True), seed=seed, fields=erf_field, n_samples=N,
                      packing=lambda t, e=e: 0.55 + sd * e[: len(t)])
        pe = analyze_run(p, plots=False)["shear_zone"]["packing_evolution"]
        taus.append(pe["tau_int_samples"]["bulk"])
        pulls += [(q["value"] - 0.55) / q["error"] for q in pe["bulk"]]
    assert len(pulls) == 60 and all(1 < t < 10 for t in taus), taus
    assert 0.75 < float(np.std(pulls)) < 1.3, np.std(pulls)


def test_torque_transient_without_reference(tmp_path):
    sc = scene_dict(torque=True)
    write_run(tmp_path / "run", sc, seed=3, torque=lambda g: 0.3 * (1 + 0.5 * np.exp(-g / 0.5)), n_series=400, with_rows=False)
    res = analyze_run(tmp_path / "run", plots=False)
    tq = res["torque"]
    assert tq["strain"] == "nominal" and "reference" not in tq["curves"]
    within(tq["gamma_trans"], 0.5)
    within(tq["M_max_over_M_inf"], 1.5)
    within(tq["M_inf_Nm"], 0.3)
    assert tq["gamma_trans"]["error"] < 0.1


def test_measurement_objects_hand_on_their_properties(oriented_runs):
    """The measurement objects of cells/split_bottom_analysis.py used directly: ShearZone's
    properties are the fitted erf profile (R_c, W, gamma_dot_max = R_c / (sqrt(pi) W) per unit
    Omega), the same numbers as its to_json(); Torque and Order built on it agree with the
    results.json analyze_run wrote; to_json() before compute() is refused."""
    from splitcell.cells.split_bottom_analysis import Order, ShearZone, Torque, load_run
    from splitcell.steady import steady_window

    p, res = oriented_runs[1]
    run = load_run(p)
    win = steady_window(len(run.rows["step"]), 0.5)
    with pytest.raises(RuntimeError, match="before compute"):
        ShearZone(run, win).to_json()
    sz = ShearZone(run, win).compute()
    assert sz.ok and sz.reason is None
    assert sz.R_c == sz.to_json()["R_c_m"]["value"] == res["shear_zone"]["R_c_m"]["value"]
    assert abs(sz.R_c - RC_TRUE) < 3 * res["shear_zone"]["R_c_m"]["error"]
    assert abs(sz.W - W_TRUE) < 3 * res["shear_zone"]["W_m"]["error"]
    assert sz.gamma_dot_max == pytest.approx(abs(run.omega) * sz.R_c / (math.sqrt(math.pi) * sz.W), rel=1e-12)
    tq = Torque(run, sz, None, None).compute()
    assert tq.strain == "local" and tq.M_inf == res["torque"]["M_inf_Nm"]["value"]
    assert tq.gamma_trans == res["torque"]["gamma_trans"] and len(tq.excess) == len(tq.curve.t)
    o = Order(run, win, sz).compute()
    assert o.surface["S"] == res["surface"]["S"] and o.bulk["theta_av_deg"] == res["bulk"]["theta_av_deg"]


def test_torque_transient_with_reference(tmp_path):
    ref = lambda g: 1 + 0.3 * np.exp(-g / 0.2)  # noqa: E731
    write_run(tmp_path / "ref", scene_dict(torque=True), seed=4, torque=lambda g: 0.1 * ref(g), n_series=400, torque_noise=0.01, with_rows=False)
    sc = scene_dict(torque=True, reference="../ref")
    write_run(tmp_path / "run", sc, seed=5, torque=lambda g: 0.25 * (ref(g) + 0.5 * np.exp(-g / 0.8)), n_series=400, torque_noise=0.01, with_rows=False)
    res = analyze_run(tmp_path / "run", plots=False)
    tq = res["torque"]
    assert tq["curves"]["reference"] == str((tmp_path / "ref").resolve())
    assert tq["fitted"].startswith("M~ - M~_ref")
    within(tq["gamma_trans"], 0.8)
    within(tq["M_max_over_M_inf"], 1.5)


def test_band_shear_rate_rigid_rotation_is_zero(tmp_path):
    sc = scene_dict(shear_zone=True, bands={"count": 5, "width": None})
    write_run(tmp_path / "run", sc, seed=6, fields=lambda r, z: np.ones((len(r), len(z))))
    res = analyze_run(tmp_path / "run", plots=False)
    assert res["shear_zone"]["R_c_m"]["value"] is None and res["shear_zone"]["R_c_m"]["note"].startswith("not fitted")
    assert res["bands"]["centre_m"]["value"] == R_P
    for b in res["bands"]["bands"]:
        g = b["gamma_dot_per_s"]
        assert g["error"] is not None and g["error"] > 0
        assert g["value"] <= 3 * g["error"]
        assert g["error"] < 0.1  # 1/s, against 5.6 1/s at the centre of the fake erf zone
        assert b["samples"] > 0


def test_band_shear_rate_linear_profile(tmp_path):
    omega, R = 2.0, R_CONT
    sc = scene_dict(shear_zone=True, bands={"count": 7, "width": None}, omega=omega)
    write_run(tmp_path / "run", sc, seed=7, fields=lambda r, z: np.broadcast_to((1 - r / R)[:, None], (len(r), len(z))))
    res = analyze_run(tmp_path / "run", bands=9, plots=False)
    bl = res["bands"]["bands"]
    assert len(bl) == 9
    for b in bl:
        within(b["gamma_dot_per_s"], omega * b["r_m"]["value"] / R)
        P = res["bands"]["pressure_Pa"]["value"]
        assert b["I"]["value"] == pytest.approx(b["gamma_dot_per_s"]["value"] * D * math.sqrt(RHO / P))
    assert res["bands"]["pressure_Pa"]["value"] == pytest.approx(PHI * RHO * 9.81 * D, rel=0.01)


def test_absent_sections_are_absent(tmp_path):
    write_run(tmp_path / "t", scene_dict(torque=True), torque=lambda g: 0.3 + 0 * g, with_rows=False)
    res = analyze_run(tmp_path / "t", plots=False)
    on_disk = json.loads((tmp_path / "t" / "results.json").read_text())
    for r in (res, on_disk):
        assert "torque" in r and "cost" in r
        for k in ("shear_zone", "bands", "surface", "bulk", "orientation_evolution"):
            assert k not in r
    write_run(tmp_path / "s", scene_dict(shear_zone=True), fields=erf_field)
    res = analyze_run(tmp_path / "s", plots=False)
    assert "shear_zone" in res
    for k in ("bands", "surface", "bulk", "orientation_evolution", "torque"):
        assert k not in res
    assert not (tmp_path / "s" / "plots").exists()


def test_compare_runs_table(oriented_runs, tmp_path):
    dirs = [oriented_runs[1][0], oriented_runs[-1][0]]
    table = compare_runs(dirs, tmp_path / "cmp")
    assert len(table["rows"]) == 2
    with open(tmp_path / "cmp" / "comparison.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["aspect_ratio"]) for r in rows] == [3.4, 5.0]
    assert float(rows[0]["surface_theta_av_deg"]) == pytest.approx(12, abs=2)
    assert float(rows[1]["surface_theta_av_deg"]) == pytest.approx(-12, abs=2)
    assert float(rows[0]["bands_theta_av_deg"]) == pytest.approx(12, abs=1.5)
    assert float(rows[1]["bulk_S"]) == pytest.approx(true_order(*BULK)["S"], abs=0.02)
    assert float(rows[0]["surface_optical_theta_av_deg"]) == pytest.approx(12, abs=2)  # the tracers' Gaussian centre
    assert float(rows[1]["bulk_xray_theta_av_deg"]) == pytest.approx(-BULK[0], abs=2)  # the bulk director
    js = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert len(js["rows"]) == 2
    for name in ("theta_vs_aspect.png", "theta_vs_S.png"):  # surface, bulk and bands points: blue, red, green marks
        assert_drawn(tmp_path / "cmp" / name, (5.5, 4.0), 120, colours=("tab:blue", "tab:red", "tab:green"))


def test_missing_tensor_error_is_null_and_torque_without_strain_is_no_curve():
    """A per-sample order-tensor component without an error (fewer than 2 finite samples) is
    written as null, not 0.0; a torque series whose every strain is NaN (no run.H for the nominal
    strain, no shear zone) gives the no-curve note instead of an internal error."""
    from types import SimpleNamespace

    from splitcell.cells.split_bottom_analysis import Torque, _component_errors, _torque_curves
    from splitcell.quantities import rounded_list

    tt = np.random.default_rng(3).normal(size=(12, 3, 3))
    tt[:, 0, 2] = np.nan
    tt[1:, 1, 1] = np.nan  # one finite sample
    e = _component_errors(tt)
    assert np.isnan(e[0, 2]) and np.isnan(e[1, 1])
    assert np.all(np.isfinite(np.delete(e.ravel(), [2, 4]))) and np.all(np.delete(e.ravel(), [2, 4]) > 0)
    listed = rounded_list(e)
    assert listed[0][2] is None and listed[1][1] is None

    t = np.linspace(0.0, 1.0, 50)
    run = SimpleNamespace(series={"time": t, "drive_torque": np.ones_like(t), "phase": np.ones_like(t)}, t_drive=0.0,
                          meas={}, H=None, nominal_strain=lambda x: np.full(np.shape(x), np.nan), t_eff=lambda x: x)
    assert _torque_curves(run, None) is None
    tq = Torque(run, None, None, None).compute()
    assert tq.M_inf is None and "not fitted" in tq.to_json()["note"] and "run.H" in tq.to_json()["note"]
