"""Issue 15: the isotropic preparation's compaction rotation (fill/preparation.compaction_rotation:
frozen | free), the stated isotropy bound (isotropy_tolerance) and the packing recorded after the
compaction and at the drive's start."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from splitcell.scene import SceneError, parse_scene

DATA = Path(__file__).resolve().parent / "data"


def _rice_text(prep: str = "") -> str:
    """tiny_rice.yaml (40 clumps) with an isotropic preparation block (+ `prep` lines) and a short compaction."""
    text = (DATA / "tiny_rice.yaml").read_text()
    text = text.replace("  insert_packing_fraction: 0.15\n  settle_max_time: 0.05\n", "")
    return text.replace("drive:\n", "preparation:\n  orientation: isotropic\n  compaction_time: 0.03\n  settle_max_time: 0.05\n"
                        "  rest: 0.0\n  ramp_angle: 0.0\n" + prep + "drive:\n")


def _problems(text: str) -> list[str]:
    with pytest.raises(SceneError) as info:
        parse_scene(text, "x.yaml")
    return info.value.problems


def test_compaction_rotation_validation_names_key_values_and_fix():
    sc = parse_scene(_rice_text(), "x.yaml")
    assert sc.fill.compaction_rotation == "frozen" and sc.fill.isotropy_tolerance == 0.1  # the defaults: unchanged protocol
    sc = parse_scene(_rice_text("  compaction_rotation: free\n  isotropy_tolerance: null\n"), "x.yaml")
    assert sc.fill.compaction_rotation == "free" and sc.fill.isotropy_tolerance is None
    (msg,) = _problems(_rice_text("  compaction_rotation: spinning\n"))
    assert "preparation.compaction_rotation" in msg and "'frozen'" in msg and "'free'" in msg
    poured = _rice_text("  compaction_rotation: free\n").replace("  orientation: isotropic\n  compaction_time: 0.03\n", "")
    (msg,) = _problems(poured)
    assert "compaction_rotation = 'free' applies to orientation: isotropic only" in msg
    clash = _rice_text("  compaction_rotation: free\n").replace("fill:\n", "fill:\n  compaction_rotation: frozen\n")
    (msg,) = _problems(clash)
    assert "fill.compaction_rotation = 'frozen' disagrees with preparation.compaction_rotation" in msg
    (msg,) = _problems(_rice_text("  isotropy_tolerance: -0.1\n"))
    assert "preparation.isotropy_tolerance" in msg and "greater than or equal to 0" in msg
    # the fill key alone (no preparation block) on a poured fill
    plain = (DATA / "tiny_rice.yaml").read_text().replace("fill:\n", "fill:\n  compaction_rotation: free\n")
    (msg,) = _problems(plain)
    assert "fill.compaction_rotation = 'free' (frozen or free) applies to fill.orientation: isotropic only" in msg


def _isotropic_order(axes: np.ndarray) -> dict:
    from splitcell.order import order_tensor_of_axes

    t, s, _, _ = order_tensor_of_axes(axes)
    return {"T": t.tolist(), "S": s, "lz2": float(np.mean(axes[:, 2] ** 2)), "clumps": len(axes)}


def test_isotropy_check_bound_against_analytic_orders():
    """Axes uniform on the sphere: T -> 0, within 0 + 3/sqrt(N) (an isotropic sample's S scatters
    by ~2 x 0.45/sqrt(N)). All axes flat, uniform in the plane: <l l> = diag(1/2, 1/2, 0), so
    T = diag(1/4, 1/4, -1/2) and the departure is exactly 1/2 (<l_z^2> - 1/3 = -1/3): refused at
    tolerance 0.1. All axes along z: T = diag(-1/2, -1/2, 1), departure 1."""
    from splitcell.simulation import SetupError, isotropy_check, refuse_anisotropic

    rng = np.random.default_rng(1)
    n = 4000
    g = rng.normal(size=(n, 3))
    iso = isotropy_check(_isotropic_order(g / np.linalg.norm(g, axis=1, keepdims=True)), 0.0)
    assert iso["bound"] == pytest.approx(3 / math.sqrt(n), rel=1e-15) and iso["within"] is True
    phi = rng.uniform(0, 2 * np.pi, n)
    flat = isotropy_check(_isotropic_order(np.c_[np.cos(phi), np.sin(phi), np.zeros(n)]), 0.1)
    assert flat["departure"] == pytest.approx(0.5, abs=6 * 0.45 / math.sqrt(n))
    assert flat["lz2_minus_third"] == pytest.approx(-1 / 3, abs=1e-15) and flat["within"] is False
    up = isotropy_check(_isotropic_order(np.tile([0.0, 0.0, 1.0], (50, 1))), 0.1)
    assert up["departure"] == pytest.approx(1.0, abs=1e-12) and up["within"] is False
    with pytest.raises(SetupError, match=r"not isotropic at the test.*fill.isotropy_tolerance = 0.1.*compaction_rotation: frozen"):
        refuse_anisotropic(flat, "at the test")
    free_pass = isotropy_check(_isotropic_order(np.tile([0.0, 0.0, 1.0], (50, 1))), None)
    assert free_pass["within"] is None and free_pass["bound"] is None
    refuse_anisotropic(free_pass, "recorded only")  # null tolerance: never refused


def _rotation_angles(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle between two orientations per clump, rad (unit quaternions, sign-blind)."""
    dot = np.abs(np.sum(q0 / np.linalg.norm(q0, axis=1, keepdims=True) * q1 / np.linalg.norm(q1, axis=1, keepdims=True), axis=1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


@pytest.mark.parametrize("rotation", ["frozen", "free"])
def test_compaction_rotation_frozen_stays_frozen_and_free_turns(rotation):
    """40 rice clumps compacted without friction for 0.03 s: frozen leaves every orientation the
    inserted one (float32 rounding of the quaternion only: < 1e-3 rad), free lets the clumps that
    landed turn (the largest turn well above that; contacts of rods on a floor and on each other
    torque them). The compacted bed's bulk packing is recorded on the drive start's definition."""
    from splitcell.frames import bulk_packing_fraction, field_layout
    from splitcell.simulation import Simulation

    sc = parse_scene(_rice_text(f"  compaction_rotation: {rotation}\n  isotropy_tolerance: null\n"), DATA / "x.yaml")
    sim = Simulation(sc, "cpu")
    q0 = sim.layout.bodies.q.copy()
    rec = sim.prepare()
    turn = _rotation_angles(q0, sim.layout.bodies.q)
    assert rec["rotation"] == rotation and rotation in rec["method"]
    if rotation == "frozen":
        assert turn.max() < 1e-3, turn.max()
        assert rec["compacted"]["lz2"] == pytest.approx(rec["inserted"]["lz2"], abs=1e-6)
    else:
        assert turn.max() > 0.05, turn.max()  # 3 degrees: 50 x the frozen bound
    d, r_c = sc.particles.diameter, 0.5 * sc.geometry.container_diameter
    dr, dz, nr, nz = field_layout(d, r_c, sim.fill_height)
    x, _ = sim.grains()
    want = bulk_packing_fraction(x, sim.grain_volumes(), d, r_c, nr, nz, dr, dz)
    assert rec["packing_fraction_bulk"]["value"] == want["value"]
    assert rec["isotropy"]["within"] is None and rec["isotropy"]["departure"] >= 0


def test_outside_the_bound_is_refused_after_compaction_and_at_the_drive_start(tmp_path, monkeypatch):
    """The wiring of the bound: with a check that reports the start outside (within False),
    Simulation.prepare refuses after the compaction, and the Runner at the drive's start (the
    compaction let through), each naming where and the key; the real check's rule is tested above."""
    import splitcell.runner as runner_mod
    import splitcell.simulation as sim_mod
    from splitcell.runner import Runner
    from splitcell.simulation import SetupError, Simulation

    real = sim_mod.isotropy_check

    def outside(order, tolerance):
        return {**real(order, tolerance), "within": False, "bound": 0.0}

    text = _rice_text().replace("    time: 0.02", "    time: 0.002").replace("    every: 0.01\n", "    every: null\n")
    sc = parse_scene(text, DATA / "x.yaml")
    monkeypatch.setattr(sim_mod, "isotropy_check", outside)
    with pytest.raises(SetupError, match="not isotropic after the isotropic compaction.*fill.isotropy_tolerance = 0.1"):
        Simulation(sc, "cpu").prepare()
    monkeypatch.setattr(sim_mod, "isotropy_check", real)
    monkeypatch.setattr(runner_mod, "isotropy_check", outside)
    with pytest.raises(SetupError, match=r"not isotropic at the drive's start \(after settling with friction\)"):
        Runner(sc, tmp_path / "run", device="cpu", progress=False).run()


def test_compaction_taps_validation_and_frozen_taps_keep_orientations():
    """fill/preparation.compaction_taps: isotropic only, an integer >= 0; with frozen rotation
    the taps move the clumps (the bed flies: each tap starts at v = sqrt(2 g A) upward, A =
    tap_height d) but do not turn them, and the record gives that speed and one mean height per tap."""
    from splitcell.simulation import Simulation

    poured = _rice_text("  compaction_taps: 2\n").replace("  orientation: isotropic\n  compaction_time: 0.03\n", "")
    (msg,) = _problems(poured)
    assert "preparation.compaction_taps = 2 applies to orientation: isotropic only" in msg
    (msg,) = _problems(_rice_text("  compaction_taps: -1\n"))
    assert "preparation.compaction_taps" in msg and "greater than or equal to 0" in msg
    (msg,) = _problems(_rice_text("  tap_height: 0\n"))
    assert "preparation.tap_height" in msg and "greater than 0" in msg
    sc = parse_scene(_rice_text("  compaction_taps: 2\n  tap_height: 0.25\n  isotropy_tolerance: null\n"), DATA / "x.yaml")
    sim = Simulation(sc, "cpu")
    q0 = sim.layout.bodies.q.copy()
    rec = sim.prepare()
    assert _rotation_angles(q0, sim.layout.bodies.q).max() < 1e-3
    taps = rec["taps"]
    assert taps["count"] == 2 and len(taps["mean_height_m"]) == 2
    assert taps["speed_m_s"] == pytest.approx(math.sqrt(2 * 9.81 * 0.25 * 0.004), rel=1e-12)
    assert taps["steps_per_tap"] == math.ceil(4 * taps["speed_m_s"] / 9.81 / sim.dt)


def test_compaction_dt_fraction_validation_mirrors_the_fill_key():
    """preparation/fill.compaction_dt_fraction (issue 19): default null (the run's dt), set through
    the preparation block onto fill like compaction_time (fill alone may give it; given in both
    places they must agree), bounded like run.dt_fraction (> 0, at most 0.2), isotropic only."""
    from splitcell.scene import scene_to_yaml

    assert parse_scene(_rice_text(), "x.yaml").fill.compaction_dt_fraction is None
    sc = parse_scene(_rice_text("  compaction_dt_fraction: 0.2\n"), "x.yaml")
    assert sc.fill.compaction_dt_fraction == 0.2 and sc.preparation.compaction_dt_fraction == 0.2
    assert parse_scene(scene_to_yaml(sc)) == sc  # the resolved scene, which lists both, reads back
    sc = parse_scene(_rice_text().replace("fill:\n", "fill:\n  compaction_dt_fraction: 0.15\n"), "x.yaml")
    assert sc.fill.compaction_dt_fraction == 0.15 and sc.preparation.compaction_dt_fraction is None
    clash = _rice_text("  compaction_dt_fraction: 0.2\n").replace("fill:\n", "fill:\n  compaction_dt_fraction: 0.15\n")
    (msg,) = _problems(clash)
    assert "fill.compaction_dt_fraction = 0.15 disagrees with preparation.compaction_dt_fraction" in msg
    (msg,) = _problems(_rice_text("  compaction_dt_fraction: 0.25\n"))
    assert "preparation.compaction_dt_fraction" in msg and "less than or equal to 0.2" in msg and "min(t_c, t_R)" in msg
    (msg,) = _problems(_rice_text("  compaction_dt_fraction: 0\n"))
    assert "preparation.compaction_dt_fraction" in msg and "greater than 0" in msg
    poured = _rice_text("  compaction_dt_fraction: 0.2\n").replace("  orientation: isotropic\n  compaction_time: 0.03\n", "")
    (msg,) = _problems(poured)
    assert "preparation.compaction_dt_fraction = 0.2 applies to orientation: isotropic only" in msg
    plain = (DATA / "tiny_rice.yaml").read_text().replace("fill:\n", "fill:\n  compaction_dt_fraction: 0.2\n")
    (msg,) = _problems(plain)
    assert "fill.compaction_dt_fraction = 0.2 applies to fill.orientation: isotropic only" in msg


def test_compaction_dt_fraction_sets_the_compaction_and_tap_step_only():
    """The compaction runs at dt = compaction_dt_fraction x min(t_c, t_R) (here t_R, the Rayleigh
    time pi r sqrt(rho / G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)), is the smaller), so its
    fixed length (compaction_time 0.03 s, before the cloud lands: it ends by time) takes
    round(0.03 s / dt) steps, half as many at 0.2 as at the run's 0.1; a tap steps
    ceil(4 v / g / dt). The default (null) leaves the compaction at the run's own dt, and in both
    cases the rebuilt Simulation, which settles and drives, keeps the run's dt."""
    from splitcell.simulation import Simulation

    recs, run_dt = {}, {}
    for f in (None, 0.2):
        prep = "  isotropy_tolerance: null\n  compaction_taps: 1\n" + (f"  compaction_dt_fraction: {f}\n" if f else "")
        sc = parse_scene(_rice_text(prep), DATA / "x.yaml")
        sim = Simulation(sc, "cpu", graphs=False)
        run_dt[f] = sim.dt
        recs[f] = sim.prepare()
        assert sim.dt == run_dt[f]  # the settling and the drive: the run's dt
    m, p = sc.material, sc.particles
    t_r = math.pi * 0.5 * p.diameter * math.sqrt(m.density / (m.youngs_modulus / (2 * (1 + m.poisson_ratio)))) / (
        0.1631 * m.poisson_ratio + 0.8766)
    assert sim.timestep.rayleigh_time < sim.timestep.contact_time  # so min(t_c, t_R) = t_R
    base, half = recs[None], recs[0.2]
    assert run_dt[None] == run_dt[0.2] == pytest.approx(0.1 * t_r, rel=1e-12)
    assert base["dt_s"] == run_dt[None] and base["dt_fraction"] == 0.1 and base["dt_source"] == "run.dt_fraction"
    assert half["dt_s"] == pytest.approx(0.2 * t_r, rel=1e-12) and half["dt_fraction"] == 0.2
    assert half["dt_source"] == "fill.compaction_dt_fraction"
    for rec in (base, half):
        assert not rec["settled"]
        taps = rec["taps"]
        n_tap = math.ceil(4 * taps["speed_m_s"] / 9.81 / rec["dt_s"])
        assert taps["steps_per_tap"] == n_tap
        assert rec["steps"] == round(0.03 / rec["dt_s"]) + n_tap
        assert rec["time_s"] == pytest.approx(rec["steps"] * rec["dt_s"], rel=1e-9)
    compaction = {k: r["steps"] - r["taps"]["steps_per_tap"] for k, r in recs.items()}
    assert abs(compaction[None] - 2 * compaction[0.2]) <= 1, compaction  # rounding of each count: at most 1/2 step


# Seed-to-seed spread of the compacted bed in tests/data/rice_iso_small.yaml (about 190 rice clumps, E 5 MPa),
# measured over fill seeds 1-16 at compaction_dt_fraction 0.1 (benchmarks/i19_compaction_dt.py --scene
# tests/data/rice_iso_small.yaml --compaction-only; docs/physics.md, Preparation): sample standard deviations.
SMALL_CELL_SEED_SD = {"phi_bulk": 0.0137, "mean_height_m": 0.147e-3}


def test_compaction_at_twice_the_dt_packs_the_same_bed():
    """The compacted bed (fill seed 1 of tests/data/rice_iso_small.yaml, compaction only, about 10 s
    on one core) at compaction_dt_fraction 0.2 against the run's 0.1: bulk packing fraction (the
    drive start's measure, frames.BULK_DEFINITION), mean clump height, <l_z^2>.

    The bound. The two compactions start from the same inserted cloud but part within steps (the
    dt differs), so if the outcome does not depend on dt their results are at most two independent
    draws of the seed-to-seed distribution: their difference has standard deviation at most
    sqrt(2) sigma_seed, with sigma_seed measured over 16 fill seeds (SMALL_CELL_SEED_SD). The test
    allows 3 sqrt(2) sigma_seed (a chance failure below 0.3% for a normal spread): 0.058 in the
    bulk packing, 0.62 mm in the mean height (the pairs' own difference scatters less, 0.12 mm:
    the shared cloud correlates them, so that bound is conservative). Over the 16 seeds the
    largest differences were 0.038 and 0.24 mm, and the mean differences -0.0024 +- 0.0046 and
    -0.010 +- 0.030 mm (docs/physics.md): this one-seed test catches a gross dependence (an
    unstable or overlapping compaction at the larger dt), the ensemble bounds a smaller one.
    Frozen rotation keeps <l_z^2> the inserted value at either dt (float32 rounding only)."""
    from splitcell.simulation import Simulation

    recs = {}
    for f in (0.1, 0.2):
        sc = parse_scene((DATA / "rice_iso_small.yaml").read_text(), DATA / "x.yaml",
                         overrides=[f"preparation.compaction_dt_fraction={f}"])
        recs[f] = Simulation(sc, "cpu", graphs=False).prepare()
    a, b = recs[0.1], recs[0.2]
    assert b["steps"] < 0.51 * a["steps"] and b["dt_fraction"] == 0.2
    for rec in (a, b):  # the cloud has landed and compacted: far below the inserted mean height
        assert rec["mean_height_m"]["compacted"] < 0.5 * rec["mean_height_m"]["inserted"]
    k = 3.0 * math.sqrt(2.0)
    d_phi = b["packing_fraction_bulk"]["value"] - a["packing_fraction_bulk"]["value"]
    assert abs(d_phi) <= k * SMALL_CELL_SEED_SD["phi_bulk"], d_phi
    d_h = b["mean_height_m"]["compacted"] - a["mean_height_m"]["compacted"]
    assert abs(d_h) <= k * SMALL_CELL_SEED_SD["mean_height_m"], d_h
    assert b["compacted"]["lz2"] == pytest.approx(a["compacted"]["lz2"], abs=1e-6)
    assert a["compacted"]["lz2"] == pytest.approx(a["inserted"]["lz2"], abs=1e-6)
