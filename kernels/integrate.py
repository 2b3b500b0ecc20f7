"""Time integration of spheres (symplectic Euler) and the motion of glued grains.

kind 0: free sphere, its position the two-float pair (x, x_lo) of kernels/twofloat.py: v dt is
added to x_lo and carried into x exactly, so a slow grain advances at its speed whatever float32
spacing x has. kind 1: glued to the rotating disc (pose from the reference position and the disc's
cos and sin, computed in float64 on the host: no float32 angle to round). kind 2: glued to a static
surface. kinds 4 and 5 (plane shear cell, periodic variant only): glued to the bottom and the top
plate. Glued grains are placed afresh each step (x_lo stays 0: their position error is bounded, it
does not accumulate). Glued grains add the axial torque they transmit to the disc to `torque_acc`
(kind 1 only).

The pose array (Stepper.poses, wp.vec4 per step): [0] cos and [1] sin of the disc angle, [2] the
disc's angular velocity (rad/s; plates: the wall speed V, m/s), [3] plates: the top plate's
displacement along x wrapped into [0, L_x) (m); split-bottom cell: the disc angle wrapped into
[0, 2 pi) (rad, for reference: no kernel reads it).
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_DISC, KIND_FREE, KIND_PLATE_BOTTOM, KIND_PLATE_TOP

from .periodic import min_image, wrap
from .twofloat import advance, wrap_pair

wp.set_module_options({"enable_backward": False})


@functools.cache
def make_integrate(periodic: bool):
    """The integration kernel; the periodic variant (plane shear cell) wraps positions into the
    box, moves the plate grains (kinds 4 and 5) and takes the displacement test's minimum image."""

    @wp.kernel(module="unique", enable_backward=False)
    def integrate_spheres(
        x: wp.array(dtype=wp.vec3),
        x_lo: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        w: wp.array(dtype=wp.vec3),
        force: wp.array(dtype=wp.vec3),
        torque: wp.array(dtype=wp.vec3),
        inv_mass: wp.array(dtype=float),
        inv_inertia: wp.array(dtype=float),
        kind: wp.array(dtype=wp.int32),
        x_glued: wp.array(dtype=wp.vec3),
        gravity: wp.vec3,
        dt: float,
        drive_pose: wp.array(dtype=wp.vec4),
        pose_index: int,
        torque_acc: wp.array(dtype=float),
        x_ref: wp.array(dtype=wp.vec3),
        half_skin: float,
        rebuild: wp.array(dtype=wp.int32),
        steps_done: wp.array(dtype=wp.int32),
        box: wp.vec3,
        plate: wp.array(dtype=wp.float64),
    ):
        """Advance one step; drive_pose[pose_index]: the pose at the end of the step (module docstring).
        Counts the step in steps_done[0]. plate[0], plate[1]: the top plate's z offset from its
        reference position and its z velocity (kernels/plates.py, already advanced this step)."""
        i = wp.tid()
        if i == 0:
            steps_done[0] = steps_done[0] + 1
        k = kind[i]
        if k == KIND_FREE:
            vn = v[i] + (force[i] * inv_mass[i] + gravity) * dt
            v[i] = vn
            hi, lo = advance(x[i], x_lo[i], vn * dt)
            if wp.static(periodic):
                hi, lo = wrap_pair(hi, lo, box)
            x[i] = hi
            x_lo[i] = lo
            w[i] = w[i] + torque[i] * (inv_inertia[i] * dt)
        elif k == KIND_DISC:
            p = x[i]
            f = force[i]
            torque_acc[i] = torque_acc[i] + p[0] * f[1] - p[1] * f[0] + torque[i][2]
            pose = drive_pose[pose_index]
            disc_omega = pose[2]
            c = pose[0]
            s = pose[1]
            r = x_glued[i]
            pn = wp.vec3(c * r[0] - s * r[1], s * r[0] + c * r[1], r[2])
            x[i] = pn
            v[i] = wp.vec3(-disc_omega * pn[1], disc_omega * pn[0], 0.0)
            w[i] = wp.vec3(0.0, 0.0, disc_omega)
        if wp.static(periodic):
            if k == KIND_PLATE_BOTTOM or k == KIND_PLATE_TOP:  # bottom plate (moves at -V) and top plate (+V, servo in z)
                pose = drive_pose[pose_index]
                sgn = float(-1.0)
                dz = float(0.0)
                vz = float(0.0)
                if k == KIND_PLATE_TOP:
                    sgn = 1.0
                    dz = float(plate[0])
                    vz = float(plate[1])
                r = x_glued[i]
                x[i] = wrap(wp.vec3(r[0] + sgn * pose[3], r[1], r[2] + dz), box)
                v[i] = wp.vec3(sgn * pose[2], 0.0, vz)
                w[i] = wp.vec3(0.0)
            d = min_image(x[i] - x_ref[i], box)
            if wp.dot(d, d) > half_skin * half_skin:
                rebuild[0] = 1
        else:
            d = x[i] - x_ref[i]
            if wp.dot(d, d) > half_skin * half_skin:
                rebuild[0] = 1

    return integrate_spheres


integrate_spheres = make_integrate(False)


@wp.kernel
def guard_check(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    max_overlap: wp.array(dtype=float),
    overlap_limit: float,
    r_ref: float,
    speed_limit: float,
    bad: wp.array(dtype=wp.int32),
):
    """bad[0]: first sphere with a non-finite position or velocity; bad[1]: first sphere whose
    overlap exceeds overlap_limit x its diameter (at least 2 r_ref: clump members are measured
    against the grain's width); bad[2]: first sphere faster than speed_limit.
    Entries stay at the array length when nothing is found."""
    i = wp.tid()
    p = x[i]
    u = v[i]
    s = p[0] + p[1] + p[2] + u[0] + u[1] + u[2]
    if not wp.isfinite(s):
        wp.atomic_min(bad, 0, i)
    if max_overlap[i] > overlap_limit * 2.0 * wp.max(radius[i], r_ref):
        wp.atomic_min(bad, 1, i)
    if wp.dot(u, u) > speed_limit * speed_limit:
        wp.atomic_min(bad, 2, i)
