"""Sphere-triangle-mesh contacts with moving (rotating) walls.

Each wall is a wp.Mesh in its own body frame. Rotating walls (wall_rotating[k] = 1) turn with the
disc, at angle `disc_angle` and angular velocity `disc_omega` about a vertical axis through
wall_centre[k]; the others are static. A sphere is queried in the wall's frame (so a
rotating disc needs no refit), against the closest feature of the mesh (face, edge or vertex):
one contact per sphere and wall, with its own tangential spring. Walls that must touch a sphere
at two places at once (the disc and the ring at the split) are separate meshes.
"""

import warp as wp

from .contact_law import ContactParams, hertz_mindlin

wp.set_module_options({"enable_backward": False})


@wp.func
def rot_z(p: wp.vec3, c: float, s: float):
    return wp.vec3(c * p[0] - s * p[1], s * p[0] + c * p[1], p[2])


@wp.kernel
def wall_contacts(
    meshes: wp.array(dtype=wp.uint64),
    wall_rotating: wp.array(dtype=wp.int32),
    wall_centre: wp.array(dtype=wp.vec3),
    disc_angle: float,
    disc_omega: float,
    torque_wall: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    params: ContactParams,
    wall_hist: wp.array(dtype=wp.vec3),
    dt: float,
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
    wall_count: wp.array(dtype=wp.int32),
    max_overlap: wp.array(dtype=float),
    torque_acc: wp.array(dtype=float),
):
    i = wp.tid()
    if kind[i] == 1 or kind[i] == 2:
        return  # glued grains ride on their wall
    n_walls = meshes.shape[0]
    xi = x[i]
    ri = radius[i]
    f = wp.vec3(0.0)
    t = wp.vec3(0.0)
    nc = int(0)
    ov = max_overlap[i]
    tz = float(0.0)
    for k in range(n_walls):
        slot = i * n_walls + k
        ctr = wall_centre[k]
        angle = float(0.0)
        omega = float(0.0)
        if wall_rotating[k] != 0:
            angle = disc_angle
            omega = disc_omega
        ca = wp.cos(angle)
        sa = wp.sin(angle)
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
        fc, xi_new, fn = hertz_mindlin(params, n, delta, ri, 1.0 / inv_mass[i], v_rel, wall_hist[slot], dt)
        wall_hist[slot] = xi_new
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
