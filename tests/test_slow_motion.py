"""Slow grains far from the origin advance at their speed (issue 16: two-float positions).

A float32 coordinate near |x| = 0.14 m is spaced ulp = 1.49e-8 m; at dt = 9 us a grain slower
than ulp / (2 dt) = 0.8 mm/s would never move if x += v dt were rounded to float32 each step.
The state keeps x (float32, what the contact kernels read) and x_lo (the remainder), updated by
an exact TwoSum (kernels/twofloat.py). Bounds used below (u = 2^-24, float32 round-off):

- each step rounds v dt once (at most u |v dt|) and lo + v dt once (at most u (ulp(x)/2 + |v dt|));
  the carry into x is exact. After N steps the displacement differs from N v dt by at most
  N u (2 |v dt| + ulp(x) / 2), relative: u (2 + ulp(x) / (2 |v dt|)), 5e-6 at 1e-5 m/s: far
  inside the 0.1% the issue asks, which is asserted as well;
- glued grains are placed each step from the disc pose: cos and sin of the angle computed in
  float64 on the host, rounded once to float32. Each xy component of R r is then within
  (3 sqrt(2) + 1) u |r_xy| of the exact rotation (the rounding of r, of cos and sin, of the two
  products and of their sum), however many turns the disc has made: nothing accumulates.

Every test runs on the CPU and, where a GPU is present, on cuda:0 (tests/conftest.py): the bounds
are round-off bounds, which a fused multiply-add only tightens. The control emulates the old
float32 update in numpy and shows it fails the 0.1% at the slow
speeds, so the test can tell the two schemes apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from splitcell.model import KIND_DISC, Contacts, ModelBuilder, State
from splitcell.shapes import generate
from splitcell.solver import DriveSchedule, Stepper

from physics_setup import make_material

wp.config.quiet = True
wp.init()

U = 2.0**-24  # float32 unit round-off
DT = 9e-6  # s, about the paper cell's step
STEPS = 16384
SPEEDS = np.logspace(-5, -2, 7)  # m/s
R = 1e-3  # sphere radius, m


def ulp32(x) -> np.ndarray:
    return np.spacing(np.abs(np.asarray(x, np.float32))).astype(np.float64)


def directions(n: int) -> np.ndarray:
    rng = np.random.default_rng(16)
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def far_positions(n: int) -> np.ndarray:
    """n points with every coordinate of magnitude 0.13 to 0.15 m (float32 spacing 1.49e-8 m),
    both signs, one grain per octant (n <= 8: far apart)."""
    rng = np.random.default_rng(7)
    base = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return base[np.arange(n) % 8] * 0.14 + rng.uniform(-0.005, 0.005, (n, 3))


def displacement_bound(v_dt: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Relative bound of the module docstring per grain, plus u for the rounding of v and dt."""
    return U * (3.0 + ulp32(x).max(axis=1) / (2.0 * v_dt))


