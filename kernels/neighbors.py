"""Verlet neighbour lists with a skin, built from a hash grid, carrying contact history.

The list is *full*: pair (i, j) appears in the slots of i and of j, so each thread owns the
force on its own sphere and the tangential spring of its own slots (no atomics, deterministic).
Slots are fixed-capacity (`capacity` per sphere); a sphere with more candidates raises the
overflow counter with the count it needed, and the host grows the buffers and rebuilds: no
neighbour is ever dropped.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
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
    old_capacity: int,
    new_count: wp.array(dtype=wp.int32),
    new_idx: wp.array(dtype=wp.int32),
    new_hist: wp.array(dtype=wp.vec3),
    overflow: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    xi = x[i]
    ri = radius[i]
    ki = kind[i]
    bi = body[i]
    query = wp.hash_grid_query(grid, xi, ri + r_max + skin)
    j = int(0)
    count = int(0)
    n_old = old_count[i]
    while wp.hash_grid_query_next(query, j):
        if j == i:
            continue
        kj = kind[j]
        if ki != 0 and ki != 3 and kj != 0 and kj != 3:
            continue  # two glued grains never interact
        if body[j] == bi:
            continue  # members of one clump never interact
        cut = ri + radius[j] + skin
        d = x[j] - xi
        if wp.dot(d, d) < cut * cut:
            if count < capacity:
                h = wp.vec3(0.0)
                for s in range(n_old):
                    if old_idx[i * old_capacity + s] == j:
                        h = old_hist[i * old_capacity + s]
                new_idx[i * capacity + count] = j
                new_hist[i * capacity + count] = h
            count += 1
    new_count[i] = count
    if count > capacity:
        wp.atomic_max(overflow, 0, count)
