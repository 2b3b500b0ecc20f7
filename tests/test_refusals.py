"""Every pre-run refusal, and the fix it names: each test builds a scene the check refuses, reads
the fix from the message (the key and, where the message gives one, the number), applies it and
re-runs the same check, which must then pass. The numbers in the fixes are derived in
splitcell.stability from the scaling of the checked quantity (overlap ~ E^-2/3 under a load,
~ H^2/3 with the bed's height; stored energy ~ overlap^5/2; rim displacement ~ Omega), and
the messages round them in the safe direction (stability.up / down, 3 significant digits):
applying them as printed must clear the check and land within 0.2% of the limit (3 digits:
<= 0.1% in the value, times the exponent of the scaling).

Plus one cheap near-limit stress scene run through benchmarks/stress_suite.py (the slow suite
is not run by default): overlaps just below the accepted energy, run stably.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import re
from pathlib import Path

import pytest

from splitcell import stability
from splitcell.cells.couette import pressure_overlap, preflight as couette_preflight
from splitcell.scene import parse_scene
from splitcell.simulation import SetupError, layout, nominal_fill_height, time_step

ROOT = Path(__file__).resolve().parents[1]
TINY = (ROOT / "tests" / "data" / "tiny.yaml").read_text()
TINY_COUETTE = (ROOT / "tests" / "data" / "tiny_couette.yaml").read_text()


def edit(text: str, *pairs) -> str:
    for a, b in pairs:
        assert a in text, a
        text = text.replace(a, b)
    return text


def lattice(overlap: float, text: str = TINY) -> str:
    """The tiny cell on a cubic lattice of pitch d (1 - overlap), equal spheres."""
    return edit(text, ("  seed: 3\n", f"  seed: 3\n  method: lattice\n  initial_overlap: {overlap}\n"),
                ("  width: 0.05\n", "  width: 0.0\n"), ("  distribution: uniform\n", ""))


def check(text: str):
    sc = parse_scene(text, "x.yaml")
    lay = layout(sc)
    return sc, lay, stability.check_layout(sc, lay, time_step(sc, lay.cloud_top))


def refusals(rep, check_name: str, key: str | None = None):
    return [f for f in rep.refusals if f.check == check_name and (key is None or f.key == key)]


def number(pattern: str, message: str) -> float:
    m = re.search(pattern, message)
    assert m, (pattern, message)
    return float(m.group(1))


def test_static_bed_weight_refused_and_the_named_modulus_is_enough():
    """A bed of H = 3 m of the tiny cell's spheres (E = 5 MPa): the largest contact forces at the
    bottom overlap beyond run.guard.max_overlap. The modulus named in the message brings the
    predicted overlap to the limit (overlap ~ E*^-2/3: the message's E_need = E (ov/lim)^1.5)."""
    sc = parse_scene(TINY, "x.yaml")
    lay = layout(sc)
    ts = time_step(sc, lay.cloud_top)
    rep = stability.check_scene(sc, timestep=ts, fill_height=3.0)
    (f,) = refusals(rep, "static")
    assert f.key == "material.youngs_modulus" and f.value > f.limit == sc.run.guard.max_overlap
    assert "lower the bed (geometry.fill_height or .particle_count)" in f.message
    e_need = number(r"youngs_modulus to at least ([0-9.e+]+) Pa", f.message)
    sc2 = parse_scene(edit(TINY, ("youngs_modulus: 5.0e6", f"youngs_modulus: {e_need:.6g}")), "x.yaml")
    rep2 = stability.check_scene(sc2, timestep=time_step(sc2, lay.cloud_top), fill_height=3.0)
    assert not refusals(rep2, "static")
    assert rep2.estimates["static_overlap_max"] == pytest.approx(sc.run.guard.max_overlap, rel=2e-3)
    # the tiny cell's own bed is far from the limit
    rep3 = stability.check_scene(sc, timestep=ts, fill_height=nominal_fill_height(sc, 150))
    assert not refusals(rep3, "static") and rep3.estimates["static_overlap_max"] < 0.01


def test_float32_resolution_refused_and_the_named_omega_is_enough():
    """drive.omega = 1e-11 rad/s: the rim moves about 0.4 spacings of the positions' low part per
    step (2^-24 of the float32 spacing at R_c: two-float positions, kernels/twofloat.py), so no
    grain can follow the disc. The Omega named in the message (0.5 low-part spacing per step)
    clears the refusal, and is still warned about (below 10 spacings)."""
    text = edit(TINY, ("  omega: 5.0\n", "  omega: 1.0e-11\n"))
    sc, lay, rep = check(text)
    (f,) = refusals(rep, "float32")
    assert f.key == "drive.omega" and rep.estimates["rim_step_lo_ulp"] < stability.ULP_REFUSE
    om = number(r"raise drive\.omega \(rad/s\) to at least ([0-9.e+-]+)", f.message)
    _, _, rep2 = check(edit(TINY, ("  omega: 5.0\n", f"  omega: {om:.6g}\n")))
    assert not refusals(rep2, "float32")
    # the fix is printed rounded up to 3 significant digits: at most 1% above the limit
    assert stability.ULP_REFUSE <= rep2.estimates["rim_step_lo_ulp"] <= stability.ULP_REFUSE * 1.01
    assert [w for w in rep2.warnings if w.check == "float32" and w.key == "drive.omega"]  # still poor: warned


def test_initial_energy_refused_and_both_named_fixes_are_enough():
    """Overlaps of 0.04 d store 3x the energy that lifts every grain over the side wall. Each of
    the two fixes the message names clears it: the overlap it names (energy ~ overlap^5/2 to
    ~1%, checked by the check on the rebuilt layout), or the container height it names (the
    lift energy grows linearly with the wall's height above the cloud)."""
    sc, lay, rep = check(lattice(0.04))
    (f,) = [g for g in refusals(rep, "initial") if g.unit == "J"]
    ok = number(r"give fill\.initial_overlap <= ([0-9.]+)", f.message)
    need = number(r"raise geometry\.container_height to at least ([0-9.]+) m", f.message)
    assert 0.02 < ok < 0.04
    _, _, rep2 = check(lattice(ok))
    assert not [g for g in refusals(rep2, "initial") if g.unit == "J"]
    # 3 digits of an overlap near 0.025: up to 0.4% below the exact value, 1% in the energy (~ ov^2.5)
    assert 0.98 < rep2.estimates["initial_energy_over_lift"] <= 1.0
    text = edit(lattice(0.04), ("  wall_segments: 32\n", f"  wall_segments: 32\n  container_height: {need:.6g}\n"))
    _, _, rep3 = check(text)
    assert not [g for g in refusals(rep3, "initial") if g.unit == "J"]
    assert rep3.estimates["initial_energy_over_lift"] == pytest.approx(1.0, rel=2e-3)


def test_initial_release_speed_refused_and_the_fixes_are_enough():
    """Overlaps of 0.02 d (accepted by the energy check) release a mean speed of ~0.55 m/s, above
    a guard speed limit of 0.5 m/s (itself above v_char, 0.48 m/s). The fixes named: raise
    run.guard.max_speed above the release speed the message gives, or lower fill.initial_overlap
    (the release speed ~ overlap^5/4: half the overlap gives 0.42 of the speed)."""
    guard = ("  dt_fraction: 0.1\n", "  dt_fraction: 0.1\n  guard:\n    max_speed: 0.5\n")
    sc, lay, rep = check(edit(lattice(0.02), guard))
    (f,) = [g for g in refusals(rep, "initial") if g.unit == "m/s"]
    assert "lower fill.initial_overlap" in f.message and "raise run.guard.max_speed" in f.message
    v_rel = number(r"mean speed of ([0-9.]+) m/s", f.message)
    assert v_rel == pytest.approx(rep.estimates["release_speed"], rel=1e-2) and v_rel > 0.5 > rep.estimates["v_char"]
    _, _, rep2 = check(edit(lattice(0.02), ("  dt_fraction: 0.1\n", f"  dt_fraction: 0.1\n  guard:\n    max_speed: {v_rel * 1.01:.4g}\n")))
    assert not rep2.refusals
    _, _, rep3 = check(edit(lattice(0.01), guard))
    assert not rep3.refusals and rep3.estimates["release_speed"] == pytest.approx(0.42 * v_rel, rel=0.1)


def test_initial_release_time_step_refused_and_the_named_dt_is_enough():
    """The time step at the release speed of the initial overlaps: dt must stay below 0.2 x
    min(t_c(v_release), t_R). The Rayleigh time is the smaller one unless v exceeds
    1.15 sqrt(E / rho) (nu = 0.3: t_c / t_R ~ (E/rho)^0.1 v^-0.2), so no scene reaches this refusal
    before the overlap checks; the check itself is tested here with a TimeStep whose Rayleigh
    bound is lifted (t_R = inf), the contact-time part alone. A hand dt between the bound at
    v_char and the bound at the release speed is refused; the dt it names passes."""
    sc, lay, _ = check(lattice(0.02))
    ts = time_step(sc, lay.cloud_top)
    rep0 = stability.check_layout(sc, lay, ts)
    t_c_rel = rep0.estimates["release_contact_time"]
    assert t_c_rel < ts.contact_time  # faster impacts: shorter contacts
    hand = dataclasses.replace(ts, rayleigh_time=math.inf, by_hand=True, dt=0.2 * 0.5 * (t_c_rel + ts.contact_time))
    rep = stability.check_scene(sc, timestep=hand, fill_height=nominal_fill_height(sc, int(lay.free.sum())), layout=lay)
    (f,) = refusals(rep, "initial", "run.dt")
    dt_ok = number(r"give run\.dt <= ([0-9.e+-]+) s", f.message)
    assert dt_ok == pytest.approx(0.2 * t_c_rel, rel=1e-3)
    ok = dataclasses.replace(hand, dt=dt_ok)
    assert not refusals(stability.check_scene(sc, timestep=ok, fill_height=rep.estimates["fill_height"], layout=lay), "initial")
    # automatic dt: the fraction it names gives dt = fraction x t_c(v_char) = the bound
    frac = hand.dt / ts.contact_time
    auto = dataclasses.replace(hand, by_hand=False, fraction=frac)
    (g,) = refusals(stability.check_scene(sc, timestep=auto, fill_height=rep.estimates["fill_height"], layout=lay), "initial", "run.dt_fraction")
    frac_ok = number(r"lower run\.dt_fraction to ([0-9.e+-]+)", g.message)
    assert frac_ok * ts.contact_time == pytest.approx(0.2 * t_c_rel, rel=2e-3)


def test_couette_pressure_refused_and_the_named_modulus_is_enough():
    """P = 50 kPa on the tiny Couette cell's soft grains (E = 1 MPa): a contact carrying P d^2
    overlaps by ~0.25 d, more than half the guard's limit. The modulus the message names gives
    a quarter of the limit (overlap ~ E*^-2/3), which the preflight accepts."""
    text = edit(TINY_COUETTE, ("    pressure: 500.0\n", "    pressure: 50000.0\n"))
    sc = parse_scene(text, "x.yaml")
    with pytest.raises(SetupError) as exc:
        couette_preflight(sc)
    msg = str(exc.value)
    assert msg.startswith("geometry.couette.pressure:")
    e_need = number(r"to at least ([0-9.e+]+) Pa", msg)
    sc2 = parse_scene(edit(text, ("youngs_modulus: 1.0e6", f"youngs_modulus: {e_need:.6g}")), "x.yaml")
    couette_preflight(sc2)  # passes
    assert pressure_overlap(sc2) == pytest.approx(0.25 * sc2.run.guard.max_overlap, rel=2e-3)
    assert pressure_overlap(sc2) <= 0.25 * sc2.run.guard.max_overlap


def test_cloud_above_the_container_refused_and_the_named_height_is_enough():
    """A side wall of 0.02 m: the inserted cloud (at insert_packing_fraction 0.15 it rises to
    ~0.04 m) would stick out. The height the message names (cloud top + d_max) builds."""
    text = edit(TINY, ("  wall_segments: 32\n", "  wall_segments: 32\n  container_height: 0.02\n"))
    with pytest.raises(SetupError) as exc:
        layout(parse_scene(text, "x.yaml"))
    need = number(r"raise geometry\.container_height to at least ([0-9.]+) m", str(exc.value))
    top = number(r"the inserted cloud reaches z = ([0-9.]+) m", str(exc.value))
    assert need > top > 0.02
    lay = layout(parse_scene(edit(text, ("container_height: 0.02", f"container_height: {need:.6g}")), "x.yaml"))
    assert lay.cloud_top <= need


def test_guard_speed_refused_and_the_named_speed_is_enough():
    """run.guard.max_speed below the characteristic speed is refused; a limit above the v_char
    the message gives passes."""
    text = edit(TINY, ("  dt_fraction: 0.1\n", "  dt_fraction: 0.1\n  guard:\n    max_speed: 0.01\n"))
    _, _, rep = check(text)
    (f,) = refusals(rep, "guard")
    v = number(r"give run\.guard\.max_speed > ([0-9.]+) m/s", f.message)
    assert v == pytest.approx(rep.estimates["v_char"], rel=1e-2)
    _, _, rep2 = check(edit(TINY, ("  dt_fraction: 0.1\n", f"  dt_fraction: 0.1\n  guard:\n    max_speed: {v * 1.05:.4g}\n")))
    assert not rep2.refusals


def test_split_jam_refused_and_the_named_friction_is_enough():
    """mu = 1 on grains and walls (equal spheres): refused; the friction below tan(45 deg -
    theta/2) that the message names, on the grains only, passes."""
    both = ("  friction: 0.5\n  wall_friction: 0.5", "  friction: 1.0\n  wall_friction: 1.0")
    _, _, rep = check(edit(TINY, both))
    (f,) = refusals(rep, "jam")
    mu = number(r"give material\.friction or material\.wall_friction below ([0-9.]+)", f.message)
    _, _, rep2 = check(edit(TINY, ("  friction: 0.5\n  wall_friction: 0.5", f"  friction: {mu * 0.999:.4f}\n  wall_friction: 1.0")))
    assert not refusals(rep2, "jam")


def _suite():
    spec = importlib.util.spec_from_file_location("stress_suite", ROOT / "benchmarks" / "stress_suite.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_near_limit_overlap_scene_runs_stably(tmp_path):
    """The tiny cell on a lattice with overlaps of 0.02 d: 0.55 of the energy that lifts every
    grain over the side wall (accepted, near the refusal at 1). Run through the stress suite's
    criteria (no NaN, overlaps below run.guard.max_overlap at every step, kinetic energy below
    the release bound, no grain lost) for a short settle and drive."""
    text = edit(lattice(0.02), ("  settle_max_time: 0.06\n", "  settle_max_time: 0.03\n"),
                ("    time: 0.02\n", "    time: 0.005\n"), ("    every: 0.01\n", "    every: null\n"),
                ("  checkpoint_every: 0.02\n", "  checkpoint_every: null\n"))
    p = tmp_path / "near_limit.yaml"
    p.write_text(text)
    sc, lay, rep = check(text)
    assert not rep.refusals and 0.4 < rep.estimates["initial_energy_over_lift"] < 1.0
    rec = _suite().run_case(p, "cpu", tmp_path / "run")
    assert rec["outcome"] == "ran", rec.get("message")
    assert rec["criteria"] == {k: True for k in rec["criteria"]}, rec
    assert rec["passed"]
    assert rec["max_overlap_drive"] > 0 and rec["simulated_s"] > rec["settle_time_s"]  # it did reach the drive
    print({k: rec[k] for k in ("steps", "max_overlap_settle", "max_overlap_drive", "ke_max_over_NmgH", "wall_s")})
