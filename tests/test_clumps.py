"""Elongated grains as rigid clumps of overlapping spheres: shapes, dynamics, contacts, fill.

1. mass properties of the union (volume, centre, principal moments) against a Monte Carlo
   estimate written here, for every shape generator and a non-axial custom clump;
2. torque-free rotation: an asymmetric clump spun near its unstable intermediate axis
   (tumbling) keeps L exactly and its energy without drift; a symmetric top precesses at the
   analytic rate |L| / I_t;
3. a rice grain (one member on the wall) and a cylinder (all 11 members on it) resting on a
   flat wall stay at rest and carry M g;
4. an off-centre frictional clump-clump collision conserves linear and angular momentum;
5. the random clump fill is isotropic and free of overlaps;
6. two parallel cylinders touch at many sphere pairs at once, each with its own spring; the
   members of one clump never touch each other;
7. a sphere-only scene never loads the clump kernel module (checked in a fresh interpreter).

Tolerances come from the statistics of the estimate (Monte Carlo standard errors), from the
discretisation (the splitting's O((omega dt)^2) error, dt << the contact time), or from float32
round-off, as stated at each assert.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import warp as wp
from scipy.spatial import cKDTree

from splitcell.contact import (
    hertz_contact_time,
    hertz_force,
)
from splitcell.fill import fill_cylinder_clumps
from splitcell.geometry import Wall
from splitcell.model import KIND_CLUMP, Contacts, Material, ModelBuilder, State
from splitcell.shapes import generate, make_template, order_tensor, rotate
from splitcell.solver import Stepper, kinetic_energy

from physics_setup import (  # noqa: E402  (shared with the other physics tests)
    DENSITY, E_STAR, E_STAR_WALL, G_STAR_WALL, GRAV, k_n, make_material,
)

wp.config.quiet = True
wp.init()

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------------- constants (SI)

D = 2e-3  # grain width d, m
EPS32 = float(np.finfo(np.float32).eps)  # 1.19e-7



# ---------------------------------------------------------------------------- helpers


def material(e: float = 0.5, mu: float = 0.5, mu_wall: float = 0.5) -> Material:
    return make_material(e, mu, mu_wall)


def setv(arr: wp.array, values) -> None:
    arr.assign(np.asarray(values, np.float32).reshape(-1, 3))


def f64(arr: wp.array) -> np.ndarray:
    return arr.numpy().astype(np.float64)


def quat_axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.concatenate([a * math.sin(0.5 * angle), [math.cos(0.5 * angle)]])


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions: the rotation q first, then p."""
    pv, pw = p[:3], p[3]
    qv, qw = q[:3], q[3]
    return np.concatenate([pw * qv + qw * pv + np.cross(pv, qv), [pw * qw - pv @ qv]])


