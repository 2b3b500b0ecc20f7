"""Rigid clumps of spheres: wrench from member contacts, integration, member poses.

Only scenes with elongated grains launch this module. clump_step: one thread per clump (members
are stored contiguously from member_start[b]) for the wrench and the clump's own update;
clump_members: one thread per member for its pose and velocity (issue 19: the second walk over
the members, moved to member threads, same arithmetic, bit for bit):

    F = sum f_i,  T = sum (x_i - X) x f_i + tau_i
    V += (F / M + g) dt;  X += V dt            (X the two-float pair body_x + body_x_lo: kernels/twofloat.py)
    L += T dt                                    (world angular momentum: exact if T = 0)
    free rotation over dt by the symmetric splitting R1(dt/2) R2(dt/2) R3(dt) R2(dt/2) R1(dt/2)
    of the body-frame kinetic energy (Dullweber, Leimkuhler & McLachlan 1997): each sub-step an
    exact rotation about one principal axis; symplectic and time-reversible, so |L| and L are
    conserved exactly and the energy error stays bounded (no drift)
    (the orientation is the float32 pair body_q + body_q_lo, composed with the step's rotation in
    float64: compose_pair)
    omega = R (l / I);  members: x_i = X + R o_i, v_i = V + omega x (x_i - X), w_i = omega

Member positions are rounded once, fl(body_x + (body_x_lo + R o_i)): within about one float32
spacing of the true one at every step, with no error carried from step to step (they have no
low part of their own).

Quaternions are Warp's (x, y, z, w); R rotates body to world.
"""

import functools

import warp as wp

from .periodic import min_image, wrap
from .twofloat import advance, wrap_pair

wp.set_module_options({"enable_backward": False})


@wp.func
def axis_rotation(l: wp.vec3, q: wp.quat, inertia: wp.vec3, k: int, h: float):
    """Exact flow of T_k = l_k^2 / (2 I_k) for time h: rotates l by -phi and q by +phi about body axis k."""
    phi = l[k] / inertia[k] * h
    e = wp.vec3(0.0)
    e[k] = 1.0
    r = wp.quat_from_axis_angle(e, phi)
    l_new = wp.quat_rotate_inv(r, l)
    return l_new, q * r


@wp.func
def rotation_increment(q: wp.quat, l_world: wp.vec3, inertia: wp.vec3, dt: float):
    """The body-frame rotation r of one step's free rotation (the new orientation is q r)."""
    l = wp.quat_rotate_inv(q, l_world)
    r = wp.quat_identity()
    h = 0.5 * dt
    l, r = axis_rotation(l, r, inertia, 0, h)
    l, r = axis_rotation(l, r, inertia, 1, h)
    l, r = axis_rotation(l, r, inertia, 2, dt)
    l, r = axis_rotation(l, r, inertia, 1, h)
    l, r = axis_rotation(l, r, inertia, 0, h)
    return r


@wp.func
def compose_pair(hi: wp.quat, lo: wp.quat, r: wp.quat):
    """The orientation (hi + lo) r, normalised, as a new float32 pair (hi', lo'): composed in
    float64, so a rotation of a small fraction of a float32 spacing per step is not rounded away
    (a float32 quaternion is spaced 6e-8: at dt = 9 us a grain turning slower than ~0.01 rad/s
    would not turn at all). r itself is float32, accurate to its own round-off (relative 1e-7 of
    the step's angle)."""
    q = wp.quatd(
        wp.float64(hi[0]) + wp.float64(lo[0]), wp.float64(hi[1]) + wp.float64(lo[1]),
        wp.float64(hi[2]) + wp.float64(lo[2]), wp.float64(hi[3]) + wp.float64(lo[3]),
    )
    rd = wp.quatd(wp.float64(r[0]), wp.float64(r[1]), wp.float64(r[2]), wp.float64(r[3]))
    q = wp.normalize(q * rd)
    h = wp.quat(wp.float32(q[0]), wp.float32(q[1]), wp.float32(q[2]), wp.float32(q[3]))
    l = wp.quat(
        wp.float32(q[0] - wp.float64(h[0])), wp.float32(q[1] - wp.float64(h[1])),
        wp.float32(q[2] - wp.float64(h[2])), wp.float32(q[3] - wp.float64(h[3])),
    )
    return h, l


