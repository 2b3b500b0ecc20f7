"""Sphere-triangle-mesh contacts with moving (rotating) walls.

Each wall is a wp.Mesh in its own body frame. Rotating walls (wall_rotating[k] = 1) turn with the
disc, at the pose drive_pose[pose_index] = (cos, sin of the angle, omega, angle) about a vertical axis
through wall_centre[k] (cos and sin from float64 on the host: kernels/integrate.py); the others are static. A sphere is queried in the wall's frame (so a
rotating disc needs no refit), against the closest feature of the mesh (face, edge or vertex):
one contact per sphere and wall, with its own tangential spring. Walls that must touch a sphere
at two places at once (the disc and the ring at the split) are separate meshes.

Only the walls marked in wall_mask[i] at the last neighbour build are queried
(kernels/neighbors.py: wall_candidates); most spheres have none and return at once.

Candidate triangles (issue 19): at each build `wall_cache` stores, per sphere, the faces of its
walls within reach (r + skin for a static wall, r + 2 skin for a rotating one, measured in the
wall's frame at the build's pose), each as (wall << 26) | face, in one shared pool (a range per
sphere that has any; most have none), grown by the host when a build asked for more. The
contact kernel then takes the closest point over those few faces instead of a BVH query, as long
as the sphere's position in the wall's frame is within (reach - r) of where the faces were
gathered: every face closer than r is then among them. A sphere whose faces did not fit in the
pool (wall_ntri = -1), or one that drifted further in a rotating frame, falls back to the BVH query
for that wall: no contact is ever dropped. The closest point over a face is Warp's own code
(native `closest_point_to_triangle` and the same arithmetic as mesh_query_point_no_sign, sliver
test included), so the cached and the BVH paths round alike and find the same closest point.
Faces at exactly the same computed distance that give different points (seen on the tiny cell's
side wall: two coplanar faces of adjacent rows) would let the visiting order choose, which the
cache cannot reproduce: such a tie is handed to the BVH query, so the result is bit for bit the
BVH path's on the CPU (tests/test_wall_cache.py). On a GPU both paths are compiled by NVRTC with
FMA contraction on; identical source should contract alike, but that is not checked there.
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_FREE

from .contact_law import ContactParams, contact_energy, hertz_mindlin

wp.set_module_options({"enable_backward": False})


WALL_POOL_PER_SPHERE = 4  # initial pool of cached faces, entries per sphere (grown on demand)
MAX_WALL_FACES = 1 << 26  # a cache entry: (wall << 26) | face, wall < 32: fits an int32
FACE_BITS = wp.constant(26)
FACE_MASK = wp.constant((1 << 26) - 1)
GATHER_SLACK = wp.constant(1.001)  # faces gathered within 1.001 x the reach: rounding never loses one


@wp.func_native(
    """
    wp::vec3 e0 = q - p;
    wp::vec3 e1 = r - p;
    wp::vec3 e2 = r - q;
    wp::vec3 normal = wp::cross(e0, e1);
    if (wp::length(normal) / (wp::dot(e0, e0) + wp::dot(e1, e1) + wp::dot(e2, e2)) < 1.e-6f)
        return wp::vec3(3.0e38f, 0.f, 0.f);
    wp::vec2 barycentric = wp::closest_point_to_triangle(p, q, r, point);
    float u = barycentric[0];
    float v = barycentric[1];
    float w = 1.f - u - v;
    wp::vec3 c = u * p + v * q + w * r;
    float dist_sq = wp::length_sq(c - point);
    return wp::vec3(dist_sq, v, w);
    """
)
def face_closest(p: wp.vec3, q: wp.vec3, r: wp.vec3, point: wp.vec3) -> wp.vec3:
    """(squared distance, v, w) of the closest point of face (p, q, r) to point, in the words of
    Warp's mesh_query_point_no_sign (warp/native/mesh.h), so both paths round alike; a sliver
    face (which that query skips) returns a distance of 3e38."""
    ...


@wp.func
def face_points(mesh: wp.uint64, face: int):
    return wp.mesh_get_point(mesh, face * 3), wp.mesh_get_point(mesh, face * 3 + 1), wp.mesh_get_point(mesh, face * 3 + 2)


@wp.func
def rot_z(p: wp.vec3, c: float, s: float):
    return wp.vec3(c * p[0] - s * p[1], s * p[0] + c * p[1], p[2])


@wp.func
def _gather(
    meshes: wp.array(dtype=wp.uint64), wall_rotating: wp.array(dtype=wp.int32), wall_centre: wp.array(dtype=wp.vec3),
    pose: wp.vec4, xi: wp.vec3, ri: float, skin: float, mask: int,
    wall_tri: wp.array(dtype=wp.int32), start: int, write: bool,
):
    """The faces within reach of a sphere (written from wall_tri[start] on if `write`); returns
    their number. The order is the BVH's AABB traversal order, the same on every call."""
    cnt = int(0)
    for k in range(meshes.shape[0]):
        if (mask & (1 << k)) == 0:
            continue
        ca = float(1.0)
        sa = float(0.0)
        reach = ri + skin
        if wall_rotating[k] != 0:
            ca = pose[0]
            sa = pose[1]
            reach = ri + 2.0 * skin
        local = rot_z(xi - wall_centre[k], ca, -sa)
        rg = reach * GATHER_SLACK
        mesh = meshes[k]
        query = wp.mesh_query_aabb(mesh, local - wp.vec3(rg), local + wp.vec3(rg))
        face = int(0)
        while wp.mesh_query_aabb_next(query, face):
            a, b, c = face_points(mesh, face)
            res = face_closest(a, b, c, local)
            if res[0] < rg * rg:
                if write:
                    wall_tri[start + cnt] = (k << FACE_BITS) | face
                cnt += 1
    return cnt


