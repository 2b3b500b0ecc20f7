"""Reductions for the run's time series: one launch per body kind (spheres, clumps) and one read
of SERIES_SLOTS numbers per series row (make_sphere_series, make_clump_series: contacts, kinetic
energy, largest overlap, order sums and, for a cell that asks, L_z), instead of copying every
sphere's state to the host. The *_angular_momentum_z kernels are L_z's own reductions
(Simulation.angular_momentum_z), which the row's folded sum reproduces bit for bit on the CPU.

Each thread walks the spheres (clumps) t, t + T, t + 2T, ... (coalesced) and adds its partial
sums into `out` with one atomic per quantity, so T (at most SERIES_THREADS) atomics meet on each
address. Sums are float64; the order of the atomics varies between launches on a GPU, so the
last digits of a sum may too.
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_FREE

wp.set_module_options({"enable_backward": False})

SERIES_THREADS = 32768

# out[] slots
TORQUE, KE, PAIRS, WALLS, OVERLAP = 0, 1, 2, 3, 4  # OVERLAP: the largest overlap (atomic max of float32 values, exact)
LL = 5  # six sums of l l over the clumps' axes: ff, fi, fz, ii, iz, zz (x, y, z here)
LZ = 11  # the free grains' angular momentum about the z axis, kg m^2/s (make_*_series(lz=True) only)
BUILDS = 12  # the neighbour-build counter (Contacts.build_counter, exact in float64), make_sphere_series only
SERIES_SLOTS = 13


# the L_z term of one body, the one expression of both the row's sum and L_z's own reduction
# (angular momentum about the z axis, the split-bottom cell's axis, kg m^2/s; positions hi + lo)


@wp.func
def sphere_lz(x: wp.vec3, x_lo: wp.vec3, v: wp.vec3, w: wp.vec3, inv_mass: float, radius: float):
    """A free sphere's m (x v_y - y v_x) + I w_z, I = 2/5 m r^2, in float64."""
    m = wp.float64(1.0 / inv_mass)
    px = wp.float64(x[0]) + wp.float64(x_lo[0])
    py = wp.float64(x[1]) + wp.float64(x_lo[1])
    r = wp.float64(radius)
    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0])) + wp.float64(0.4) * m * r * r * wp.float64(w[2])


@wp.func
def clump_lz(x: wp.vec3, x_lo: wp.vec3, v: wp.vec3, l: wp.vec3, inv_mass: float):
    """A clump's m (x v_y - y v_x) of the centre of mass plus the z component of its spin angular
    momentum about it (l, world frame), in float64."""
    m = wp.float64(1.0 / inv_mass)
    px = wp.float64(x[0]) + wp.float64(x_lo[0])
    py = wp.float64(x[1]) + wp.float64(x_lo[1])
    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0])) + wp.float64(l[2])


@functools.cache
def make_sphere_series(lz: bool):
    """The spheres' part of a series row in one launch (Stepper.series): sums over spheres of the
    disc torque accumulator, the free spheres' kinetic energy (translation and rotation, I = 2/5
    m r^2), pair and wall contact counts (pairs counted from both ends); the largest overlap goes
    into out[OVERLAP] (float64 of a float32 max: exact), the neighbour-build counter into
    out[BUILDS], and with lz=True the free spheres' L_z
    into out[LZ], each thread's partial sum taken in the order of sphere_angular_momentum_z with
    the same term (sphere_lz), so on the CPU the sum is bit for bit Simulation.angular_momentum_z's.
    lz=False compiles none of it (a scene whose cell has no L_z column reads no positions)."""

    @wp.kernel(module="unique", enable_backward=False)
    def sphere_series_row(
        n: int,
        threads: int,
        torque_acc: wp.array(dtype=float),
        x: wp.array(dtype=wp.vec3),
        x_lo: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        w: wp.array(dtype=wp.vec3),
        inv_mass: wp.array(dtype=float),
        radius: wp.array(dtype=float),
        kind: wp.array(dtype=wp.int32),
        pair_count: wp.array(dtype=wp.int32),
        wall_count: wp.array(dtype=wp.int32),
        max_overlap: wp.array(dtype=float),
        build_counter: wp.array(dtype=wp.int32),
        out: wp.array(dtype=wp.float64),
    ):
        t = wp.tid()
        if t == 0:
            out[BUILDS] = wp.float64(build_counter[0])
        stride = threads
        tq = wp.float64(0.0)
        ke = wp.float64(0.0)
        lzs = wp.float64(0.0)
        pairs = int(0)
        walls = int(0)
        ov = float(0.0)
        i = t
        while i < n:
            tq += wp.float64(torque_acc[i])
            if kind[i] == KIND_FREE:
                m = 1.0 / inv_mass[i]
                r = radius[i]
                u = v[i]
                om = w[i]
                ke += wp.float64(0.5 * m * wp.dot(u, u) + 0.2 * m * r * r * wp.dot(om, om))
                if wp.static(lz):
                    lzs += sphere_lz(x[i], x_lo[i], u, om, inv_mass[i], r)
            pairs += pair_count[i]
            walls += wall_count[i]
            ov = wp.max(ov, max_overlap[i])
            i += stride
        wp.atomic_add(out, TORQUE, tq)
        wp.atomic_add(out, KE, ke)
        wp.atomic_add(out, PAIRS, wp.float64(pairs))
        wp.atomic_add(out, WALLS, wp.float64(walls))
        wp.atomic_max(out, OVERLAP, wp.float64(ov))
        if wp.static(lz):
            wp.atomic_add(out, LZ, lzs)

    return sphere_series_row