def assert_advanced(pos: np.ndarray, x0: np.ndarray, v_now: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Grains given velocities `vel` and no force moved STEPS v dt from x0 (positions `pos`, float64)
    within the round-off bound displacement_bound and within the issue's 0.1%; their velocities
    are untouched. Returns the float32 velocities as float64."""
    v32 = v_now.astype(np.float64)
    np.testing.assert_array_equal(v32, vel.astype(np.float32))  # nothing touched them
    dt32 = float(np.float32(DT))
    want = STEPS * dt32 * v32
    rel = np.linalg.norm((pos - x0) - want, axis=1) / np.linalg.norm(want, axis=1)
    bound = displacement_bound(np.abs(v32 * dt32).max(axis=1), x0)
    assert np.all(rel <= bound), (rel, bound)
    assert np.all(rel <= 1e-3)
    return v32


def test_free_spheres_advance_at_their_speed(device):
    """Free spheres at |x_k| ~ 0.14 m moving at 1e-5 .. 1e-2 m/s (no contacts, no gravity) travel
    N v dt within the two-float bound (module docstring) and within 0.1%; the old float32
    update, emulated, does not (grains below ulp / (2 dt) = 0.8 mm/s would not move at all)."""
    n = len(SPEEDS)
    x0 = far_positions(n)
    vel = SPEEDS[:, None] * directions(n)
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, 0.0))
    b.add_spheres(x0, R)
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    s.v.assign(vel.astype(np.float32))
    Stepper(m, dt=DT, skin=0.2 * R).step(s, c, STEPS)
    v32 = assert_advanced(s.positions(), x0, s.v.numpy(), vel)
    # the kernels' float32 x is the rounded true position
    x = s.x.numpy().astype(np.float64)
    assert np.all(np.abs(x - s.positions()) <= 0.5 * ulp32(x))

    # control: x += v dt in float32 (the old update) misses by more than 0.1% below ~1 mm/s
    dt32 = float(np.float32(DT))
    want = STEPS * dt32 * v32
    x_old = x0.astype(np.float32)
    step = (v32 * dt32).astype(np.float32)
    for _ in range(STEPS):
        x_old = x_old + step
    rel_old = np.linalg.norm(x_old.astype(np.float64) - x0.astype(np.float32) - want, axis=1) / np.linalg.norm(want, axis=1)
    assert np.all(rel_old[SPEEDS < 1e-3] > 1e-3), rel_old


def test_periodic_wrap_keeps_the_low_part(device):
    """In a periodic box (the Couette cell's kernels) slow spheres cross x = L and x = 0 once
    during the run: the unwrapped displacement is N v dt within the same bound (the wrap shifts
    by exactly L, the float32 box length the kernels use)."""
    L = 0.14
    L32 = float(np.float32(L))
    dt32 = float(np.float32(DT))
    v = np.array([1e-5, -1e-5, 3e-4, -3e-3])
    half = 0.5 * np.abs(v) * STEPS * dt32  # start half the run's travel from the face
    x0 = np.zeros((len(v), 3))
    x0[:, 0] = np.where(v > 0, L32 - half, half)
    x0[:, 1] = 0.02 + 0.02 * np.arange(len(v))
    x0[:, 2] = 0.1
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, 0.0), box=(L, L, 0.0))
    b.add_spheres(x0, R)
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    vel = np.zeros((len(v), 3), np.float32)
    vel[:, 0] = v
    s.v.assign(vel)
    Stepper(m, dt=DT, skin=0.2 * R).step(s, c, STEPS)
    v32 = s.v.numpy().astype(np.float64)[:, 0]
    got = s.positions()[:, 0] - x0[:, 0] + np.sign(v) * L32  # each crossed one face once
    want = STEPS * dt32 * v32
    rel = np.abs(got - want) / np.abs(want)
    bound = U * (4.0 + ulp32(L32) / (2.0 * np.abs(v32 * dt32)))  # one more rounding at the wrap
    assert np.all(rel <= bound), (rel, bound)
    assert np.all(rel <= 1e-3)
    x = s.x.numpy()[:, 0]
    assert np.all((x >= 0.0) & (x <= L32))


def test_clump_centres_advance_at_their_speed(device):
    """Rice clumps (L/d 3.4, d = 2 mm) with centres at |x_k| ~ 0.14 m translating at 1e-5 ..
    1e-2 m/s without rotation (L = 0): body_x + body_x_lo advances N V dt within the bound of
    the module docstring and 0.1%; every member sphere's float32 x is within one float32
    spacing (plus the rounding of the float32 offset, u |o|) of the exact centre + R o."""
    n = len(SPEEDS)
    x0 = far_positions(n)
    tpl = generate("rice", 3.4, 2e-3, None)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, 0.0))
    b.add_clumps(x=x0, q=q, templates=tpl, template_id=np.zeros(n, int))
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    vel = SPEEDS[:, None] * directions(n)
    s.body_v.assign(vel.astype(np.float32))
    Stepper(m, dt=DT, skin=0.2e-3).step(s, c, STEPS)
    assert_advanced(s.body_positions(), x0, s.body_v.numpy(), vel)
    owner = m.host_clumps["owner"]
    offs = m.host_clumps["offset"]
    np.testing.assert_array_equal(s.body_q.numpy(), q.astype(np.float32))  # no rotation: R = 1
    exact = s.body_positions()[owner] + offs
    x = s.x.numpy().astype(np.float64)
    assert np.all(np.abs(x - exact) <= ulp32(x) + U * np.abs(offs) + 1e-18)


@pytest.mark.parametrize("turns", [0.3, 830.0])
def test_glued_grains_follow_the_disc_after_many_turns(turns, device):
    """Glued disc grains at r = 0.05 .. 0.14 m, Omega = 0.52 rad/s, stepped from a time at which
    the disc has turned `turns` times (830 turns: 1e4 s of driving): each position is within
    (3 sqrt(2) + 1) u |r_xy| per component of the exact float64 rotation of its reference
    (module docstring), at every one of 64 steps; their velocities are Omega x r."""
    omega = 0.52
    rr = np.array([0.05, 0.09, 0.1, 0.12, 0.14])
    phi = np.linspace(0.1, 6.0, len(rr))
    x0 = np.column_stack([rr * np.cos(phi), rr * np.sin(phi), np.full(len(rr), 0.002)])
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, 0.0))
    b.add_spheres(x0, R, kind=KIND_DISC)
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    st = Stepper(m, dt=DT, skin=0.2 * R, drive=DriveSchedule(omega, t_start=0.0))
    s.step = int(turns * 2 * math.pi / omega / DT)
    r_xy = np.hypot(x0[:, 0], x0[:, 1])
    bound = (3 * math.sqrt(2) + 1) * U * r_xy * (1 + 1e-6)
    for _ in range(64):
        st.step(s, c, 1)
        a = omega * s.step * DT  # the exact angle, float64
        ca, sa = math.cos(a), math.sin(a)
        exact = np.column_stack([ca * x0[:, 0] - sa * x0[:, 1], sa * x0[:, 0] + ca * x0[:, 1]])
        err = np.abs(s.positions()[:, :2] - exact)
        assert np.all(err <= bound[:, None]), (err, bound)
        v = s.v.numpy().astype(np.float64)
        x = s.x.numpy().astype(np.float64)
        np.testing.assert_allclose(v[:, :2], omega * np.column_stack([-x[:, 1], x[:, 0]]), rtol=4 * U, atol=0)


def _quat_mul32(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions in float32 (rows)."""
    pv, pw = p[:, :3], p[:, 3:]
    qv, qw = q[:, :3], q[:, 3:]
    return np.concatenate([pw * qv + qw * pv + np.cross(pv, qv), pw * qw - np.sum(pv * qv, 1, keepdims=True)], 1)


def test_slow_clump_rotation_is_not_rounded_away(device):
    """Rice clumps spinning torque-free about a transverse principal axis (a steady rotation of an
    axisymmetric body) at 1e-3 .. 10 rad/s turn by N (|L| / I) dt within 8 u relative: each step's
    angle carries the float32 round-off of l in the body frame (3 u), of l / I and of the product
    with dt (2 u) and of sin(phi/2) (u), with the same sign at worst, and nothing else accumulates
    (the orientation is a float32 pair composed in float64, kernels/clumps.py: compose_pair). The
    control, the old float32 update q <- normalize(q r) emulated in numpy, does not turn at all at
    1e-3 rad/s (phi / 2 = 4.5e-9 is below the quaternion's spacing, 6e-8)."""
    from splitcell.shapes import rotate

    rates = np.array([1e-3, 1e-2, 1e-1, 1.0, 10.0])
    n = len(rates)
    x0 = far_positions(n)
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=(n, 4))
    q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, 0.0))
    b.add_clumps(x=x0, q=q0, templates=generate("rice", 3.4, 2e-3, None), template_id=np.zeros(n, int))
    m = b.finalize(device)
    s, c = State(m), Contacts(m)
    inertia = m.body_inertia.numpy().astype(np.float64)[:, 2]  # float32, as the kernel divides
    axis = rotate(q0, np.tile([0.0, 0.0, 1.0], (n, 1)))  # body axis 2 in the world
    s.body_l.assign((axis * (inertia * rates)[:, None]).astype(np.float32))
    Stepper(m, dt=DT, skin=0.2e-3).step(s, c, STEPS)
    dt32 = float(np.float32(DT))
    want = np.linalg.norm(s.body_l.numpy().astype(np.float64), axis=1) / inertia * STEPS * dt32
    inv = q0.copy()
    inv[:, :3] *= -1
    rel_q = _quat_mul32(inv, s.body_orientations())  # float64 inputs: a float64 product
    got = 2 * np.arctan2(np.linalg.norm(rel_q[:, :3], axis=1), rel_q[:, 3])
    rel = np.abs(got / want - 1)
    assert np.all(rel <= 8 * U), rel
    assert np.all(rel <= 1e-3)
    qn = s.body_orientations()
    np.testing.assert_allclose(np.linalg.norm(qn, axis=1), 1.0, atol=1e-15)

    # control: the float32 update of the orientation (the same step rotation, rounded each step)
    half = (0.5 * rates * dt32).astype(np.float32)
    r = np.concatenate([np.zeros((n, 2), np.float32), np.sin(half)[:, None], np.cos(half)[:, None]], 1)
    q32 = q0.astype(np.float32)
    for _ in range(STEPS):
        q32 = _quat_mul32(q32, r)
        q32 = q32 / np.linalg.norm(q32, axis=1, keepdims=True).astype(np.float32)
    rel_q = _quat_mul32(inv.astype(np.float32), q32).astype(np.float64)
    old = 2 * np.arctan2(np.linalg.norm(rel_q[:, :3], axis=1), rel_q[:, 3])
    assert abs(old[0] / want[0] - 1) > 1e-3, old / want - 1