@functools.cache
def make_clump_step(periodic: bool):
    """The clump kernel; the periodic variant takes minimum-image lever arms and wraps the clump
    centres and member positions into the box (kernels/periodic.py)."""

    @wp.kernel(module="unique", enable_backward=False)
    def clump_step(
        body_x: wp.array(dtype=wp.vec3),
        body_x_lo: wp.array(dtype=wp.vec3),
        body_q: wp.array(dtype=wp.quat),
        body_q_lo: wp.array(dtype=wp.quat),
        body_v: wp.array(dtype=wp.vec3),
        body_l: wp.array(dtype=wp.vec3),
        body_w: wp.array(dtype=wp.vec3),
        body_inv_mass: wp.array(dtype=float),
        body_inertia: wp.array(dtype=wp.vec3),
        member_start: wp.array(dtype=wp.int32),
        member_count: wp.array(dtype=wp.int32),
        member_offset: wp.array(dtype=wp.vec3),
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        w: wp.array(dtype=wp.vec3),
        force: wp.array(dtype=wp.vec3),
        torque: wp.array(dtype=wp.vec3),
        gravity: wp.vec3,
        dt: float,
        box: wp.vec3,
    ):
        b = wp.tid()
        xb = body_x[b]
        s0 = member_start[b]
        n = member_count[b]
        f = wp.vec3(0.0)
        t = wp.vec3(0.0)
        for k in range(n):
            i = s0 + k
            fi = force[i]
            f += fi
            arm = x[i] - xb
            if wp.static(periodic):
                arm = min_image(arm, box)
            t += wp.cross(arm, fi) + torque[i]
        vb = body_v[b] + (f * body_inv_mass[b] + gravity) * dt
        xb, xl = advance(xb, body_x_lo[b], vb * dt)
        if wp.static(periodic):
            xb, xl = wrap_pair(xb, xl, box)
        lw = body_l[b] + t * dt
        inertia = body_inertia[b]
        q0 = body_q[b]
        q, q_lo = compose_pair(q0, body_q_lo[b], rotation_increment(q0, lw, inertia, dt))
        lb = wp.quat_rotate_inv(q, lw)
        wb = wp.quat_rotate(q, wp.cw_div(lb, inertia))
        body_x[b] = xb
        body_x_lo[b] = xl
        body_v[b] = vb
        body_q[b] = q
        body_q_lo[b] = q_lo
        body_l[b] = lw
        body_w[b] = wb

    return clump_step


@functools.cache
def make_clump_members(periodic: bool):
    """Member poses and velocities from their clump's new pose, one thread per member sphere
    (members are spheres 0 .. M-1, body[i] their clump): the same arithmetic as a walk over the
    members by the clump's thread, but with coalesced reads and writes and M threads, not B."""

    @wp.kernel(module="unique", enable_backward=False)
    def clump_members(
        body: wp.array(dtype=wp.int32),
        body_x: wp.array(dtype=wp.vec3),
        body_x_lo: wp.array(dtype=wp.vec3),
        body_q: wp.array(dtype=wp.quat),
        body_v: wp.array(dtype=wp.vec3),
        body_w: wp.array(dtype=wp.vec3),
        member_offset: wp.array(dtype=wp.vec3),
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        w: wp.array(dtype=wp.vec3),
        box: wp.vec3,
    ):
        i = wp.tid()
        b = body[i]
        wb = body_w[b]
        arm = wp.quat_rotate(body_q[b], member_offset[i])
        if wp.static(periodic):
            x[i] = wrap(body_x[b] + (body_x_lo[b] + arm), box)
        else:
            x[i] = body_x[b] + (body_x_lo[b] + arm)
        v[i] = body_v[b] + wp.cross(wb, arm)
        w[i] = wb

    return clump_members


clump_step = make_clump_step(False)