@functools.cache
def make_clump_series(lz: bool):
    """The clumps' part of a series row: sums over clumps of the kinetic energy (m v^2 / 2 +
    w . L / 2) and of l l, l the clump's axis (body x) in the world frame, and with lz=True the
    clumps' L_z into out[LZ], each thread's partial sum in the order and with the term (clump_lz)
    of clump_angular_momentum_z (bit for bit on the CPU)."""

    @wp.kernel(module="unique", enable_backward=False)
    def clump_series_row(
        n: int,
        threads: int,
        body_x: wp.array(dtype=wp.vec3),
        body_x_lo: wp.array(dtype=wp.vec3),
        body_q: wp.array(dtype=wp.quat),
        body_v: wp.array(dtype=wp.vec3),
        body_w: wp.array(dtype=wp.vec3),
        body_l: wp.array(dtype=wp.vec3),
        body_inv_mass: wp.array(dtype=float),
        out: wp.array(dtype=wp.float64),
    ):
        t = wp.tid()
        stride = threads
        ke = wp.float64(0.0)
        lzs = wp.float64(0.0)
        s0 = wp.float64(0.0)
        s1 = wp.float64(0.0)
        s2 = wp.float64(0.0)
        s3 = wp.float64(0.0)
        s4 = wp.float64(0.0)
        s5 = wp.float64(0.0)
        i = t
        while i < n:
            u = body_v[i]
            ke += wp.float64(0.5 * wp.dot(u, u) / body_inv_mass[i] + 0.5 * wp.dot(body_w[i], body_l[i]))
            a = wp.normalize(wp.quat_rotate(body_q[i], wp.vec3(1.0, 0.0, 0.0)))
            ax = wp.float64(a[0])
            ay = wp.float64(a[1])
            az = wp.float64(a[2])
            s0 += ax * ax
            s1 += ax * ay
            s2 += ax * az
            s3 += ay * ay
            s4 += ay * az
            s5 += az * az
            if wp.static(lz):
                lzs += clump_lz(body_x[i], body_x_lo[i], u, body_l[i], body_inv_mass[i])
            i += stride
        wp.atomic_add(out, KE, ke)
        wp.atomic_add(out, LL + 0, s0)
        wp.atomic_add(out, LL + 1, s1)
        wp.atomic_add(out, LL + 2, s2)
        wp.atomic_add(out, LL + 3, s3)
        wp.atomic_add(out, LL + 4, s4)
        wp.atomic_add(out, LL + 5, s5)
        if wp.static(lz):
            wp.atomic_add(out, LZ, lzs)

    return clump_series_row


# angular momentum about the z axis (the split-bottom cell's axis): out[0], kg m^2/s


@wp.kernel
def sphere_angular_momentum_z(
    n: int,
    threads: int,
    x: wp.array(dtype=wp.vec3),
    x_lo: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    radius: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.float64),
):
    """Sum over the free spheres of sphere_lz."""
    t = wp.tid()
    lz = wp.float64(0.0)
    i = t
    while i < n:
        if kind[i] == KIND_FREE:
            lz += sphere_lz(x[i], x_lo[i], v[i], w[i], inv_mass[i], radius[i])
        i += threads
    wp.atomic_add(out, 0, lz)


@wp.kernel
def clump_angular_momentum_z(
    n: int,
    threads: int,
    body_x: wp.array(dtype=wp.vec3),
    body_x_lo: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_l: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    out: wp.array(dtype=wp.float64),
):
    """Sum over the clumps of clump_lz."""
    t = wp.tid()
    lz = wp.float64(0.0)
    i = t
    while i < n:
        lz += clump_lz(body_x[i], body_x_lo[i], body_v[i], body_l[i], body_inv_mass[i])
        i += threads
    wp.atomic_add(out, 0, lz)
