"""Verlet neighbour lists with a skin, built from a hash grid, carrying contact history.

The list is *full*: pair (i, j) appears in the slots of i and of j, so each thread owns the
force on its own sphere and the tangential spring of its own slots (no atomics, deterministic).

Layout: slot-major, entry s of sphere i at s * n + i (n spheres). A warp of 32 consecutive
spheres then reads slot s of all of them from consecutive addresses (coalesced), and the
layout does not depend on the capacity. Slots are fixed-capacity (`capacity` per sphere); a
sphere with more candidates raises the overflow counter with the count it needed, and the host
grows the buffers and rebuilds: no neighbour is ever dropped.

Each slot has a spring `hist` and a flag `live` (1: the pair touched at the last step, so hist
holds its spring; 0: hist is stale and the next contact starts from a zero spring). The flag
saves reading and clearing the spring of the many slots that are not touching.

Walls: at each build, `wall_candidates` marks (bit k of wall_mask[i]) the walls a sphere can
reach before the next build; the wall kernel queries only those.
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_CLUMP, KIND_DISC, KIND_FREE, KIND_STATIC

wp.set_module_options({"enable_backward": False})


@wp.func
def _scan(
    grid: wp.uint64, xq: wp.vec3, reach: float, i: int, n: int, ri: float, ki: int, bi: int, skin: float,
    x: wp.array(dtype=wp.vec3), radius: wp.array(dtype=float), kind: wp.array(dtype=wp.int32),
    body: wp.array(dtype=wp.int32), capacity: int, n_old: int,
    old_idx: wp.array(dtype=wp.int32), old_hist: wp.array(dtype=wp.vec3), old_live: wp.array(dtype=wp.uint8),
    new_idx: wp.array(dtype=wp.int32), new_hist: wp.array(dtype=wp.vec3), new_live: wp.array(dtype=wp.uint8),
    count_in: int,
):
    """Neighbours of sphere i found around the query point xq (xi or one of its periodic images),
    appended after count_in; returns the new count."""
    count = count_in
    query = wp.hash_grid_query(grid, xq, reach)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j == i:
            continue
        kj = kind[j]
        if ki != KIND_FREE and ki != KIND_CLUMP and kj != KIND_FREE and kj != KIND_CLUMP:
            continue  # two glued grains never interact
        if body[j] == bi:
            continue  # members of one clump never interact
        cut = ri + radius[j] + skin
        d = x[j] - xq
        if wp.dot(d, d) < cut * cut:
            if count < capacity:
                live = wp.uint8(0)
                for s in range(n_old):
                    o = s * n + i
                    if old_idx[o] == j and old_live[o] != wp.uint8(0):
                        new_hist[count * n + i] = old_hist[o]
                        live = wp.uint8(1)
                new_idx[count * n + i] = j
                new_live[count * n + i] = live
            count += 1
    return count


@functools.cache
def make_build_neighbors(periodic: bool):
    """The build kernel; the periodic variant also queries the periodic images of a sphere that
    lies within reach of a periodic face (the hash grid itself is not periodic). Pair distances
    are taken to the image that was queried; the box is more than twice the cut-off long in every
    periodic direction (checked on the host), so a neighbour is in reach of one image only."""

    @wp.kernel(module="unique", enable_backward=False)
    def build_neighbors(
        grid: wp.uint64,
        x: wp.array(dtype=wp.vec3),
        radius: wp.array(dtype=float),
        kind: wp.array(dtype=wp.int32),
        body: wp.array(dtype=wp.int32),
        r_max: float,
        skin: float,
        capacity: int,
        old_count: wp.array(dtype=wp.int32),
        old_idx: wp.array(dtype=wp.int32),
        old_hist: wp.array(dtype=wp.vec3),
        old_live: wp.array(dtype=wp.uint8),
        new_count: wp.array(dtype=wp.int32),
        new_idx: wp.array(dtype=wp.int32),
        new_hist: wp.array(dtype=wp.vec3),
        new_live: wp.array(dtype=wp.uint8),
        alert: int,
        need: wp.array(dtype=wp.int32),
        go: wp.array(dtype=wp.int32),
        box: wp.vec3,
    ):
        """The neighbours of every sphere into the new_* buffers. need[0] rises to the largest count
        above `alert` (the host grows the capacity before it runs out); a count above the capacity
        clears go[0]: the list is incomplete and must not be committed."""
        i = wp.tid()
        n = x.shape[0]
        xi = x[i]
        ri = radius[i]
        reach = ri + r_max + skin
        n_old = old_count[i]
        args_k = kind[i]
        args_b = body[i]
        count = _scan(grid, xi, reach, i, n, ri, args_k, args_b, skin, x, radius, kind, body, capacity, n_old,
                      old_idx, old_hist, old_live, new_idx, new_hist, new_live, 0)
        if wp.static(periodic):
            # images shifted toward the far face when xi is within reach of a near one
            sx = float(0.0)
            sy = float(0.0)
            if box[0] > 0.0:
                if xi[0] < reach:
                    sx = box[0]
                elif xi[0] > box[0] - reach:
                    sx = -box[0]
            if box[1] > 0.0:
                if xi[1] < reach:
                    sy = box[1]
                elif xi[1] > box[1] - reach:
                    sy = -box[1]
            if sx != 0.0:
                count = _scan(grid, xi + wp.vec3(sx, 0.0, 0.0), reach, i, n, ri, args_k, args_b, skin, x, radius, kind,
                              body, capacity, n_old, old_idx, old_hist, old_live, new_idx, new_hist, new_live, count)
            if sy != 0.0:
                count = _scan(grid, xi + wp.vec3(0.0, sy, 0.0), reach, i, n, ri, args_k, args_b, skin, x, radius, kind,
                              body, capacity, n_old, old_idx, old_hist, old_live, new_idx, new_hist, new_live, count)
            if sx != 0.0 and sy != 0.0:
                count = _scan(grid, xi + wp.vec3(sx, sy, 0.0), reach, i, n, ri, args_k, args_b, skin, x, radius, kind,
                              body, capacity, n_old, old_idx, old_hist, old_live, new_idx, new_hist, new_live, count)
        new_count[i] = count
        if count > alert:
            wp.atomic_max(need, 0, count)
            if count > capacity:
                go[0] = 0

    return build_neighbors


build_neighbors = make_build_neighbors(False)


@wp.kernel
def commit_neighbors(
    go: wp.array(dtype=wp.int32),
    capacity: int,
    src_count: wp.array(dtype=wp.int32),
    src_idx: wp.array(dtype=wp.int32),
    src_hist: wp.array(dtype=wp.vec3),
    src_live: wp.array(dtype=wp.uint8),
    count: wp.array(dtype=wp.int32),
    idx: wp.array(dtype=wp.int32),
    hist: wp.array(dtype=wp.vec3),
    live: wp.array(dtype=wp.uint8),
    x: wp.array(dtype=wp.vec3),
    x_ref: wp.array(dtype=wp.vec3),
):
    """Copy a complete new list (go[0] != 0) over the current one; the reference positions of
    the displacement test become the current ones (a kernel, not a memcpy: graph bodies then
    hold kernels and the hash grid's own operations only)."""
    i = wp.tid()
    x_ref[i] = x[i]
    if go[0] == 0:
        return
    n = count.shape[0]
    c = src_count[i]
    count[i] = c
    for s in range(wp.min(c, capacity)):
        o = s * n + i
        idx[o] = src_idx[o]
        live[o] = src_live[o]
        if src_live[o] != wp.uint8(0):
            hist[o] = src_hist[o]


@wp.kernel
def finish_build(go: wp.array(dtype=wp.int32), rebuild: wp.array(dtype=wp.int32), builds: wp.array(dtype=wp.int32)):
    rebuild[0] = 0
    if go[0] != 0:
        builds[0] = builds[0] + 1


@wp.kernel
def halt_on_rebuild(rebuild: wp.array(dtype=wp.int32), go: wp.array(dtype=wp.int32)):
    """Graph mode "split": a step that raised the rebuild flag stops the replay (the host rebuilds)."""
    if rebuild[0] != 0:
        go[0] = 0


@wp.kernel
def wall_candidates(
    meshes: wp.array(dtype=wp.uint64),
    wall_rotating: wp.array(dtype=wp.int32),
    wall_centre: wp.array(dtype=wp.vec3),
    wall_bounds: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    skin: float,
    wall_mask: wp.array(dtype=wp.int32),
    wall_hist: wp.array(dtype=wp.vec3),
    wall_count: wp.array(dtype=wp.int32),
):
    """Bit k of wall_mask[i]: wall k may touch sphere i before the next build (no sphere moves
    more than skin / 2 in between). Static walls: the mesh lies within r + skin. Rotating walls
    (any pose): the sphere is inside the wall's swept volume grown by r + skin; wall_bounds[k] =
    (z_min, z_max, rho_max) of the mesh about its axis. Springs of walls out of reach are cleared."""
    i = wp.tid()
    n_walls = meshes.shape[0]
    mask = int(0)
    k_i = kind[i]
    if k_i != KIND_DISC and k_i != KIND_STATIC:  # glued grains ride on their wall
        xi = x[i]
        reach = radius[i] + skin
        for k in range(n_walls):
            hit = bool(False)
            if wall_rotating[k] != 0:
                b = wall_bounds[k]
                rel = xi - wall_centre[k]
                rho = wp.sqrt(rel[0] * rel[0] + rel[1] * rel[1])
                hit = xi[2] > b[0] - reach and xi[2] < b[1] + reach and rho < b[2] + reach
            else:
                q = wp.mesh_query_point_no_sign(meshes[k], xi - wall_centre[k], reach)
                hit = q.result
            if hit:
                mask = mask | (1 << k)
            else:
                wall_hist[i * n_walls + k] = wp.vec3(0.0)
    wall_mask[i] = mask
    if mask == 0:
        wall_count[i] = 0
