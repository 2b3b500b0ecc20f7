"""Stability on stiff and extreme cases: the pre-run predictions of splitcell.stability against
the engine, the refusal messages, and (slow) the whole stress suite of scenes/stress/.

Fast tests build one or two spheres like tests/test_contact_physics.py and compare what the
kernels do with the formulas the checks use:

- the largest overlap of a head-on impact, elastic (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) and
  damped (x the factor of the dimensionless ODE), sphere-sphere and sphere-wall;
- the overlaps and elastic energy of an overlapped lattice fill (fill.initial_overlap);
- slow motion far from the origin (two-float positions) and the float32 check's limits;
- that each refusal names the key, the value, the limit and the fix, and that the fix it names
  is enough.

Tolerances: dt = t_c / 200, so the peak overlap is sampled within (pi/200)^2 / 2 ~ 1e-4 of its
value and symplectic Euler shifts it by O(dt / t_c) = 0.5 %; float32 positions of ~1e-3 m carry
~1e-10 m against peaks of ~1e-5 m. 1 % holds all of that.
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
import warp as wp

from splitcell import stability
from splitcell.cli import main
from splitcell.contact import alpha_for_restitution, effective_modulus, effective_shear_modulus, hertz_contact_time
from splitcell.geometry import Wall
from splitcell.model import Contacts, Material, ModelBuilder, State
from splitcell.runner import Runner
from splitcell.scene import load_scene, parse_scene
from splitcell.simulation import layout, time_step
from splitcell.solver import Stepper

wp.config.quiet = True
wp.init()

ROOT = Path(__file__).resolve().parents[1]
STRESS = ROOT / "scenes" / "stress"
TINY = ROOT / "tests" / "data" / "tiny.yaml"

YOUNG, YOUNG_WALL, POISSON, DENSITY = 1e7, 5e7, 0.3, 1000.0
E_STAR = effective_modulus(YOUNG, POISSON, YOUNG, POISSON)
E_STAR_WALL = effective_modulus(YOUNG, POISSON, YOUNG_WALL, POISSON)


def mass(r: float) -> float:
    return DENSITY * 4.0 / 3.0 * math.pi * r**3


def material(e: float) -> Material:
    return Material(
        density=DENSITY, e_star=E_STAR, g_star=effective_shear_modulus(YOUNG, POISSON, YOUNG, POISSON),
        e_star_wall=E_STAR_WALL, g_star_wall=effective_shear_modulus(YOUNG, POISSON, YOUNG_WALL, POISSON),
        alpha=alpha_for_restitution(e), friction=0.5, wall_friction=0.5,
    )


def peak_overlap(st, s, c, steps: int) -> float:
    """Largest overlap the kernels saw over `steps` steps, m."""
    peak = 0.0
    for _ in range(steps):
        st.step(s, c, 1)
        peak = max(peak, float(c.max_overlap.numpy().max()))
    return peak


def pair_peak(device, e: float, r1: float, r2: float, v: float) -> tuple[float, float, float, float]:
    """Head-on impact of two free spheres at relative speed v; (peak, m*, R*, alpha)."""
    m1, m2 = mass(r1), mass(r2)
    m_eff, r_eff = m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2)
    dt = hertz_contact_time(E_STAR, r_eff, m_eff, v) / 200
    b = ModelBuilder(material(e), gravity=(0.0, 0.0, 0.0))
    b.add_spheres([[-(r1 + 0.25 * v * dt), 0, 0]], r1)
    b.add_spheres([[r2 + 0.25 * v * dt, 0, 0]], r2)
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    s.v.assign(np.array([[v * m2 / (m1 + m2), 0, 0], [-v * m1 / (m1 + m2), 0, 0]], np.float32))
    st = Stepper(m, dt=dt, skin=0.2 * min(r1, r2))
    return peak_overlap(st, s, c, 400), m_eff, r_eff, m.material.alpha


@pytest.mark.parametrize("e", [1.0, 0.5])
def test_pair_collision_overlap(device, e):
    r1, r2, v = 1e-3, 1.6e-3, 0.8
    peak, m_eff, r_eff, alpha = pair_peak(device, e, r1, r2, v)
    want = stability.hertz_collision_overlap(m_eff, v, E_STAR, r_eff) * stability.damped_overlap_factor(alpha)
    assert peak == pytest.approx(want, rel=0.01)


def test_wall_collision_overlap(device):
    """Sphere on a flat wall: m* = m, R* = R, E* of grain and wall; damped (e = 0.5)."""
    r, v = 1e-3, 0.6
    mat = material(0.5)
    dt = hertz_contact_time(E_STAR_WALL, r, mass(r), v) / 200
    verts = np.array([[-5e-3, -5e-3, 0], [5e-3, -5e-3, 0], [5e-3, 5e-3, 0], [-5e-3, 5e-3, 0]], float)
    plane = trimesh.Trimesh(verts, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    b = ModelBuilder(mat, gravity=(0.0, 0.0, 0.0))
    b.add_spheres([[1.3e-3, -2.1e-3, r + 0.25 * v * dt]], r)
    b.add_wall(Wall("floor", plane))
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    s.v.assign(np.array([[0, 0, -v]], np.float32))
    peak = peak_overlap(Stepper(m, dt=dt, skin=0.2 * r), s, c, 400)
    want = stability.hertz_collision_overlap(mass(r), v, E_STAR_WALL, r) * stability.damped_overlap_factor(mat.alpha)
    assert peak == pytest.approx(want, rel=0.01)


def test_damped_factor_and_static_formula():
    assert stability.damped_overlap_factor(0.0) == 1.0
    f = [stability.damped_overlap_factor(alpha_for_restitution(e)) for e in (0.9, 0.7, 0.5, 0.3)]
    assert all(a > b for a, b in zip(f, f[1:])) and f[2] == pytest.approx(0.758, abs=1e-3)
    # the static overlap inverts the Hertz force; the stored energy is the force's integral
    from scipy.integrate import trapezoid

    from splitcell.contact import hertz_force

    d = stability.hertz_static_overlap(0.02, E_STAR, 5e-4)
    assert hertz_force(E_STAR, 5e-4, d) == pytest.approx(0.02, rel=1e-12)
    grid = np.linspace(0, d, 20001)
    work = trapezoid(hertz_force(E_STAR, 5e-4, grid), grid)
    assert stability.hertz_energy(E_STAR, 5e-4, d) == pytest.approx(work, rel=1e-6)


def _tiny(tmp_path, **replace) -> Path:
    text = TINY.read_text()
    for a, b in replace.items():
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "scene.yaml"
    p.write_text(text)
    return p


def test_initial_overlap_layout(tmp_path):
    """fill.initial_overlap 0.05: pair overlaps 0.05 d within the jitter (+-5 %, fill.py), and
    the stored energy equals a brute-force sum over all pairs."""
    p = _tiny(tmp_path, **{"  seed: 3\n": "  seed: 3\n  method: lattice\n  initial_overlap: 0.05\n",
                           "  width: 0.05\n": "  width: 0.0\n", "  distribution: uniform\n": ""})
    scene = load_scene(p)
    lay = layout(scene)
    ini = stability.initial_overlaps(scene, lay)
    assert ini["max_ratio"] == pytest.approx(0.05, rel=0.05 + 1e-3)
    x, r, free = lay.x, lay.radius, lay.free
    i, j = np.triu_indices(len(r), 1)
    keep = free[i] | free[j]
    i, j = i[keep], j[keep]
    delta = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
    hit = delta > 0
    e_star = effective_modulus(5e6, 0.3, 5e6, 0.3)
    want = np.sum(8 / 15 * e_star * np.sqrt(r[i] * r[j] / (r[i] + r[j]))[hit] * delta[hit] ** 2.5)
    assert ini["energy"] == pytest.approx(want, rel=1e-9)
    assert ini["pairs"] == int(hit.sum())
    # a cubic lattice: each interior grain overlaps 6 neighbours, so contacts ~ 3 per grain
    assert 2.0 < ini["pairs"] / int(free.sum()) < 3.0


def test_refusal_of_initial_overlap_names_key_value_limit_fix(tmp_path, capsys):
    scene = load_scene(STRESS / "h_overlap.yaml")
    out = tmp_path / "run"
    with pytest.raises(stability.StabilityError) as exc:
        Runner(scene, out, device="cpu", progress=False)
    msg = str(exc.value)
    assert msg.startswith("refused before the start")
    assert "fill.initial_overlap = 0.1" in msg and "run.guard.max_overlap = 0.1" in msg
    assert "give fill.initial_overlap <" in msg and "geometry.container_height" in msg
    assert not (out / "run.h5").exists()  # refused before anything ran
    # the fix it names is enough: the suggested overlap passes the energy check
    ok = float(re.search(r"give fill\.initial_overlap <= ([0-9.]+)", msg).group(1))
    assert 0.01 < ok < 0.05
    # validate --build reports the same, with exit status 2
    assert main(["validate", str(STRESS / "h_overlap.yaml"), "--build"]) == 2
    assert "fill.initial_overlap" in capsys.readouterr().err


def test_refusal_of_soft_collision_and_its_fix(tmp_path):
    """E = 2e4 Pa: grains landing on the pile overlap more than the guard allows. The modulus
    the message asks for brings the typical impact exactly to the limit (delta ~ E*^(-2/5))."""
    p = _tiny(tmp_path, **{"youngs_modulus: 5.0e6": "youngs_modulus: 2.0e4"})
    scene = load_scene(p)
    lay = layout(scene)
    rep = stability.check_layout(scene, lay, time_step(scene, lay.cloud_top))
    (f,) = [f for f in rep.refusals if f.check == "collision"]
    assert f.key == "material.youngs_modulus" and f.value > f.limit == 0.1
    e_need = float(re.search(r"youngs_modulus to at least ([0-9.e+]+) Pa", f.message).group(1))
    p2 = _tiny(tmp_path, **{"youngs_modulus: 5.0e6": f"youngs_modulus: {e_need * 1.001:.6g}"})
    s2 = load_scene(p2)
    rep2 = stability.check_layout(s2, lay, time_step(s2, lay.cloud_top))
    assert not [g for g in rep2.refusals if g.check == "collision"]
    assert rep2.estimates["collision_overlap_typical"] == pytest.approx(0.1, rel=2e-3)


def test_refusal_of_split_jam(tmp_path):
    """mu >= 1 on grains and walls with equal spheres: the jam at the split is refused."""
    scene = load_scene(STRESS / "j_mu1.yaml")
    assert stability.split_jam_friction(scene) == pytest.approx(1.0)
    lay = layout(scene)
    rep = stability.check_layout(scene, lay, time_step(scene, lay.cloud_top))
    (f,) = [f for f in rep.refusals if f.check == "jam"]
    assert f.key == "material.friction" and "below 1.000" in f.message and "disc_roughness: smooth" in f.message
    p = _tiny(tmp_path, **{"  friction: 0.5\n  wall_friction: 0.5": "  friction: 0.9\n  wall_friction: 1.0"})
    s2 = load_scene(p)
    lay2 = layout(s2)
    assert not [g for g in stability.check_layout(s2, lay2, time_step(s2, lay2.cloud_top)).refusals if g.check == "jam"]


def test_float32_check_and_slow_motion(device, tmp_path):
    """What the float32 check is about. A free sphere at x = 0.029 m (float32 spacing 1.86e-9 m)
    moving 0.4 or 1.3 spacings per step would not move at all, or move one spacing per step (23 %
    too slow), if x += v dt were rounded to float32; with the two-float positions
    (kernels/twofloat.py) it moves N v dt within N u (2 |v dt| + ulp / 2) (u = 2^-24: the
    roundings of v dt and of x_lo + v dt; tests/test_slow_motion.py derives it). So e_slow (rim:
    0.97 spacings per step) no longer warns; a drive whose rim step is below 10 spacings of the low
    part (2^-24 ulp(R_c)) still warns, below half of one it is refused."""
    x0, dt, steps = 0.029, 1e-5, 200
    ulp = stability.ulp32(x0)
    dt32 = float(np.float32(dt))
    for per_step in (0.4, 1.3):
        b = ModelBuilder(material(0.5), gravity=(0.0, 0.0, 0.0))
        b.add_spheres([[x0, 0.0, 0.0]], 1e-3)
        m = b.finalize(device)
        s, c = State(m), Contacts(m)
        s.v.assign(np.array([[per_step * ulp / dt, 0, 0]], np.float32))
        Stepper(m, dt=dt, skin=1e-4).step(s, c, steps)
        v_dt = float(s.v.numpy()[0, 0]) * dt32
        moved = float(s.positions()[0, 0]) - x0
        assert abs(moved - steps * v_dt) <= steps * 2.0**-24 * (2 * v_dt + 0.5 * ulp)
    text = (STRESS / "e_slow.yaml").read_text()
    scene = load_scene(STRESS / "e_slow.yaml")
    lay = layout(scene)
    rep = stability.check_layout(scene, lay, time_step(scene, lay.cloud_top))
    assert rep.estimates["rim_step_ulp"] < stability.ULP_WARN  # below 10 float32 spacings per step ...
    assert not [f for f in rep.findings if f.check == "float32" and f.key == "drive.omega"] and not rep.refusals  # ... resolved
    lo_steps = rep.estimates["rim_step_lo_ulp"]
    for factor, level in ((5.0 / lo_steps, stability.WARN), (0.25 / lo_steps, stability.REFUSE)):
        p = tmp_path / f"slow_{level}.yaml"
        omega = 0.0062 * factor
        assert "omega: 0.0062 " in text
        p.write_text(text.replace("omega: 0.0062 ", f"omega: {omega:.6e} "))
        sc = load_scene(p)
        rep = stability.check_layout(sc, lay, time_step(sc, lay.cloud_top))
        (f,) = [f for f in rep.findings if f.check == "float32" and f.key == "drive.omega"]
        assert f.level == level and "low part" in f.message and "drive.omega" in f.message


def test_project_scenes_are_not_refused():
    for path in (ROOT / "scenes" / "quick.yaml", ROOT / "scenes" / "rice_quick.yaml", TINY, ROOT / "tests" / "data" / "tiny_rice.yaml"):
        scene = load_scene(path)
        lay = layout(scene)
        rep = stability.check_layout(scene, lay, time_step(scene, lay.cloud_top))
        assert not rep.refusals, (path.name, rep.text())


def test_guard_speed_below_characteristic_is_refused(tmp_path):
    p = _tiny(tmp_path, **{"  dt_fraction: 0.1\n": "  dt_fraction: 0.1\n  guard:\n    max_speed: 0.01\n"})
    scene = load_scene(p)
    lay = layout(scene)
    rep = stability.check_layout(scene, lay, time_step(scene, lay.cloud_top))
    assert [f.key for f in rep.refusals] == ["run.guard.max_speed"]
    assert "give run.guard.max_speed >" in rep.refusals[0].message


def test_initial_overlap_needs_lattice_and_spheres():
    base = TINY.read_text()
    with pytest.raises(Exception, match="fill.initial_overlap = 0.05 needs fill.method: lattice"):
        parse_scene(base.replace("  seed: 3\n", "  seed: 3\n  initial_overlap: 0.05\n"))


# ---------------------------------------------------------------------------- the suite (slow)


def _suite():
    spec = importlib.util.spec_from_file_location("stress_suite", ROOT / "benchmarks" / "stress_suite.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


EXPECT_REFUSED = {"h_overlap": "fill.initial_overlap", "j_mu1": "material.friction"}


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(STRESS.glob("*.yaml")), ids=lambda p: p.stem)
def test_stress_case(path, tmp_path):
    """Each case runs stably (no NaN, overlap below run.guard.max_overlap at every step, kinetic
    energy below the bound, no grain lost) or is refused before the start with a message that
    names the key."""
    rec = _suite().run_case(path, "cpu", tmp_path / path.stem)
    if path.stem in EXPECT_REFUSED:
        assert rec["outcome"] == "refused", rec.get("message")
        assert rec["message"].startswith("refused before the start") and EXPECT_REFUSED[path.stem] in rec["message"]
        return
    assert rec["outcome"] == "ran", rec.get("message")
    assert rec["criteria"] == {k: True for k in rec["criteria"]}, rec
    assert rec["passed"]
