"""The tangential contact law in the stick regime, against theory (real Stepper and kernels).

1. A sphere resting under gravity on a flat wall, or on a glued sphere, given a small sideways
   speed: the contact sticks and the contact point oscillates on the Mindlin spring. With
   u the tangential displacement of the contact point, l the lever arm (the kernels' r - delta
   on a wall, r - delta/2 on a sphere), m the mass and I = 2/5 m r^2:
       m x'' = F,  I w' = l F (about the axis in the tangent plane),  F = -S_t u - eta_t u',
   so u'' + (eta_t/m_r) u' + (S_t/m_r) u = 0 with 1/m_r = 1/m + l^2/I (= 3.5/m at l = r):
   frequency w_0 = sqrt(S_t/m_r) (damped w_d = sqrt(w_0^2 - g^2)) and decay rate
   g = eta_t / (2 m_r), S_t = 8 G* sqrt(R* delta), eta_t = alpha sqrt(2/3 S_t m*).
2. A pair in contact carried round rigidly, or one sphere rolling round a fixed one (the contact
   point's relative velocity zero): the tangential spring turns with the normal and keeps its
   length (Cundall-Strack rotation), so the tangential force keeps its magnitude and its angle
   to the line of centres.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
import warp as wp

from physics_setup import DENSITY, E_STAR, E_STAR_WALL, G_STAR, G_STAR_WALL, GRAV, k_n, make_material
from splitcell.contact import alpha_for_restitution
from splitcell.geometry import Wall
from splitcell.model import KIND_STATIC, Contacts, ModelBuilder, State
from splitcell.solver import Stepper

wp.config.quiet = True
wp.init()

R = 1e-3  # sphere radius, m
E_REST = 0.7  # restitution (alpha 0.27: a few oscillations before the decay)
MU = 0.9


def mass(r):
    return DENSITY * 4.0 / 3.0 * math.pi * r**3


def plane_mesh(half=5e-3):
    v = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]])
    return trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=False)


def _zero_crossings(t, y):
    i = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


@pytest.mark.parametrize("support", ["wall", "glued sphere"])
def test_stuck_sphere_tangential_oscillation(device, support):
    """Frequency and decay of the stuck tangential oscillation against the formulas above.

    dt = T/400: symplectic Euler shifts the frequency by (w dt)^2 / 24 ~ 1e-5, and the explicit
    dashpot (the velocity of the step's start) the frequency and the decay by O(g dt / 2) ~ 2e-3
    (measured: +0.2% and +0.3%); the static overlap is resolved by float32 positions to ~1e-3 (delta ~ 2e-7 m
    against a spacing of 1e-10 m at 1 mm), so S_t to 5e-4. 0.5% on the frequency and 2% on the
    decay rate hold all of that (the decay is read from peaks sampled every dt: 1e-4 each).
    A wrong tangential stiffness, damping factor, lever arm or rotational coupling (the 3.5)
    moves one of them by more than 10%. The contact never leaves the stick regime (|F_t| stays
    below mu F_n / 3), so this is the spring, not the Coulomb cap."""
    m = mass(R)
    mat = make_material(E_REST, MU, MU)
    b = ModelBuilder(mat, gravity=(0.0, 0.0, -GRAV))
    if support == "wall":
        e_star, g_star, r_eff = E_STAR_WALL, G_STAR_WALL, R
        delta0 = (m * GRAV / k_n(e_star, r_eff)) ** (2.0 / 3.0)
        b.add_spheres(np.array([[0.0, 0.0, R - delta0]]), R)
        b.add_wall(Wall("floor", plane_mesh()))
    else:
        e_star, g_star, r_eff = E_STAR, G_STAR, 0.5 * R
        delta0 = (m * GRAV / k_n(e_star, r_eff)) ** (2.0 / 3.0)
        b.add_spheres(np.array([[0.0, 0.0, 2 * R - delta0]]), R)
        b.add_spheres(np.array([[0.0, 0.0, 0.0]]), R, kind=KIND_STATIC)
    model = b.finalize(device)
    s, c = State(model), Contacts(model)
    s_t0 = 8.0 * g_star * math.sqrt(r_eff * delta0)
    arm = R - delta0 if support == "wall" else R - 0.5 * delta0
    inv_mr = 1.0 / m + arm**2 / (0.4 * m * R**2)
    w0 = math.sqrt(s_t0 * inv_mr)
    dt = 2 * math.pi / w0 / 400
    st = Stepper(model, dt=dt, skin=0.1 * R)
    st.step(s, c, 200)  # the normal contact settles at the static overlap (float32 residue)
    z_rest = float(s.x.numpy()[0, 2])
    v_max = 0.3 * MU * m * GRAV * math.sqrt(inv_mr / s_t0)  # |F_t| peaks near S_t v0 / w0 < mu F_n / 3
    x = s.v.numpy().copy()
    x[0] = [v_max, 0.0, 0.0]
    s.v.assign(x)
    n = 6 * 400
    t = np.arange(n) * dt
    vc = np.zeros(n)
    ft = np.zeros(n)
    dz = np.zeros(n)
    for k in range(n):
        st.step(s, c, 1)
        v = s.v.numpy()[0].astype(np.float64)
        w = s.w.numpy()[0].astype(np.float64)
        vc[k] = v[0] - arm * w[1]  # contact point (at -arm e_z) velocity along x: v + w x (-arm e_z)
        ft[k] = float(s.force.numpy()[0, 0])
        dz[k] = float(s.x.numpy()[0, 2]) - z_rest
    fn = m * GRAV
    assert np.max(np.abs(ft)) < MU * fn / 3 and np.max(np.abs(ft)) > 0.05 * MU * fn  # stuck, yet loaded
    assert np.max(np.abs(dz)) < 0.01 * delta0  # the normal overlap stayed at its static value
    # theory with the settled overlap (delta from the float32 rest height)
    delta = (R if support == "wall" else 2 * R) - z_rest
    s_t = 8.0 * g_star * math.sqrt(r_eff * delta)
    eta_t = alpha_for_restitution(E_REST) * math.sqrt(2.0 / 3.0 * s_t * m)  # m* = m (wall, glued grain)
    w0 = math.sqrt(s_t * inv_mr)
    gam = 0.5 * eta_t * inv_mr
    wd = math.sqrt(w0**2 - gam**2)
    zc = _zero_crossings(t, vc)
    assert len(zc) >= 8
    wd_meas = math.pi / np.mean(np.diff(zc))
    assert wd_meas == pytest.approx(wd, rel=5e-3)
    # peaks of |v_c| between crossings decay as exp(-g t)
    pk_t, pk = [], []
    for a, b2 in zip(zc[:-1], zc[1:]):
        sel = (t > a) & (t < b2)
        j = np.argmax(np.abs(vc[sel]))
        pk_t.append(t[sel][j])
        pk.append(abs(vc[sel][j]))
    slope = np.polyfit(pk_t, np.log(pk), 1)[0]
    assert -slope == pytest.approx(gam, rel=0.02)
    print(f"{support}: w_d {wd_meas:.1f} vs {wd:.1f} rad/s, decay {-slope:.1f} vs {gam:.1f} 1/s")


def _spring_pair(device, dt):
    mat = make_material(0.5, 0.5, 0.5)
    b = ModelBuilder(mat, gravity=(0.0, 0.0, 0.0))
    d0 = 0.02 * R
    b.add_spheres(np.array([[-(R - 0.5 * d0), 0.0, 0.0], [R - 0.5 * d0, 0.0, 0.0]]), R)
    model = b.finalize(device)
    s, c = State(model), Contacts(model)
    st = Stepper(model, dt=dt, skin=0.2 * R)
    x0 = s.x.numpy().astype(np.float64).copy()
    # load the spring: sphere 1 spun about z with both centres held (contact point slides along y)
    for _ in range(100):
        s.x.assign(x0.astype(np.float32))
        s.v.zero_()
        s.w.assign(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 15.0]], np.float32))
        st.step(s, c, 1)
    return model, s, c, st, x0


def _tangential(f, n):
    return f - np.dot(f, n) * n


@pytest.mark.parametrize("motion", ["rigid", "rolling"])
def test_spring_turns_with_a_rolling_pair(device, motion):
    """After loading a tangential spring (a third of the Coulomb limit), the pair is carried a
    quarter turn about z in 200 steps, either rigidly (both centres and spins turn with Omega)
    or with sphere 0 fixed and sphere 1 rolling round it (spin Omega |x_1 - x_0| / l, l = r -
    delta/2, the kernels' lever arm): the contact point's relative velocity is zero, so the
    spring only turns. The tangential force on sphere 1 keeps its magnitude to 1e-4 (float32
    round-off of the force, ~1e-6 per step, over 200 steps) and its angle to the line of
    centres to 1e-3 rad. Without the rotation onto the new tangent plane the spring would keep
    its lab direction (force angle off by 90 deg at the end); projecting without keeping the
    length shrinks it by cos(Omega dt) per step, 0.6% over the quarter turn."""
    dt = 1e-6
    model, s, c, st, x0 = _spring_pair(device, dt)
    steps = 200
    om = 0.5 * math.pi / (steps * dt)  # rad/s
    centre = 0.5 * (x0[0] + x0[1]) if motion == "rigid" else x0[0]
    dist = np.linalg.norm(x0[1] - x0[0])
    arm = R - 0.5 * (2 * R - dist)
    mags, angs = [], []
    for k in range(steps + 1):
        phi = om * k * dt
        rot = np.array([[math.cos(phi), -math.sin(phi), 0.0], [math.sin(phi), math.cos(phi), 0.0], [0.0, 0.0, 1.0]])
        x = (x0 - centre) @ rot.T + centre
        ez = np.array([0.0, 0.0, om])
        v = np.cross(ez, x - centre)
        if motion == "rigid":
            w = np.array([ez, ez])
        else:
            v[0] = 0.0
            w = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, om * dist / arm]])
        s.x.assign(x.astype(np.float32))
        s.v.assign(v.astype(np.float32))
        s.w.assign(w.astype(np.float32))
        st.step(s, c, 1)
        f = s.force.numpy()[1].astype(np.float64)
        n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
        ftan = _tangential(f, n)
        mags.append(np.linalg.norm(ftan))
        e_t = np.cross(np.array([0.0, 0.0, 1.0]), n)  # the in-plane tangent that turns with the pair
        angs.append(math.atan2(np.dot(ftan, np.cross(n, e_t)), np.dot(ftan, e_t)))
    mags, angs = np.array(mags), np.array(angs)
    fn = np.dot(s.force.numpy()[1].astype(np.float64), n)
    assert 0.1 * 0.5 * fn < mags[0] < 0.9 * 0.5 * fn  # a loaded spring, below the Coulomb limit mu F_n
    np.testing.assert_allclose(mags, mags[0], rtol=1e-4)
    np.testing.assert_allclose(angs, angs[0], atol=1e-3)
