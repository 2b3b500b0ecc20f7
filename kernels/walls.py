"""Sphere-triangle-mesh contacts with moving (rotating) walls.

Each wall is a wp.Mesh in its own body frame. Rotating walls (wall_rotating[k] = 1) turn with the
disc, at the pose drive_pose[pose_index] = (cos, sin of the angle, omega, angle) about a vertical axis
through wall_centre[k] (cos and sin from float64 on the host: kernels/integrate.py); the others are static. A sphere is queried in the wall's frame (so a
rotating disc needs no refit), against the closest feature of the mesh (face, edge or vertex):
one contact per sphere and wall, with its own tangential spring. Walls that must touch a sphere
at two places at once (the disc and the ring at the split) are separate meshes.

Only the walls marked in wall_mask[i] at the last neighbour build are queried
(kernels/neighbors.py: wall_candidates); most spheres have none and return at once.
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_FREE

from .contact_law import ContactParams, contact_energy, hertz_mindlin

wp.set_module_options({"enable_backward": False})


@wp.func
def rot_z(p: wp.vec3, c: float, s: float):
    return wp.vec3(c * p[0] - s * p[1], s * p[0] + c * p[1], p[2])


@functools.cache
def make_wall_contacts(audit: bool):
    """The wall kernel, with (audit=True) or without the energy bookkeeping compiled in."""

    @wp.kernel(module="unique", enable_backward=False)
    def wall_contacts(
        meshes: wp.array(dtype=wp.uint64),
        wall_rotating: wp.array(dtype=wp.int32),
        wall_centre: wp.array(dtype=wp.vec3),
        drive_pose: wp.array(dtype=wp.vec4),
        pose_index: int,
        torque_wall: int,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        w: wp.array(dtype=wp.vec3),
        radius: wp.array(dtype=float),
        inv_mass: wp.array(dtype=float),
        kind: wp.array(dtype=wp.int32),
        params: ContactParams,
        wall_hist: wp.array(dtype=wp.vec3),
        wall_mask: wp.array(dtype=wp.int32),
        dt: float,
        force: wp.array(dtype=wp.vec3),
        torque: wp.array(dtype=wp.vec3),
        wall_count: wp.array(dtype=wp.int32),
        max_overlap: wp.array(dtype=float),
        torque_acc: wp.array(dtype=float),
        e_diss: wp.array(dtype=wp.float64),
        e_work: wp.array(dtype=wp.float64),
        e_stored: wp.array(dtype=float),
        f_prev: wp.array(dtype=wp.vec3),
        t_prev: wp.array(dtype=wp.vec3),
        inv_inertia: wp.array(dtype=float),
        gravity: wp.vec3,
    ):
        i = wp.tid()
        mask = wall_mask[i]
        if mask == 0:
            return  # no wall within reach (glued grains ride on their wall: always 0)
        n_walls = meshes.shape[0]
        pose = drive_pose[pose_index]
        disc_omega = pose[2]
        xi = x[i]
        ri = radius[i]
        f = wp.vec3(0.0)
        t = wp.vec3(0.0)
        nc = int(0)
        ov = max_overlap[i]
        tz = float(0.0)
        diss = float(0.0)
        stored = float(0.0)
        work = float(0.0)
        for k in range(n_walls):
            if (mask & (1 << k)) == 0:
                continue
            slot = i * n_walls + k
            ctr = wall_centre[k]
            ca = float(1.0)
            sa = float(0.0)
            omega = float(0.0)
            if wall_rotating[k] != 0:
                ca = pose[0]
                sa = pose[1]
                omega = disc_omega
            local = rot_z(xi - ctr, ca, -sa)
            q = wp.mesh_query_point_no_sign(meshes[k], local, ri)
            if not q.result:
                wall_hist[slot] = wp.vec3(0.0)
                continue
            cp_local = wp.mesh_eval_position(meshes[k], q.face, q.u, q.v)
            cp = rot_z(cp_local, ca, sa) + ctr  # contact point on the wall, world frame
            d = xi - cp
            dist = wp.length(d)
            delta = ri - dist
            if delta <= 0.0 or dist == 0.0:
                wall_hist[slot] = wp.vec3(0.0)
                continue
            n = d / dist
            ci = -(ri - delta) * n
            arm = cp - ctr
            v_wall = wp.vec3(-omega * arm[1], omega * arm[0], 0.0)
            v_rel = v[i] + wp.cross(w[i], ci) - v_wall
            xi_old = wall_hist[slot]
            fc, xi_new, fn = hertz_mindlin(params, n, delta, ri, 1.0 / inv_mass[i], v_rel, xi_old, dt)
            wall_hist[slot] = xi_new
            if wp.static(audit):
                vb = v_rel  # mid-step velocity for the dissipation (see kernels/spheres.py)
                if kind[i] == KIND_FREE:
                    wb = 0.5 * dt * inv_inertia[i] * t_prev[i]
                    vb = vb + 0.5 * dt * (f_prev[i] * inv_mass[i] + gravity) + wp.cross(wb, ci)
                dis, st = contact_energy(params, n, delta, ri, v_rel, vb, xi_old, xi_new, fc, dt)
                diss += dis
                stored += st
                work += wp.dot(fc, v_wall) * dt  # a moving wall works on the grain
            f += fc
            t += wp.cross(ci, fc)
            nc += 1
            ov = wp.max(ov, delta)
            if k == torque_wall:
                tz -= arm[0] * fc[1] - arm[1] * fc[0]  # the wall feels -fc at cp
        force[i] = force[i] + f
        torque[i] = torque[i] + t
        wall_count[i] = nc
        max_overlap[i] = ov
        torque_acc[i] = torque_acc[i] + tz
        if wp.static(audit):
            e_diss[i] = e_diss[i] + wp.float64(diss)
            e_work[i] = e_work[i] + wp.float64(work)
            e_stored[i] = e_stored[i] + stored

    return wall_contacts


@wp.kernel
def mesh_blocked(
    mesh: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    closed: int,
    blocked: wp.array(dtype=wp.int32),
):
    """blocked[i] = 1 if sphere i touches the mesh, or lies inside it when the mesh is closed."""
    i = wp.tid()
    p = points[i]
    if closed != 0:
        q = wp.mesh_query_point_sign_winding_number(mesh, p, 1.0e6)
        if q.result:
            cp = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
            if q.sign < 0.0 or wp.length(p - cp) < radius[i]:
                blocked[i] = 1
    else:
        q = wp.mesh_query_point_no_sign(mesh, p, radius[i])
        if q.result:
            cp = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
            if wp.length(p - cp) < radius[i]:
                blocked[i] = 1
