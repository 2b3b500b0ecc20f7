"""Sphere-sphere contact forces over the full neighbour list.

One thread per sphere: it sums the force and torque of all its contacts on itself and updates
the tangential springs of its own slots. Glued (kinematic) grains are computed too, so that the
force they transmit to the disc is known; their inverse mass is 0, so m* is the free grain's mass.
"""

import warp as wp

from .contact_law import ContactParams, hertz_mindlin

wp.set_module_options({"enable_backward": False})


@wp.kernel
def sphere_contacts(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    params: ContactParams,
    capacity: int,
    nbr_count: wp.array(dtype=wp.int32),
    nbr_idx: wp.array(dtype=wp.int32),
    nbr_hist: wp.array(dtype=wp.vec3),
    dt: float,
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
    contact_count: wp.array(dtype=wp.int32),
    max_overlap: wp.array(dtype=float),
):
    i = wp.tid()
    xi = x[i]
    vi = v[i]
    wi = w[i]
    ri = radius[i]
    imi = inv_mass[i]
    f = wp.vec3(0.0)
    t = wp.vec3(0.0)
    nc = int(0)
    ov = float(0.0)
    for s in range(nbr_count[i]):
        slot = i * capacity + s
        j = nbr_idx[slot]
        d = xi - x[j]
        rj = radius[j]
        dist = wp.length(d)
        delta = ri + rj - dist
        if delta <= 0.0 or dist == 0.0:
            nbr_hist[slot] = wp.vec3(0.0)  # separated: the contact and its history end
            continue
        n = d / dist
        ci = -(ri - 0.5 * delta) * n  # lever arm from centre i to the contact point
        cj = (rj - 0.5 * delta) * n
        v_rel = vi + wp.cross(wi, ci) - v[j] - wp.cross(w[j], cj)
        r_eff = ri * rj / (ri + rj)
        m_eff = 1.0 / (imi + inv_mass[j])
        fc, xi_new, fn = hertz_mindlin(params, n, delta, r_eff, m_eff, v_rel, nbr_hist[slot], dt)
        nbr_hist[slot] = xi_new
        f += fc
        t += wp.cross(ci, fc)
        nc += 1
        ov = wp.max(ov, delta)
    force[i] = f
    torque[i] = t
    contact_count[i] = nc
    max_overlap[i] = ov
