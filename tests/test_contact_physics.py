"""Contact physics of the engine against analytic theory.

Each test builds a tiny system (one or two spheres, at most one wall), runs the real Stepper and
kernels, and compares what comes out with a closed-form answer:

1. the Hertz force table (host `hertz_force` and the kernels, sphere-sphere and sphere-wall);
2. the restitution of head-on sphere-sphere impacts (equal and unequal spheres);
3. the contact duration (elastic: the Hertz time; damped: the calibrated ODE);
4. the restitution of head-on sphere-wall impacts;
5. the static overlap of a sphere resting on a wall under gravity;
6. sliding then rolling of a sphere launched along a wall (mu g, 5/7 v0, 2 v0 / (7 mu g));
7. the axial torque on the disc: zero without friction, -mu m g r0 for a sphere sliding on the
   turning disc, r x F for a glued grain pushed by a free one;
8. the Mindlin tangential spring below and at the Coulomb limit (and elastic unloading);
9. conservation of linear and angular momentum in an oblique frictional collision.

Tolerances come from the discretisation (dt = t_c / 100: first-order errors below 1 %) or from
float32 round-off (positions of ~1e-3 m carry ~1e-10 m of rounding), as stated at each assert.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
import warp as wp

from splitcell.contact import (
    contact_duration,
    hertz_contact_time,
    hertz_force,
)
from splitcell.geometry import Wall, disc_mesh
from splitcell.model import KIND_DISC, Contacts, Material, ModelBuilder, State
from splitcell.solver import DriveSchedule, Stepper

from physics_setup import (  # noqa: E402  (shared with the other physics tests)
    DENSITY, E_STAR, E_STAR_WALL, G_STAR, G_STAR_WALL, GRAV, k_n, make_material,
)

wp.config.quiet = True
wp.init()

# ---------------------------------------------------------------------------- constants (SI)

R0 = 1e-3  # reference radius, m


STEPS_PER_TC = 100  # dt = t_c / 100


# ---------------------------------------------------------------------------- helpers


def mass(r: float) -> float:
    return DENSITY * 4.0 / 3.0 * math.pi * r**3


def material(e: float = 0.5, mu: float = 0.7, mu_wall: float = 0.4) -> Material:
    return make_material(e, mu, mu_wall)


def f32(a) -> np.ndarray:
    """What the device stores (float32), back in float64 for the analytic side."""
    return np.asarray(a, np.float32).astype(np.float64)


def plane_mesh(half: float = 5e-3, z: float = 0.0) -> trimesh.Trimesh:
    """A square of side 2 half at height z made of 2 triangles, normal +z."""
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=False)


def static_overlap(r: float, e_star: float = E_STAR_WALL) -> float:
    """Overlap of a sphere resting on a flat wall: k_n delta^(3/2) = m g."""
    return (mass(r) * GRAV / k_n(e_star, r)) ** (2.0 / 3.0)


def setv(arr: wp.array, values) -> None:
    arr.assign(np.asarray(values, np.float32).reshape(-1, 3))


def system(device, mat, groups, walls=(), gravity=(0.0, 0.0, 0.0)):
    """groups: list of (positions, radius, kind). Returns model, state, contacts."""
    b = ModelBuilder(mat, gravity=gravity)
    for pos, r, kind in groups:
        b.add_spheres(pos, r, kind=kind)
    for w in walls:
        b.add_wall(w)
    m = b.finalize(device)
    return m, State(m), Contacts(m)


def run_until_separated(st, s, c, counter, max_steps):
    """Step until a contact that began has ended; returns the number of steps in contact.

    counter(c) reads the contact count of sphere 0 computed at the start of the last step, so a
    step counts as "in contact" when the overlap at its start is > 0."""
    n_in, seen = 0, False
    for _ in range(max_steps):
        st.step(s, c, 1)
        if counter(c) > 0:
            n_in += 1
            seen = True
        elif seen:
            return n_in
    raise AssertionError("the contact did not end within the step budget")


def pair_impact(device, e, r1, r2, v_rel=1.0):
    """Head-on impact in the centre-of-mass frame. Returns (restitution, duration, t_hertz, t_ode)."""
    m1, m2 = mass(r1), mass(r2)
    m_eff, r_eff = m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2)
    mat = material(e)
    t_c = hertz_contact_time(E_STAR, r_eff, m_eff, v_rel)
    dt = t_c / STEPS_PER_TC
    gap = 0.5 * v_rel * dt  # contact begins during the first step
    m, s, c = system(device, mat, [([[-(r1 + 0.5 * gap), 0, 0]], r1, 0), ([[r2 + 0.5 * gap, 0, 0]], r2, 0)])
    setv(s.v, [[v_rel * m2 / (m1 + m2), 0, 0], [-v_rel * m1 / (m1 + m2), 0, 0]])
    st = Stepper(m, dt=dt, skin=0.2 * min(r1, r2))
    n_in = run_until_separated(st, s, c, lambda c: int(c.pair_count.numpy()[0]), 4 * STEPS_PER_TC)
    v = s.v.numpy().astype(np.float64)
    e_meas = (v[1, 0] - v[0, 0]) / v_rel
    t_ode = contact_duration(E_STAR, r_eff, m_eff, v_rel, mat.alpha)
    return e_meas, n_in * dt, t_c, t_ode, dt


# ---------------------------------------------------------------------------- 1. Hertz force table


def test_host_hertz_force_formula():
    for r_eff in (5e-4, 2e-3 / 3, 1e-3):
        for frac in (0.001, 0.02, 0.1):
            d = frac * r_eff
            want = 4.0 / 3.0 * E_STAR * math.sqrt(r_eff) * d**1.5
            assert hertz_force(E_STAR, r_eff, d) == pytest.approx(want, rel=1e-12)
    # no cohesion: zero for separated bodies, elementwise on arrays too
    assert hertz_force(E_STAR, 5e-4, -1e-6) == 0.0
    arr = hertz_force(E_STAR, 5e-4, np.array([-1e-6, 0.0, 1e-5]))
    assert arr[0] == 0.0 and arr[1] == 0.0 and arr[2] == pytest.approx(hertz_force(E_STAR, 5e-4, 1e-5), rel=1e-12)


def test_kernel_hertz_force_table(device):
    """Static pairs (v = 0, so the dashpot is idle) at known overlaps; one step, read the force.

    The overlaps are delta / R* = 0.02 .. 0.1: the float32 overlap r1 + r2 - |x1 - x2| carries
    at most ~2 ulp(2 R) ~ 5e-10 m of rounding, i.e. < 7e-5 relative in F (x 1.5), inside 1e-4."""
    radii = [(1e-3, 1e-3), (1e-3, 2e-3), (2e-3, 2e-3), (0.8e-3, 1.5e-3)]
    fracs = [0.02, 0.05, 0.1]
    groups, cases = [], []
    for a, (r1, r2) in enumerate(radii):
        r_eff = r1 * r2 / (r1 + r2)
        for b, fr in enumerate(fracs):
            y = 0.02 * (len(fracs) * a + b)  # pairs far apart along y
            d = r1 + r2 - fr * r_eff
            groups += [([[0.0, y, 0.0]], r1, 0), ([[d, y, 0.0]], r2, 0)]
            cases.append((r1, r2))
    m, s, c = system(device, material(0.5), groups)
    st = Stepper(m, dt=1e-7, skin=1e-4)
    st.step(s, c, 1)
    f = s.force.numpy().astype(np.float64)
    x0 = f32(m.host_x0)
    rr = f32(m.host_radius)
    for k, (r1, r2) in enumerate(cases):
        i, j = 2 * k, 2 * k + 1
        delta = rr[i] + rr[j] - np.linalg.norm(x0[j] - x0[i])  # the overlap the device holds
        r_eff = rr[i] * rr[j] / (rr[i] + rr[j])
        want = 4.0 / 3.0 * E_STAR * math.sqrt(r_eff) * delta**1.5
        assert hertz_force(E_STAR, r_eff, delta) == pytest.approx(want, rel=1e-12)
        # sphere i is pushed to -x, sphere j to +x, equal and opposite
        assert -f[i, 0] == pytest.approx(want, rel=1e-4), (r1, r2, delta)
        assert f[j, 0] == pytest.approx(want, rel=1e-4), (r1, r2, delta)
        assert np.abs(f[i, 1:]).max() < 1e-6 * want and np.abs(f[j, 1:]).max() < 1e-6 * want


def test_kernel_hertz_force_wall(device):
    """Spheres at known overlaps on a static flat wall: F = 4/3 E*_wall sqrt(R) delta^(3/2)."""
    cases = [(1e-3, 0.02), (1e-3, 0.1), (2e-3, 0.05)]
    half = 0.02
    walls = [Wall("floor", plane_mesh(half=half))]
    groups = [([[0.01 * k - 0.011, 0.0037, r * (1 - fr)]], r, 0) for k, (r, fr) in enumerate(cases)]
    m, s, c = system(device, material(0.5), groups, walls)
    Stepper(m, dt=1e-7, skin=1e-4).step(s, c, 1)
    f = s.force.numpy().astype(np.float64)
    x0 = f32(m.host_x0)
    rr = f32(m.host_radius)
    for k in range(len(cases)):
        delta = rr[k] - x0[k, 2]
        want = hertz_force(E_STAR_WALL, rr[k], delta)
        assert f[k, 2] == pytest.approx(want, rel=1e-4)
        # the closest point is interpolated in float32 over a mesh of size `half`: its in-plane
        # rounding (a few ulp(half)) tilts the normal by ~ulp(half) / R
        tilt = 8 * float(np.spacing(np.float32(half))) / rr[k]
        assert np.abs(f[k, :2]).max() < tilt * want


# ---------------------------------------------------------------------------- 2-3. sphere-sphere impacts


@pytest.mark.parametrize("e", [0.3, 0.5, 0.7, 0.9])
def test_pair_restitution(device, e):
    """Measured e within 2 % (symplectic Euler at dt = t_c/100 misses by O(dt/t_c) < 1 %)."""
    e_meas, *_ = pair_impact(device, e, R0, R0)
    assert e_meas == pytest.approx(e, rel=0.02)


def test_pair_restitution_unequal(device):
    """Unequal radii (and masses 1 : 4.9): m* and R* enter the law, e must not move."""
    e_meas, dur, _, t_ode, dt = pair_impact(device, 0.6, R0, 1.7 * R0)
    assert e_meas == pytest.approx(0.6, rel=0.02)
    assert dur == pytest.approx(t_ode, rel=0.03)


def test_contact_time_elastic(device):
    """e = 1 (alpha = 0): the duration (steps with overlap > 0, +-1 step = 1 %) is the Hertz time;
    the elastic impact also returns e = 1 to O(dt^2)."""
    e_meas, dur, t_hertz, t_ode, dt = pair_impact(device, 1.0, R0, R0)
    assert dur == pytest.approx(t_hertz, rel=0.03)
    assert t_ode == pytest.approx(t_hertz, rel=1e-3)  # host ODE and closed form agree
    assert e_meas == pytest.approx(1.0, abs=1e-3)


def test_contact_time_damped(device):
    e_meas, dur, t_hertz, t_ode, dt = pair_impact(device, 0.5, R0, R0)
    assert dur == pytest.approx(t_ode, rel=0.03)
    assert t_ode > 1.05 * t_hertz  # the damped contact is measurably longer: the test can tell


# ---------------------------------------------------------------------------- 4. sphere-wall impact


@pytest.mark.parametrize("e", [0.3, 0.6, 0.9])
def test_wall_restitution(device, e):
    """Head-on impact on a static flat 2-triangle wall, m* = m, R* = R, E* = E*_wall."""
    v0 = 0.5
    mat = material(e)
    t_c = hertz_contact_time(E_STAR_WALL, R0, mass(R0), v0)
    dt = t_c / STEPS_PER_TC
    gap = 0.5 * v0 * dt
    # a point inside one face, away from the diagonal edge
    m, s, c = system(device, mat, [([[1.3e-3, -2.1e-3, R0 + gap]], R0, 0)], [Wall("floor", plane_mesh())])
    setv(s.v, [[0.0, 0.0, -v0]])
    st = Stepper(m, dt=dt, skin=0.2 * R0)
    n_in = run_until_separated(st, s, c, lambda c: int(c.wall_count.numpy()[0]), 4 * STEPS_PER_TC)
    v = s.v.numpy().astype(np.float64)[0]
    assert v[2] / v0 == pytest.approx(e, rel=0.02)
    # no tangential kick beyond float32 geometry: the normal tilts by up to ~8 ulp(half) / R
    # (as in the force table), so the impulse (1 + e) m v0 leaks at most that fraction sideways
    tilt = 8 * float(np.spacing(np.float32(5e-3))) / R0
    assert abs(v[0]) < (1 + e) * tilt * v0 and abs(v[1]) < (1 + e) * tilt * v0
    t_ode = contact_duration(E_STAR_WALL, R0, mass(R0), v0, mat.alpha)
    assert n_in * dt == pytest.approx(t_ode, rel=0.03)


# ---------------------------------------------------------------------------- 5. resting on a wall


def test_static_overlap_under_gravity(device):
    """A sphere released with half the static overlap settles at delta = (m g / k_n)^(2/3).

    dt is 1/100 of the small-oscillation period; e = 0.3 gives a damping ratio ~0.45, so after
    15 periods the transient is ~1e-18 of its start. float32 z (ulp ~1e-10 m) against
    delta ~3e-7 m bounds the error at ~1e-3."""
    d_eq = static_overlap(R0)
    omega = math.sqrt(1.5 * k_n(E_STAR_WALL, R0) * math.sqrt(d_eq) / mass(R0))
    period = 2 * math.pi / omega
    dt = period / 100
    m, s, c = system(
        device, material(0.3), [([[0.7e-3, 1.1e-3, R0 - 0.5 * d_eq]], R0, 0)], [Wall("floor", plane_mesh())],
        gravity=(0.0, 0.0, -GRAV),
    )
    st = Stepper(m, dt=dt, skin=0.2 * R0)
    st.step(s, c, 1500)
    z = float(s.x.numpy()[0, 2])
    delta = float(np.float32(R0)) - z
    assert delta == pytest.approx(d_eq, rel=0.01)
    assert float(s.force.numpy()[0, 2]) == pytest.approx(mass(R0) * GRAV, rel=0.01)
    # at rest to float32 resolution: a velocity with |v| dt below ulp(z) / 2 no longer moves z
    # (it is absorbed by rounding while the dashpot still reads it), so that is the floor
    assert abs(float(s.v.numpy()[0, 2])) * dt < float(np.spacing(np.float32(z)))


# ---------------------------------------------------------------------------- 6. sliding to rolling


def test_sliding_then_rolling(device):
    """Launched at v0 without spin: a = -mu g while sliding, w' = 5 mu g / (2 R), pure rolling
    at t = 2 v0 / (7 mu g) with v = 5/7 v0. dt is 1/100 of the tangential oscillation period."""
    mu, v0 = 0.4, 0.1
    d_eq = static_overlap(R0)
    s_t = 8.0 * G_STAR_WALL * math.sqrt(R0 * d_eq)
    omega_t = math.sqrt(s_t * 3.5 / mass(R0))  # stick mode: effective mass m / (1 + m R^2 / I)
    omega_n = math.sqrt(1.5 * k_n(E_STAR_WALL, R0) * math.sqrt(d_eq) / mass(R0))
    dt = 2 * math.pi / max(omega_t, omega_n) / 100
    t_roll = 2 * v0 / (7 * mu * GRAV)
    n = int(1.6 * t_roll / dt)
    m, s, c = system(
        device, material(0.3, mu=0.9, mu_wall=mu), [([[-3e-3, 2.5e-3, R0 - d_eq]], R0, 0)],
        [Wall("floor", plane_mesh())], gravity=(0.0, 0.0, -GRAV),
    )
    setv(s.v, [[v0, 0.0, 0.0]])
    st = Stepper(m, dt=dt, skin=0.2 * R0)
    t = np.arange(1, n + 1) * dt
    vx = np.empty(n)
    wy = np.empty(n)
    vz = np.empty(n)
    for k in range(n):
        st.step(s, c, 1)
        v = s.v.numpy()[0]
        vx[k], vz[k] = v[0], v[2]
        wy[k] = s.w.numpy()[0, 1]
    arm = R0 - d_eq  # lever arm of the wall contact: the contact point, R - delta below the centre
    slip = vx - arm * wy
    sliding = (t > 0.1 * t_roll) & (t < 0.9 * t_roll)
    decel = -np.polyfit(t[sliding], vx[sliding], 1)[0]
    spin_acc = np.polyfit(t[sliding], wy[sliding], 1)[0]
    assert decel == pytest.approx(mu * GRAV, rel=0.02)
    assert spin_acc == pytest.approx(2.5 * mu * GRAV * arm / R0**2, rel=0.02)
    k0 = int(np.argmax(slip <= 0.0))
    assert k0 > 0
    t_zero = t[k0 - 1] + dt * slip[k0 - 1] / (slip[k0 - 1] - slip[k0])
    assert t_zero == pytest.approx(t_roll, rel=0.02)
    rolling = t > 1.2 * t_roll
    assert vx[rolling].mean() == pytest.approx(5.0 / 7.0 * v0, rel=0.02)
    assert np.abs(slip[rolling]).max() < 0.02 * v0  # it keeps rolling (stick), it does not slide
    assert np.abs(vz).max() < 1e-3 * v0  # the normal contact stays at rest


# ---------------------------------------------------------------------------- 7. torque on the disc


def _disc_run(device, mu_wall, omega, r0=7e-3, phi=0.37):
    d_eq = static_overlap(R0)
    s_t = 8.0 * G_STAR_WALL * math.sqrt(R0 * d_eq)
    omega_t = math.sqrt(s_t * 3.5 / mass(R0))
    dt = 2 * math.pi / omega_t / 100
    pos = [r0 * math.cos(phi), r0 * math.sin(phi), R0 - d_eq]
    disc = Wall("disc", disc_mesh(0.02, 48), rotating=True)
    m, s, c = system(device, material(0.3, mu=0.9, mu_wall=mu_wall), [([pos], R0, 0)], [disc], (0.0, 0.0, -GRAV))
    st = Stepper(m, dt=dt, skin=0.2 * R0, drive=DriveSchedule(omega=omega, t_start=0.0))
    st.step(s, c, 1)  # at t = 0 the disc is still at rest
    st.disc_torque(c)
    return m, s, c, st, dt


def test_disc_torque_frictionless_is_zero(device):
    """Wall friction 0: the wall force is normal (vertical), no axial torque however the disc turns.
    The only horizontal force is float32 noise in the normal, ~1e-7 of m g."""
    omega, r0 = 20.0, 7e-3
    m, s, c, st, dt = _disc_run(device, 0.0, omega, r0)
    st.step(s, c, 400)
    tz = st.disc_torque(c)
    assert abs(tz) < 1e-5 * mass(R0) * GRAV * r0
    assert np.abs(s.v.numpy()[0, :2]).max() < 1e-6  # nothing drags the sphere along


def test_disc_torque_sliding_sphere(device):
    """A sphere at rest on the disc turning at Omega > 0 slides (slip Omega r0 decays at
    3.5 mu g, for 5.8 ms here); friction mu m g drives it along the surface velocity, so the
    disc feels -mu m g r0 (it is braked). Measured over the first 40 % of the sliding time."""
    mu, omega, r0, phi = 0.4, 0.1 / 7e-3, 7e-3, 0.37
    m, s, c, st, dt = _disc_run(device, mu, omega, r0, phi)
    t_slide = omega * r0 / (3.5 * mu * GRAV)
    n = int(0.4 * t_slide / dt)
    st.step(s, c, n)
    tz = st.disc_torque(c)
    assert tz == pytest.approx(-mu * mass(R0) * GRAV * r0, rel=0.02)
    # the sphere is pushed along the local surface velocity (+ tangential direction at phi)
    v = s.v.numpy().astype(np.float64)[0]
    tang = np.array([-math.sin(phi), math.cos(phi), 0.0])
    assert np.dot(v, tang) == pytest.approx(mu * GRAV * n * dt, rel=0.02)


@pytest.mark.parametrize("direction", [(0.0, 1.0, 0.0), (0.6, -0.48, 0.64)])
def test_disc_torque_glued_grain(device, direction):
    """A free grain at known overlap presses on a grain glued to the disc (drive off, gravity 0):
    the disc feels tau_z = (x_c x F)_z with F = -k_n delta^(3/2) u on the glued grain and
    x_c = p + (R - delta/2) u, so tau_z = -F (p_x u_y - p_y u_x). For u = +y: -F r0."""
    u = np.asarray(direction, float)
    u /= np.linalg.norm(u)
    p = np.array([6e-3, 0.0, 4e-3])
    delta0 = 0.05 * 0.5 * R0
    q = p + (2 * R0 - delta0) * u
    disc = Wall("disc", disc_mesh(0.02, 48), rotating=True)
    m, s, c = system(device, material(0.5), [([p], R0, KIND_DISC), ([q], R0, 0)], [disc])
    st = Stepper(m, dt=1e-7, skin=1e-4)  # DriveSchedule(0.0): the disc does not turn
    st.step(s, c, 1)
    tz = st.disc_torque(c)
    x0 = f32(m.host_x0)
    rr = f32(m.host_radius)
    delta = rr[0] + rr[1] - np.linalg.norm(x0[1] - x0[0])
    uu = (x0[1] - x0[0]) / np.linalg.norm(x0[1] - x0[0])
    fmag = hertz_force(E_STAR, 0.5 * rr[0], delta)
    want = -fmag * (x0[0, 0] * uu[1] - x0[0, 1] * uu[0])
    assert tz == pytest.approx(want, rel=1e-4)
    if direction == (0.0, 1.0, 0.0):
        assert want == pytest.approx(-fmag * p[0], rel=1e-6)


# ---------------------------------------------------------------------------- 8. tangential spring


def test_tangential_spring_mindlin_and_coulomb(device):
    """A static pair at overlap delta; sphere 0 is spun about z with its centre held, so the
    contact point slides by u = N dt w (R - delta/2) along y without changing the normal.
    Below the limit u* = mu F_n / S_t: F_t = -S_t u, S_t = 8 G* sqrt(R* delta) (1e-3).
    Beyond it: |F_t| = mu F_n and the spring holds u*; unloading by u*/2 is elastic again."""
    mu = 0.5
    r_eff = 0.5 * R0
    d0 = 0.02 * r_eff
    m, s, c = system(device, material(0.5, mu=mu), [([[0.0, 0.0, 0.0]], R0, 0), ([[2 * R0 - d0, 0.0, 0.0]], R0, 0)])
    x0 = f32(m.host_x0)
    rr = f32(m.host_radius)
    delta = rr[0] + rr[1] - (x0[1, 0] - x0[0, 0])
    fn = hertz_force(E_STAR, r_eff, delta)
    s_t = 8.0 * G_STAR * math.sqrt(r_eff * delta)
    u_star = mu * fn / s_t
    arm = rr[0] - 0.5 * delta
    dt = 1e-5
    v_load = 2e-3  # slow: the dashpot alpha sqrt(2/3 S_t m*) v adds ~1 % of mu F_n while loading
    w_load = v_load / arm
    st = Stepper(m, dt=dt, skin=1e-4)
    x_fixed = s.x.numpy().copy()
    u_now = 0.0

    def load(u_target, sign=1.0):
        nonlocal u_now
        nsteps = int(round(abs(u_target - u_now) / (v_load * dt)))
        for _ in range(nsteps):
            s.x.assign(x_fixed)
            s.v.zero_()
            setv(s.w, [[0.0, 0.0, sign * w_load], [0.0, 0.0, 0.0]])
            st.step(s, c, 1)
        u_now += sign * nsteps * v_load * dt
        # one step at rest: the spring force alone (no dashpot), no further displacement
        s.x.assign(x_fixed)
        s.v.zero_()
        s.w.zero_()
        st.step(s, c, 1)
        return s.force.numpy().astype(np.float64)

    for frac in (0.3, 0.6, 0.9):
        f = load(frac * u_star)
        assert -f[0, 1] == pytest.approx(s_t * u_now, rel=1e-3), frac
        assert f[1, 1] == pytest.approx(s_t * u_now, rel=1e-3), frac
        assert -f[0, 0] == pytest.approx(fn, rel=1e-4)  # the normal force is untouched
    for frac in (1.5, 3.0):
        f = load(frac * u_star)
        assert -f[0, 1] == pytest.approx(mu * fn, rel=1e-3), frac
        assert f[1, 1] == pytest.approx(mu * fn, rel=1e-3), frac
    # unload by ~u*/2: the spring was rescaled to u*, so the force drops elastically from mu F_n
    u_cap = u_now
    f = load(u_cap - 0.5 * u_star, sign=-1.0)
    want = mu * fn - s_t * (u_cap - u_now)
    assert want == pytest.approx(0.5 * mu * fn, rel=0.02)  # (whole steps: u_now is ~u*/2)
    assert -f[0, 1] == pytest.approx(want, rel=1e-3)
    assert f[1, 1] == pytest.approx(want, rel=1e-3)


# ---------------------------------------------------------------------------- 9. momentum


def test_oblique_collision_conserves_momentum(device):
    """Unequal spheres, oblique impact (impact parameter 1.2 mm, out of plane 0.4 mm), both
    spinning, mu = 0.5, e = 0.7. Forces are equal and opposite and act at one contact point,
    so P and L about the origin (r x m v + 2/5 m r^2 w) are conserved by symplectic Euler up to
    float32 round-off (~1e-7 per step)."""
    r1, r2 = R0, 1.5 * R0
    v0 = 0.5
    mat = material(0.7, mu=0.5)
    m_eff = mass(r1) * mass(r2) / (mass(r1) + mass(r2))
    t_c = hertz_contact_time(E_STAR, r1 * r2 / (r1 + r2), m_eff, v0)
    dt = t_c / STEPS_PER_TC
    off = np.array([2e-3, -1e-3, 1e-3])  # the origin sits a few radii from the collision
    gap = 1e-5
    b_y, b_z = 1.2e-3, 0.4e-3
    dx = math.sqrt((r1 + r2 + gap) ** 2 - b_y**2 - b_z**2)
    xa, xb = off, off + np.array([dx, b_y, b_z])
    m, s, c = system(device, mat, [([xa], r1, 0), ([xb], r2, 0)])
    setv(s.v, [[v0, 0.0, 0.0], [-0.1, 0.05, 0.0]])
    setv(s.w, [[0.0, 0.0, 30.0], [10.0, -20.0, 5.0]])
    masses = np.array([mass(r1), mass(r2)])
    inertia = 0.4 * masses * np.array([r1, r2]) ** 2

    def momenta():
        x = s.x.numpy().astype(np.float64)
        v = s.v.numpy().astype(np.float64)
        w = s.w.numpy().astype(np.float64)
        p = (masses[:, None] * v).sum(0)
        l = (np.cross(x, masses[:, None] * v) + inertia[:, None] * w).sum(0)
        return p, l

    p0, l0 = momenta()
    w0 = s.w.numpy().astype(np.float64)
    st = Stepper(m, dt=dt, skin=0.2 * r1)
    dp, dl, n_in, seen = 0.0, 0.0, 0, False
    for _ in range(6 * STEPS_PER_TC):
        st.step(s, c, 1)
        p, l = momenta()
        dp = max(dp, np.linalg.norm(p - p0) / np.linalg.norm(p0))
        dl = max(dl, np.linalg.norm(l - l0) / np.linalg.norm(l0))
        if int(c.pair_count.numpy()[0]):
            n_in += 1
            seen = True
        elif seen:
            break
    assert seen and n_in > 20  # a resolved collision took place
    w1 = s.w.numpy().astype(np.float64)
    # friction acted: the spin angular momentum exchanged is > 1 % of |L|, i.e. 100 x the
    # tolerance below, so a misplaced lever arm or a lost torque could not hide
    assert np.linalg.norm(inertia[0] * (w1[0] - w0[0])) > 0.01 * np.linalg.norm(l0)
    assert dp < 1e-5
    assert dl < 1e-4