def test_checkpoint_keeps_the_low_parts(device, tmp_path):
    """A checkpoint holds x_lo, body_x_lo and body_q_lo (State.arrays): slow clumps restored from
    one take the same steps bit for bit as the run that was not interrupted."""
    from splitcell import checkpoint

    n = 4
    x0 = far_positions(n)
    q0 = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    b = ModelBuilder(make_material(0.5, 0.5, 0.5), gravity=(0.0, 0.0, -9.81))
    b.add_clumps(x=x0, q=q0, templates=generate("rice", 3.4, 2e-3, None), template_id=np.zeros(n, int))
    m = b.finalize(device)

    def start():
        s, c = State(m), Contacts(m)
        s.body_v.assign((1e-5 * directions(n)).astype(np.float32))
        s.body_l.assign((1e-14 * directions(n)).astype(np.float32))
        return s, c, Stepper(m, dt=DT, skin=0.2e-3)

    a, ca, sa = start()
    sa.step(a, ca, 300)
    path = tmp_path / "ck.npz"
    # what checkpoint.load requires of a run's checkpoint besides the state (the layout, the phase,
    # the scene); this test only needs the state back
    lay = {"layout.x": np.zeros((0, 3)), "layout.radius": np.zeros(0), "layout.kind": np.zeros(0, np.int32),
           "profile.sum": np.zeros(0), "profile.count": np.zeros(0), "profile.torque_rows": np.zeros(0)}
    run_scalars = {k: 0.0 for k in ("t_drive", "settle_time", "wall_s", "drive_steps", "cloud_top", "container_height")}
    checkpoint.save(path, state=a, contacts=ca, arrays=lay, extra={"phase": 0, "scene_yaml": "", **run_scalars})
    assert np.any(a.body_x_lo.numpy() != 0) and np.any(a.body_q_lo.numpy() != 0)
    sa.step(a, ca, 300)
    r, cr, sr = start()
    checkpoint.restore(checkpoint.load(path), state=r, contacts=cr)
    sr.step(r, cr, 300)
    for k in a.arrays:
        np.testing.assert_array_equal(getattr(a, k).numpy(), getattr(r, k).numpy(), err_msg=k)