def to_body(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v for unit quaternions q (N,4) x y z w."""
    qc = np.asarray(q, float).copy()
    qc[..., :3] *= -1.0
    return rotate(qc, v)


def plane_mesh(half: float, z: float = 0.0) -> trimesh.Trimesh:
    """A square of side 2 half at height z made of 2 triangles, normal +z."""
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=False)


def clump_system(device, mat, x, q, templates, template_id, walls=(), gravity=(0.0, 0.0, 0.0)):
    b = ModelBuilder(mat, gravity=gravity)
    b.add_clumps(x=x, q=q, templates=templates, template_id=template_id)
    for w in walls:
        b.add_wall(w)
    m = b.finalize(device)
    return m, State(m), Contacts(m)


def sync_members(m, s) -> None:
    """Member velocities from the clumps' V and omega = R (R^T L / I), as the clump kernel sets
    them at the end of every step: so that a contact in the very first step already sees the
    motion assigned to body_v / body_l (State starts the members at rest)."""
    c = m.host_clumps
    x = f64(s.x)
    bx = f64(s.body_x)[c["owner"]]
    q = f64(s.body_q)
    w = rotate(q, to_body(q, f64(s.body_l)) / c["inertia"])
    setv(s.body_w, w)
    setv(s.v, f64(s.body_v)[c["owner"]] + np.cross(w[c["owner"]], x - bx))
    setv(s.w, w[c["owner"]])


# ---------------------------------------------------------------------------- 1. mass properties


def monte_carlo_union(offsets, radii, rng, points: int = 3_000_000, batches: int = 30):
    """Volume, centre and inertia tensor (per unit density, about the centre) of a union of
    spheres from uniform random points in its bounding box, and their standard errors from
    the scatter of `batches` independent batches."""
    offsets = np.asarray(offsets, float)
    radii = np.asarray(radii, float)
    lo = (offsets - radii[:, None]).min(0)
    hi = (offsets + radii[:, None]).max(0)
    box = float(np.prod(hi - lo))
    m = points // batches
    vols, centres, tensors = [], [], []
    for _ in range(batches):
        p = lo + (hi - lo) * rng.random((m, 3))
        inside = np.zeros(m, bool)
        for o, r in zip(offsets, radii):
            inside |= np.einsum("ij,ij->i", p - o, p - o) <= r * r
        qin = p[inside]
        vol = box * len(qin) / m
        c = qin.mean(0)
        cov = (box / m) * (qin - c).T @ (qin - c)
        vols.append(vol)
        centres.append(c)
        tensors.append(np.trace(cov) * np.eye(3) - cov)
    vols, centres, tensors = np.array(vols), np.array(centres), np.array(tensors)
    se = lambda a: a.std(0, ddof=1) / math.sqrt(batches)  # noqa: E731
    return (vols.mean(), se(vols)), (centres.mean(0), se(centres)), (tensors.mean(0), se(tensors))


def _custom_l_shape():
    """Three overlapping spheres in an L (not on one axis): the voxel path of make_template."""
    r = 0.5 * D
    return np.array([[0.0, 0.0, 0.0], [1.5 * r, 0.0, 0.0], [0.0, 1.2 * r, 0.0]]), np.full(3, r)


SHAPES = [
    ("rice", 2.0),
    ("rice", 3.4),
    ("rice", 4.5),
    ("cylinder", 3.5),
    ("peg", 3.3),
    ("peg", 5.0),
    ("chain", 4.0),
    ("custom", None),
]


@pytest.mark.parametrize("shape,aspect", SHAPES, ids=[f"{s}-{a}" for s, a in SHAPES])
def test_union_mass_properties(shape, aspect):
    """Template volume, centre and principal moments vs. a Monte Carlo estimate (3e6 points).

    The Monte Carlo runs on the template's own body-frame member spheres, so it also checks that
    the template is centred at its centre of mass (MC centre ~ 0) and lies in its principal
    frame (MC tensor diagonal, body x the least moment). The spec asks for 1 %; the MC standard
    error is ~0.05 % for the volume and ~0.1 % for the moments, so 1 % is > 10 standard errors
    and a wrong union (e.g. the naive sum of spheres, > 5 % off) cannot pass."""
    rng = np.random.default_rng(11)
    if shape == "custom":
        offs_in, radii_in = _custom_l_shape()
        tpl = make_template(offs_in, radii_in)
        # the template is a rigid motion of the input spheres: all member distances kept
        din = np.linalg.norm(offs_in[:, None] - offs_in[None], axis=2)
        dt = np.linalg.norm(tpl.offsets[:, None] - tpl.offsets[None], axis=2)
        assert np.allclose(dt, din, rtol=0, atol=1e-12 * D)
    else:
        tpl = generate(shape, aspect, D, np.random.default_rng(3))[0]
        # generators put the members on the grain axis, body x
        assert np.all(tpl.offsets[:, 1:] == 0.0)
        # a chain's sphere count makes its length closest to L/d: within half a centre gap
        # (gaps are (1 - overlap) d <= 0.7 d); the other generators hit L exactly
        assert tpl.length == pytest.approx(aspect * D, abs=0.35 * D if shape == "chain" else 1e-9 * D)
    (vol, vol_se), (c, c_se), (tensor, t_se) = monte_carlo_union(tpl.offsets, tpl.radii, rng)
    i_mc = np.diag(tensor)
    i_se = np.diag(t_se)
    length = tpl.length
    e3 = lambda a: "[" + ", ".join(f"{x:+.1e}" for x in a) + "]"  # noqa: E731
    print(
        f"\n{shape} {aspect}: members {len(tpl.radii)}, V/V_MC - 1 = {tpl.volume / vol - 1:+.1e} "
        f"(SE {vol_se / vol:.1e}), I/I_MC - 1 = {e3(tpl.inertia / i_mc - 1)} (SE {e3(i_se / i_mc)}), "
        f"|c_MC|/L = {np.linalg.norm(c) / length:.1e} (SE {np.linalg.norm(c_se) / length:.1e}), "
        f"max off-diag / I_max {np.abs(tensor - np.diag(i_mc)).max() / i_mc.max():.1e}, "
        f"sum of spheres / V = {np.sum(4 / 3 * np.pi * tpl.radii**3) / tpl.volume:.3f}"
    )
    # the estimate is fine enough to judge 1 %: its standard errors are a small fraction of it
    assert vol_se / vol < 0.002 and np.all(i_se / i_mc < 0.002)
    assert tpl.volume == pytest.approx(vol, rel=0.01)
    for k in range(3):
        assert tpl.inertia[k] == pytest.approx(i_mc[k], rel=0.01), k
    if shape != "custom":
        # on one axis make_template integrates the solid of revolution with 2e5 nodes (error
        # ~1e-9): it must then agree with the MC within its statistics (5 SE: p ~ 6e-7)
        assert abs(tpl.volume - vol) < 5 * vol_se
        assert np.all(np.abs(tpl.inertia - i_mc) < 5 * i_se)
    # centred at the centre of mass: the MC centre of the body-frame members is 0 to within
    # 1 % of the grain length, and within 5 standard errors of the MC
    assert np.linalg.norm(c) < 0.01 * length
    assert np.all(np.abs(c) < 5 * c_se + 1e-12)
    # principal frame: the off-diagonal products of inertia vanish (a frame rotated by theta
    # would show theta (I_j - I_i)) to 1 % of the largest moment; body x has the least moment
    off = tensor - np.diag(i_mc)
    assert np.abs(off).max() < 0.01 * i_mc.max()
    assert tpl.inertia[0] <= tpl.inertia[1] <= tpl.inertia[2]
    assert i_mc[0] < min(i_mc[1], i_mc[2])
    if shape != "custom":
        # an axial grain is a solid of revolution: the two transverse moments are equal and
        # clearly larger than the axial one (the grain axis is unambiguous)
        assert tpl.inertia[1] == pytest.approx(tpl.inertia[2], rel=1e-12)
        assert tpl.inertia[0] < 0.5 * tpl.inertia[1]
    # the union matters: the naive sum of the members' volumes is > 5 % too large (overlaps)
    naive = float(np.sum(4.0 / 3.0 * math.pi * tpl.radii**3))
    assert naive > 1.05 * vol


# ---------------------------------------------------------------------------- 2. free rotation


def test_torque_free_tumbling_asymmetric_clump(device):
    """An L of three spheres (three distinct moments) spun about an axis 0.6 deg off the
    intermediate principal axis, the unstable one: it tumbles (the spin flips every few
    turns), the hardest case for an integrator. No contacts, no gravity, so T = 0 and:

    - L (world) is integrated as L += T dt with T = 0: it stays at its float32 value exactly
      (spec: relative drift < 1e-5 over 20,000 steps);
    - the energy 0.5 w.L of the split free rotation is not conserved exactly but its error is
      bounded, O((omega dt)^2) = (2 pi / 200)^2 ~ 1e-3 for dt = period / 200, with no
      secular drift (the method is symplectic): checked as max error < 1e-3 and as the mean
      error of the last tenth minus that of the first tenth < 1e-4, ~6 x the float32 random
      walk of 20,000 normalisations of q (sqrt(2e4) eps32 ~ 1.7e-5)."""
    tpl = make_template(*_custom_l_shape())
    m, s, c = clump_system(device, material(), [[1e-2, -2e-2, 3e-2]], [quat_axis_angle([1, 2, 3], 0.7)], [tpl], [0])
    inertia = m.host_clumps["inertia"][0]
    assert inertia[1] > 1.1 * inertia[0] and inertia[2] > 1.1 * inertia[1]  # three distinct moments
    w0 = 100.0  # rad/s about the intermediate axis
    l_body = np.array([0.01, 1.0, 0.003])
    l_body *= inertia[1] * w0 / np.linalg.norm(l_body)
    q0 = f64(s.body_q)
    l_world = np.asarray(rotate(q0, l_body[None])[0], np.float32)
    s.body_l.assign(l_world[None])
    l_world = l_world.astype(np.float64)  # the value the device holds
    e0 = 0.5 * float(np.sum(to_body(q0, l_world[None])[0] ** 2 / inertia.astype(np.float32).astype(np.float64)))
    period = 2 * math.pi / w0
    dt = period / 200
    # skin beyond the clump's size: no neighbour rebuilds (nothing to meet)
    st = Stepper(m, dt=dt, skin=5 * tpl.bounding_radius)
    n_steps, every = 20_000, 10
    energy = np.empty(n_steps // every)
    l_mid = np.empty(n_steps // every)
    for k in range(n_steps // every):
        st.step(s, c, every)
        w = f64(s.body_w)[0]
        lw = f64(s.body_l)[0]
        energy[k] = 0.5 * float(w @ lw)
        l_mid[k] = to_body(f64(s.body_q), lw[None])[0, 1]
    drift_l = np.linalg.norm(f64(s.body_l)[0] - l_world) / np.linalg.norm(l_world)
    err = energy / e0 - 1.0
    tenth = len(err) // 10
    secular = err[-tenth:].mean() - err[:tenth].mean()
    flips = int(np.sum(np.diff(np.sign(l_mid)) != 0))
    print(f"\ntumbling: L drift {drift_l:.1e}, energy max rel error {np.abs(err).max():.2e}, secular {secular:+.1e}, spin flips {flips}")
    # the host diagnostic sums the same 0.5 w.L (and M V^2 / 2, zero here)
    assert kinetic_energy(m, s) == pytest.approx(energy[-1], rel=1e-12)
    assert flips >= 4  # it really tumbles: the body-frame L along the middle axis changes sign
    assert drift_l < 1e-5
    assert np.abs(err).max() < 1e-3
    assert abs(secular) < 1e-4
    # the members follow the body: rigid, at their template offsets from the centre
    owner_x = f64(s.body_x)[0]
    arms = f64(s.x) - owner_x
    assert np.allclose(np.linalg.norm(arms, axis=1), np.linalg.norm(tpl.offsets, axis=1), rtol=1e-5)


def test_symmetric_top_precession(device):
    """A rice grain (I_1 < I_2 = I_3 = I_t) with L at 30 deg from its axis: torque-free, the
    axis a = R e_x precesses about the fixed L at exactly |L| / I_t (da/dt = w x a and the
    part of w along a does not move a), at constant angle to L. The splitting's error in a
    rate is relative O((omega dt)^2); with dt = 1/200 of the fastest period that is < 1e-3."""
    tpl = generate("rice", 3.4, D, None)[0]
    m, s, c = clump_system(device, material(), [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0, 1.0]], [tpl], [0])
    i1, it, it3 = m.host_clumps["inertia"][0]
    assert it == it3
    i1, it = float(np.float32(i1)), float(np.float32(it))
    omega_p = 100.0
    theta = math.radians(30.0)
    lmag = it * omega_p
    l_world = np.array([math.cos(theta), math.sin(theta), 0.0]) * lmag
    s.body_l.assign(l_world[None].astype(np.float32))
    l_world = f64(s.body_l)[0]
    lhat = l_world / np.linalg.norm(l_world)
    rate = np.linalg.norm(l_world) / it
    w_max = np.linalg.norm(l_world / it + l_world[0] * (1 / i1 - 1 / it) * np.array([1.0, 0, 0]))
    dt = 2 * math.pi / w_max / 200
    st = Stepper(m, dt=dt, skin=5 * tpl.bounding_radius)
    u = np.cross(lhat, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(lhat, u)
    n_out, every = 400, 10  # 4000 steps
    t = np.arange(1, n_out + 1) * every * dt
    phi = np.empty(n_out)
    cos_a = np.empty(n_out)
    for k in range(n_out):
        st.step(s, c, every)
        a = rotate(f64(s.body_q), np.array([[1.0, 0.0, 0.0]]))[0]
        phi[k] = math.atan2(a @ v, a @ u)
        cos_a[k] = a @ lhat
    phi = np.unwrap(phi)
    slope = np.polyfit(t, phi, 1)[0]
    print(f"\nprecession ({rate * t[-1] / (2 * math.pi):.1f} turns): rate {slope:.6f} vs |L|/I_t {rate:.6f} ({slope / rate - 1:+.1e}); (omega dt)^2 = {(w_max * dt) ** 2:.1e}; max |cos(a,L) - cos 30| {np.abs(cos_a - math.cos(theta)).max():.1e}")
    assert rate * t[-1] > 4 * math.pi  # a fit over more than two precession turns
    assert slope == pytest.approx(rate, rel=(w_max * dt) ** 2)
    # the cone angle is kept to the same order (O((omega dt)^2), ~1e-3 here)
    assert np.abs(cos_a - math.cos(theta)).max() < (w_max * dt) ** 2


# ---------------------------------------------------------------------------- 3. at rest on a wall


def rest_equilibrium(tpl, mass):
    """Height z of the axis above the wall at which the members' Hertz forces carry M g:
    sum_i 4/3 E*_w sqrt(r_i) (r_i - z)^(3/2) = M g (bisection, float64)."""
    r = tpl.radii

    def load(z):
        ov = np.maximum(r - z, 0.0)
        return float(np.sum(k_n(E_STAR_WALL, 1.0) * np.sqrt(r) * ov**1.5))

    lo, hi = r.max() - 1e-4, r.max()
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if load(mid) > mass * GRAV else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("shape,aspect,touching", [("rice", 3.4, 1), ("cylinder", 3.5, 11)])
def test_clump_rests_on_wall(device, shape, aspect, touching):
    """A grain lying on a 2-triangle static wall under gravity, released half its static
    overlap above equilibrium, e = 0.3, wall friction 0.5. A rice grain (L/d 3.4) rests on its
    central, widest member alone (the next ones are > 10 um up); a cylinder (L/d 3.5) on all
    11 of its equal members at once. Each contact is Hertzian with the member's radius, so the
    equilibrium axis height solves sum_i k_n(r_i) (r_i - z)^(3/2) = M g with the clump's mass M.
    dt is 1/100 of the fastest small-oscillation mode on the contacts (vertical, pitch, the two
    tangential stick modes, yaw); the run lasts 20 periods of the vertical mode, whose damping
    ratio (>= 0.36 at e = 0.3) leaves < 1e-19 of the transient."""
    tpl = generate(shape, aspect, D, None)[0]
    mass = DENSITY * tpl.volume
    i_x, i_t, _ = DENSITY * tpl.inertia
    z_eq = rest_equilibrium(tpl, mass)
    r = tpl.radii
    b = float(r.max())
    on = r > z_eq
    assert on.sum() == touching
    assert np.all(r[~on] < z_eq - 10 * (b - z_eq))  # the others stay well clear of the wall
    d_eq = r[on] - z_eq  # overlap of each touching member
    s_ax = tpl.offsets[on, 0]  # their axial positions
    k_lin = 1.5 * k_n(E_STAR_WALL, 1.0) * np.sqrt(r[on]) * np.sqrt(d_eq)  # dF/d(delta) per contact
    s_t = 8.0 * G_STAR_WALL * np.sqrt(r[on] * d_eq)
    modes = {
        "vertical": math.sqrt(k_lin.sum() / mass),
        "pitch": math.sqrt(np.sum(k_lin * s_ax**2) / i_t),
        "slide-roll y": math.sqrt(s_t.sum() * (1.0 / mass + b * b / i_x)),  # contact b below the axis
        "slide-pitch x": math.sqrt(s_t.sum() * (1.0 / mass + b * b / i_t)),
        "yaw": math.sqrt(np.sum(s_t * s_ax**2) / i_t),
    }
    dt = 2 * math.pi / max(modes.values()) / 100
    n = int(20 * 2 * math.pi / modes["vertical"] / dt)
    half = 1e-2
    x0 = np.array([0.5e-3, -4e-3, z_eq + 0.5 * d_eq.max()])  # all members over one face: y < x
    m, s, c = clump_system(
        device, material(0.3, mu_wall=0.5), [x0], [[0.0, 0.0, 0.0, 1.0]], [tpl], [0],
        walls=[Wall("floor", plane_mesh(half))], gravity=(0.0, 0.0, -GRAV),
    )
    st = Stepper(m, dt=dt, skin=0.2 * b)
    xs = f64(s.body_x)[0]
    qs = f64(s.body_q)[0]
    st.step(s, c, n)
    x = f64(s.body_x)[0]
    v = f64(s.body_v)[0]
    w = f64(s.body_w)[0]
    q = f64(s.body_q)[0]
    f = f64(s.force)
    fz = f[:, 2].sum()
    angle = 2 * math.asin(min(1.0, np.linalg.norm(quat_mul(q, qs * np.array([-1, -1, -1, 1]))[:3])))
    t_run = n * dt
    # float32 geometry tilts the wall normal by up to ~8 ulp(half) / b (the closest point is
    # interpolated in float32 over a mesh of size `half`); on a plane tilted by that much the
    # grain, free to roll about its axis like a sphere, gains at most tilt g t and moves
    # tilt g t^2 / 2 (nothing else pushes it sideways)
    tilt = 8 * float(np.spacing(np.float32(half))) / b
    v_h = tilt * GRAV * t_run
    # at the float32 floor the grain can hang still with |v_z| < ulp(z) / dt (such a step no
    # longer moves z) while the dashpots, eta = alpha sqrt(M k_n) delta^(1/4) each (m* = M for
    # every member contact), still act: the elastic load then differs from M g by up to
    # sum(eta) ulp(z) / dt, and the overlap by 2/3 of that, relative
    ulp_z = float(np.spacing(np.float32(x[2])))
    eta = material(0.3).alpha * np.sqrt(mass * k_n(E_STAR_WALL, 1.0) * np.sqrt(r[on])) * d_eq**0.25
    floor = 2.0 / 3.0 * eta.sum() * ulp_z / dt / (mass * GRAV)
    overlap = (r[on].astype(np.float32).astype(np.float64) - x[2]) / d_eq - 1  # per contact, on the device
    print(
        f"\nrest {shape}: {n} steps, {int(c.wall_count.numpy().sum())} wall contacts, overlap / d_eq - 1 = {overlap.max():+.1e} "
        f"(float32 floor {floor:.1e}), sum F_z / M g - 1 = {fz / (mass * GRAV) - 1:+.1e}, |v| {np.linalg.norm(v):.1e} m/s "
        f"(v_z dt / ulp(z) = {abs(v[2]) * dt / ulp_z:.2f}), |v_h| {np.linalg.norm(v[:2]):.1e} (bound {v_h:.1e}), |w| {np.linalg.norm(w):.1e} rad/s, "
        f"|dx_h| {np.linalg.norm(x[:2] - xs[:2]) / D:.1e} d, rotation {angle:.1e} rad"
    )
    assert np.array_equal(c.wall_count.numpy(), on.astype(np.int32))  # the predicted members touch
    assert fz == pytest.approx(mass * GRAV, rel=0.01)  # the clump carries M g (measured ~1e-7)
    assert np.all(np.abs(overlap) <= floor + 4 * ulp_z / d_eq.min())
    assert np.all(np.abs(f[:, :2].sum(0)) <= tilt * fz)
    # vertical at rest to float32 resolution: |v_z| dt below ulp(z) no longer moves z
    assert abs(v[2]) * dt < ulp_z
    assert np.linalg.norm(v[:2]) <= v_h
    ulp_x = float(np.spacing(np.float32(np.abs(x[:2]).max())))
    assert np.linalg.norm(x[:2] - xs[:2]) <= 0.5 * v_h * t_run + 2 * ulp_x
    assert np.linalg.norm(x[:2] - xs[:2]) < 1e-4 * D  # the spec's "tiny fraction of d"
    # rotation: rolling at v_h at most (w b = v), and the angle it turned through that way
    # (plus float32 round-off of the normalised quaternion)
    assert np.linalg.norm(w) <= v_h / b
    assert angle <= 0.5 * v_h * t_run / b + 4 * EPS32


# ---------------------------------------------------------------------------- 4. collision


def test_clump_collision_conserves_momentum(device):
    """Two spinning rice grains (L/d 3.4) at different orientations, off-centre impact,
    mu = 0.5, e = 0.5, gravity 0, a few grain lengths from the origin. Every member pair force
    is equal and opposite and acts at one point for both clumps, so P = sum M V and
    L = sum (M X x V + L_body) about the origin are conserved by the scheme up to float32
    round-off: ~eps32 of the exchanged impulse per step (a few hundred steps in contact) for
    P, and for L also the rounding of X (ulp(1e-2) / 1e-2 ~ 1e-7) each step: bounds 1e-5 and
    1e-4. dt is 1/100 of the shortest Hertz time any member pair can have here (tip members
    r = d/4, effective mass at a tip > M/12)."""
    tpl = generate("rice", 3.4, D, None)[0]
    mass = DENSITY * tpl.volume
    length = tpl.length
    off = np.array([8e-3, -5e-3, 6e-3])
    qa = quat_axis_angle([0, 0, 1], math.radians(20))
    qb = quat_mul(quat_axis_angle([1, 0, 0], math.radians(35)), quat_axis_angle([0, 0, 1], math.radians(95)))
    xa = off
    xb = off + np.array([0.5 * length + 0.5 * D + 0.2e-3, 0.3 * length, 0.15 * D])
    v0 = 0.5
    m, s, c = clump_system(device, material(0.5, mu=0.5), [xa, xb], [qa, qb], [tpl], [0, 0])
    setv(s.body_v, [[v0, 0.0, 0.0], [-0.2 * v0, 0.05, 0.0]])
    la = DENSITY * tpl.inertia * np.array([0.0, 20.0, 10.0])
    lb = DENSITY * tpl.inertia * np.array([40.0, -10.0, 0.0])
    setv(s.body_l, [rotate(qa[None], la[None])[0], rotate(qb[None], lb[None])[0]])
    sync_members(m, s)
    masses = m.host_clumps["mass"]
    n_a = len(tpl.radii)

    def momenta():
        x, v, l_b = f64(s.body_x), f64(s.body_v), f64(s.body_l)
        p = (masses[:, None] * v).sum(0)
        lt = (np.cross(x, masses[:, None] * v) + l_b).sum(0)
        return p, lt

    r_min = float(tpl.radii.min())
    dt = hertz_contact_time(E_STAR, 0.5 * r_min, mass / 12, 1.2 * v0) / 100
    st = Stepper(m, dt=dt, skin=0.2 * r_min)
    p0, l0 = momenta()
    v_start = f64(s.body_v)
    w_start = f64(s.body_w)
    dp = dl = 0.0
    in_contact = 0
    seen = False
    quiet = 0
    for _ in range(20_000):
        st.step(s, c, 1)
        p, lt = momenta()
        dp = max(dp, np.linalg.norm(p - p0) / np.linalg.norm(p0))
        dl = max(dl, np.linalg.norm(lt - l0) / np.linalg.norm(l0))
        pairs = int(c.pair_count.numpy()[:n_a].sum())
        if pairs:
            in_contact += 1
            seen = True
            quiet = 0
        elif seen:
            quiet += 1
            if quiet > 200:
                break
    dv = np.linalg.norm(f64(s.body_v) - v_start, axis=1) / np.linalg.norm(v_start, axis=1)
    dw = np.linalg.norm(f64(s.body_w) - w_start, axis=1) / np.linalg.norm(w_start, axis=1)
    print(f"\ncollision: {in_contact} steps in contact, |dV|/|V| {np.array2string(dv, precision=2)}, |dw|/|w| {np.array2string(dw, precision=2)}, P drift {dp:.1e}, L drift {dl:.1e}")
    assert seen and in_contact > 30 and quiet > 200  # a resolved collision, then apart
    assert np.all(dv > 0.1) and np.all(dw > 0.1)  # it changed both grains' motion
    assert dp < 1e-5
    assert dl < 1e-4


# ---------------------------------------------------------------------------- 5. random fill


def test_random_clump_fill_isotropic_and_clear():
    """1000 rice grains (L/d 3.4) by random sequential addition in a cylinder. For N isotropic
    axes the order tensor's entries scatter by ~0.45 / sqrt(N) = 0.014, so S of an isotropic
    set is 0.024 +- 0.009 (the null distribution is drawn below); the spec's bound 0.1 is far
    above that. The layer within L/2 of the walls is not isotropic (a grain next to a wall
    fits more often lying along it, so the walls bias the accepted orientations towards
    vertical/tangential, S ~ 0.15 there): the rest, the bulk, is tested against isotropy."""
    tpl = generate("rice", 3.4, D, None)[0]
    n = 1000
    radius, z_bottom = 0.02, 1e-3
    rng = np.random.default_rng(21)
    x, q, top = fill_cylinder_clumps([tpl], np.zeros(n, int), radius=radius, z_bottom=z_bottom, packing_fraction=0.2, rng=rng)
    assert x.shape == (n, 3) and q.shape == (n, 4)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    axes = rotate(q, np.tile([1.0, 0.0, 0.0], (n, 1)))
    _, s_fill, _, director = order_tensor(axes)

    def null_s(k: int) -> np.ndarray:
        """S of k isotropic axes (normalised Gaussian vectors, independent of the package), 400 draws."""
        g = np.random.default_rng(5).standard_normal((400, k, 3))
        return np.array([order_tensor(a)[1] for a in g])

    null = null_s(n)
    # grains whose centre is > L/2 from the side wall and the bottom: no wall constrains them
    bulk = (np.hypot(x[:, 0], x[:, 1]) < radius - 0.5 * tpl.length) & (x[:, 2] > z_bottom + 0.5 * tpl.length)
    s_bulk = order_tensor(axes[bulk])[1]
    null_bulk = null_s(int(bulk.sum()))
    print(
        f"\nfill: S = {s_fill:.3f} (director {np.round(director, 2)}), isotropic N = {n}: {null.mean():.3f} +- {null.std():.3f}; "
        f"bulk ({bulk.sum()}) S = {s_bulk:.3f}, isotropic {null_bulk.mean():.3f} +- {null_bulk.std():.3f}; "
        f"wall layer S = {order_tensor(axes[~bulk])[1]:.3f}; top {top:.4f} m"
    )
    assert s_fill < 0.1
    assert s_bulk < null_bulk.mean() + 5 * null_bulk.std()  # the bulk is isotropic (5 sd: p < 1e-6)
    # axes along both signs: a grain and its reverse are the same grain; the fill must not
    # prefer one sign either (mean axis ~ 1/sqrt(3N) per component, 5 sd bound)
    assert np.abs(axes.mean(0)).max() < 5 / math.sqrt(3 * n)
    # member spheres: none of two different grains overlap, none pierces the side or the bottom
    owner = np.repeat(np.arange(n), len(tpl.radii))
    p = x[owner] + rotate(q[owner], np.tile(tpl.offsets, (n, 1)))
    r = np.tile(tpl.radii, n)
    pairs = cKDTree(p).query_pairs(2 * r.max(), output_type="ndarray")
    other = owner[pairs[:, 0]] != owner[pairs[:, 1]]
    a, b = pairs[other, 0], pairs[other, 1]
    gap = np.linalg.norm(p[a] - p[b], axis=1) - r[a] - r[b]
    assert len(gap) > 0 and gap.min() >= 0.0
    assert np.all(np.hypot(p[:, 0], p[:, 1]) + r <= radius)
    assert np.all(p[:, 2] - r >= z_bottom)
    assert top == pytest.approx(float(np.max(p[:, 2] + r)), rel=1e-12)


# ---------------------------------------------------------------------------- 6. multi-contact


def test_parallel_cylinders_touch_at_many_pairs(device):
    """Two cylinders (L/d 3.5, 11 equal members at d/4 spacing) side by side along x, axes
    d - delta apart in y (delta = 0.01 d): each member faces its counterpart at overlap delta,
    while the next members sit at sqrt((d/4)^2 + (d - delta)^2) > d, apart. So there are 11
    sphere-sphere contacts between the clumps, each F = 4/3 E* sqrt(d/4) delta^(3/2) along y.
    Then B slides along x: each pair carries its own tangential spring."""
    tpl = generate("cylinder", 3.5, D, None)[0]
    nm = len(tpl.radii)
    assert nm == 11
    delta = 0.01 * D
    xa = np.array([1e-3, 2e-3, 3e-3])
    xb = xa + np.array([0.0, D - delta, 0.0])
    ident = [0.0, 0.0, 0.0, 1.0]
    m, s, c = clump_system(device, material(0.5, mu=0.5), [xa, xb], [ident, ident], [tpl], [0, 0])
    st = Stepper(m, dt=1e-8, skin=0.1 * D)
    st.step(s, c, 1)
    pc = c.pair_count.numpy()
    f = f64(s.force)
    x0 = m.host_x0.astype(np.float32).astype(np.float64)
    rr = m.host_radius.astype(np.float32).astype(np.float64)
    d_dev = rr[0] + rr[nm] - np.linalg.norm(x0[nm:] - x0[:nm], axis=1)  # overlaps on the device
    want = hertz_force(E_STAR, 0.5 * rr[0], d_dev)
    fa, fb = f[:nm].sum(0), f[nm:].sum(0)
    print(f"\nparallel: pairs {pc[:nm].sum()}, F_A {fa}, sum of Hertz {want.sum():.4e}")
    assert np.all(pc == 1) and pc[:nm].sum() == nm > 1  # one contact per member, 11 in all
    # along the line between the axes (-y on A), equal and opposite on B: float32 positions
    # (ulp ~ 2e-10 m) against the member spacing 5e-4 m leave ~1e-6 of F off the line
    assert -fa[1] == pytest.approx(want.sum(), rel=1e-4)  # F ~ delta^1.5: 1.5 ulp / delta ~ 3e-5
    assert fb[1] == pytest.approx(want.sum(), rel=1e-4)
    assert np.abs(fa[[0, 2]]).max() < 1e-5 * want.sum() and np.abs(fb[[0, 2]]).max() < 1e-5 * want.sum()
    # no net torque about A's centre: the forces are symmetric about it (11 arms +-k d/4)
    arms = x0[:nm] - xa.astype(np.float32)
    torque = np.cross(arms, f[:nm]).sum(0)
    assert np.linalg.norm(torque) < 1e-5 * want.sum() * tpl.length
    # each pair has its own contact slot and tangential spring: slide B along +x at 1 cm/s
    vs = 0.01
    setv(s.body_v, [[0.0, 0.0, 0.0], [vs, 0.0, 0.0]])
    s.body_l.zero_()
    sync_members(m, s)
    c.hist.zero_()
    n_steps = 20
    st.step(s, c, n_steps)
    cnt, idx, hist, live = c.table()
    hist = hist.astype(np.float64)
    springs = []
    for i in range(2 * nm):
        partner = i + nm if i < nm else i - nm
        slots = [k for k in range(cnt[i]) if idx[i, k] == partner]
        assert len(slots) == 1  # the facing member is in the list once
        assert live[i, slots[0]] == 1  # in contact: the spring is carried
        springs.append(hist[i, slots[0]])
        assert all(idx[i, k] >= nm if i < nm else idx[i, k] < nm for k in range(cnt[i]))
    springs = np.array(springs)
    # A's springs measure A relative to B: -x; B's are their exact negatives up to rounding; the
    # sliding speed drops a little while the springs load, so each spring lies between
    # v_end t and v0 t (velocities of B relative to A at the start and at the end)
    v_rel_end = f64(s.body_v)[1, 0] - f64(s.body_v)[0, 0]
    t = n_steps * st.dt
    assert np.all(springs[:nm, 0] < 0) and np.all(springs[nm:, 0] > 0)
    assert np.allclose(springs[:nm], -springs[nm:], rtol=1e-4, atol=0)
    assert np.all(-springs[:nm, 0] <= vs * t * (1 + 1e-5)) and np.all(-springs[:nm, 0] >= v_rel_end * t * (1 - 1e-5))
    # and the pairs are alike (same geometry, same motion): their springs agree to 1e-3
    assert np.ptp(springs[:nm, 0]) < 1e-3 * abs(springs[:nm, 0].mean())


def test_isolated_clump_counts_no_contacts(device):
    """A single cylinder clump: its 11 members overlap each other by 3/4 d, yet none is a
    neighbour or a contact of another (same body)."""
    tpl = generate("cylinder", 3.5, D, None)[0]
    m, s, c = clump_system(device, material(), [[0.0, 0.0, 0.0]], [quat_axis_angle([1, 1, 0], 0.4)], [tpl], [0])
    assert np.all(m.host_kind == KIND_CLUMP)
    st = Stepper(m, dt=1e-6, skin=0.1 * D)
    st.step(s, c, 3)
    assert np.all(c.count.numpy() == 0)
    assert np.all(c.pair_count.numpy() == 0)
    assert np.all(f64(s.force) == 0.0)
    assert np.all(f64(s.body_v) == 0.0) and np.all(f64(s.body_w) == 0.0)


# ---------------------------------------------------------------------------- 7. no clump kernel


_PROBE = r"""
import json, numpy as np, warp as wp
wp.config.quiet = True
wp.init()
from splitcell.scene import load_scene
from splitcell.simulation import Simulation
from splitcell.kernels.clumps import clump_step
mod = clump_step.module
# (a kernel factory: the plain variant has its own module, distinct from the periodic one)
def cpu_loaded():
    # Module.execs maps (device context, block_dim) -> ModuleExec; CPU execs are keyed by None
    return [str(k) for k in mod.execs if k[0] is None]
sim = Simulation(load_scene(SCENE), "cpu")
sim.stepper.step(sim.state, sim.contacts, 5)
out = {"sphere_steps": sim.state.step, "clumps": sim.model.clump_count, "after_spheres": cpu_loaded()}
from splitcell.model import ModelBuilder, State, Contacts
from splitcell.solver import Stepper, kinetic_energy
from splitcell.shapes import generate
b = ModelBuilder(sim.model.material, gravity=(0.0, 0.0, 0.0))
b.add_clumps(x=[[0, 0, 0.01]], q=[[0, 0, 0, 1]], templates=generate("rice", 3.4, 2e-3, None), template_id=[0])
m = b.finalize("cpu")
Stepper(m, dt=1e-6, skin=1e-4).step(State(m), Contacts(m), 2)
out["after_clumps"] = cpu_loaded()
print("PROBE" + json.dumps(out))
"""


def test_sphere_scene_never_loads_clump_module():
    """Run in a fresh interpreter, so no other test has loaded the module first: a sphere-only
    scene (tests/data/tiny.yaml) steps without loading splitcell.kernels.clumps on the CPU,
    and a clump system then does load it (so the probe can tell)."""
    code = "SCENE = " + repr(str(ROOT / "tests" / "data" / "tiny.yaml")) + "\n" + _PROBE
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-4000:]
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PROBE")][-1]
    out = json.loads(line[len("PROBE"):])
    print(f"\nprobe: {out}")
    assert out["clumps"] == 0 and out["sphere_steps"] == 5
    assert out["after_spheres"] == []
    assert out["after_clumps"] != []