@wp.kernel
def wall_pool_reset(wall_fill: wp.array(dtype=wp.int32)):
    wall_fill[0] = 0


@functools.cache
def make_wall_cache():
    """The kernel that gathers the candidate faces at a neighbour build (only wall scenes compile it)."""

    @wp.kernel(module="unique", enable_backward=False)
    def wall_cache(
        meshes: wp.array(dtype=wp.uint64),
        wall_rotating: wp.array(dtype=wp.int32),
        wall_centre: wp.array(dtype=wp.vec3),
        drive_pose: wp.array(dtype=wp.vec4),
        pose_index: int,
        x: wp.array(dtype=wp.vec3),
        radius: wp.array(dtype=float),
        skin: float,
        wall_mask: wp.array(dtype=wp.int32),
        pool: int,
        wall_fill: wp.array(dtype=wp.int32),
        wall_tri: wp.array(dtype=wp.int32),
        wall_off: wp.array(dtype=wp.int32),
        wall_ntri: wp.array(dtype=wp.int32),
        wall_pose: wp.array(dtype=wp.vec4),
    ):
        """Sphere i's faces within reach: wall_tri[wall_off[i] + e], e < wall_ntri[i] (-1: they
        did not fit in the pool of `pool` entries: the wall kernel queries the BVH). Each sphere
        takes its range with an atomic add on wall_fill[0] (zeroed before: wall_pool_reset),
        which ends as the entries all spheres asked for (the host grows the pool from it): the
        ranges' places vary from run to run, their contents do not. wall_pose[0]: the drive pose
        of this build (the frame of rotating walls)."""
        i = wp.tid()
        pose = drive_pose[pose_index]
        if i == 0:
            wall_pose[0] = pose
        mask = wall_mask[i]
        cnt = int(0)
        if mask != 0:
            xi = x[i]
            ri = radius[i]
            cnt = _gather(meshes, wall_rotating, wall_centre, pose, xi, ri, skin, mask, wall_tri, 0, False)
            if cnt > 0:
                start = wp.atomic_add(wall_fill, 0, cnt)
                if start + cnt <= pool:
                    _gather(meshes, wall_rotating, wall_centre, pose, xi, ri, skin, mask, wall_tri, start, True)
                    wall_off[i] = start
                else:
                    cnt = -1
        wall_ntri[i] = cnt

    return wall_cache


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
        skin: float,
        wall_tri: wp.array(dtype=wp.int32),
        wall_off: wp.array(dtype=wp.int32),
        wall_ntri: wp.array(dtype=wp.int32),
        wall_pose: wp.array(dtype=wp.vec4),
        x_ref: wp.array(dtype=wp.vec3),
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
        ntri = wall_ntri[i]
        off = wall_off[i]
        ref_pose = wall_pose[0]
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
            mesh = meshes[k]
            # cached faces: valid while the sphere is within (reach - r) of where they were gathered
            cached = ntri >= 0
            if cached:
                lim = skin
                cb = float(1.0)
                sb = float(0.0)
                if wall_rotating[k] != 0:
                    lim = 2.0 * skin
                    cb = ref_pose[0]
                    sb = ref_pose[1]
                drift = local - rot_z(x_ref[i] - ctr, cb, -sb)
                cached = wp.dot(drift, drift) < lim * lim
            found = bool(False)
            cp_local = wp.vec3(0.0)
            if cached:
                # the closest point over the cached faces; faces at exactly the same distance
                # that give different points (a tie the BVH breaks by its visiting order) are
                # left to the BVH query below, so both paths give the same point
                best = ri * ri
                tie = bool(False)
                for e in range(ntri):
                    code = wall_tri[off + e]
                    if (code >> FACE_BITS) != k:
                        continue
                    f_e = code & FACE_MASK
                    a, b, c = face_points(mesh, f_e)
                    res = face_closest(a, b, c, local)
                    if res[0] <= best:
                        cp_e = wp.mesh_eval_position(mesh, f_e, 1.0 - res[1] - res[2], res[1])
                        if res[0] < best:
                            best = res[0]
                            cp_local = cp_e
                            found = True
                            tie = False
                        elif found and (cp_e[0] != cp_local[0] or cp_e[1] != cp_local[1] or cp_e[2] != cp_local[2]):
                            tie = True
                cached = not tie
            if not cached:
                q = wp.mesh_query_point_no_sign(mesh, local, ri)
                found = q.result
                if found:
                    cp_local = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
            if not found:
                wall_hist[slot] = wp.vec3(0.0)
                continue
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


@functools.cache
def make_mesh_blocked():
    """The insertion's wall test (cells/split_bottom.wall_blocker, scenes with extra walls, on the
    CPU) in a module of its own: the walls module every wall scene loads on the GPU does not
    compile it (mesh winding-number queries)."""

    @wp.kernel(module="unique", enable_backward=False)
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

    return mesh_blocked
