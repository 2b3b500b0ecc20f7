"""Sphere-sphere contact forces over the full neighbour list.

One thread per sphere: it sums the force and torque of all its contacts on itself and updates
the tangential springs of its own slots. Glued (kinematic) grains are computed too, so that the
force they transmit to the disc is known; their inverse mass is 0, so m* is the free grain's mass.
"""

import functools

import warp as wp

from splitcell.kernels.kinds import KIND_DISC, KIND_FREE

from .contact_law import ContactParams, contact_energy, hertz_mindlin
from .periodic import min_image

wp.set_module_options({"enable_backward": False})


@functools.cache
def make_sphere_contacts(audit: bool, periodic: bool = False):
    """The pair kernel, with (audit=True) or without the energy bookkeeping compiled in; the
    periodic variant takes the minimum image of every pair vector (box: kernels/periodic.py)."""

    @wp.kernel(module="unique", enable_backward=False)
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
        nbr_live: wp.array(dtype=wp.uint8),
        dt: float,
        force: wp.array(dtype=wp.vec3),
        torque: wp.array(dtype=wp.vec3),
        contact_count: wp.array(dtype=wp.int32),
        max_overlap: wp.array(dtype=float),
        kind: wp.array(dtype=wp.int32),
        e_diss: wp.array(dtype=wp.float64),
        e_work: wp.array(dtype=wp.float64),
        e_stored: wp.array(dtype=float),
        f_prev: wp.array(dtype=wp.vec3),
        t_prev: wp.array(dtype=wp.vec3),
        inv_inertia: wp.array(dtype=float),
        gravity: wp.vec3,
        box: wp.vec3,
    ):
        i = wp.tid()
        n_spheres = x.shape[0]
        xi = x[i]
        vi = v[i]
        wi = w[i]
        ri = radius[i]
        imi = inv_mass[i]
        f = wp.vec3(0.0)
        t = wp.vec3(0.0)
        nc = int(0)
        ov = float(0.0)
        diss = float(0.0)
        stored = float(0.0)
        work = float(0.0)
        for s in range(wp.min(nbr_count[i], capacity)):
            slot = s * n_spheres + i
            j = nbr_idx[slot]
            d = xi - x[j]
            if wp.static(periodic):
                d = min_image(d, box)
            rj = radius[j]
            dist = wp.length(d)
            delta = ri + rj - dist
            live = nbr_live[slot] != wp.uint8(0)
            if delta <= 0.0 or dist == 0.0:
                if live:
                    nbr_live[slot] = wp.uint8(0)  # separated: the contact and its history end
                continue
            n = d / dist
            ci = -(ri - 0.5 * delta) * n  # lever arm from centre i to the contact point
            cj = (rj - 0.5 * delta) * n
            v_rel = vi + wp.cross(wi, ci) - v[j] - wp.cross(w[j], cj)
            r_eff = ri * rj / (ri + rj)
            m_eff = 1.0 / (imi + inv_mass[j])
            xi_old = wp.vec3(0.0)
            if live:
                xi_old = nbr_hist[slot]
            else:
                nbr_live[slot] = wp.uint8(1)  # a new contact starts from a zero spring
            fc, xi_new, fn = hertz_mindlin(params, n, delta, r_eff, m_eff, v_rel, xi_old, dt)
            nbr_hist[slot] = xi_new
            if wp.static(audit):
                # each pair is seen by both of its spheres: half of its energy to each
                # the dissipation is taken at the mid-step relative velocity, the one whose
                # product with the force gives the kinetic-energy change of symplectic Euler
                # (free spheres: v + a dt / 2 with the previous step's acceleration)
                vb = v_rel
                if kind[i] == KIND_FREE:
                    wb = wi + 0.5 * dt * inv_inertia[i] * t_prev[i]
                    vb = vb + 0.5 * dt * (f_prev[i] * imi + gravity) + wp.cross(wb - wi, ci)
                if kind[j] == KIND_FREE:
                    wbj = 0.5 * dt * inv_inertia[j] * t_prev[j]
                    vb = vb - 0.5 * dt * (f_prev[j] * inv_mass[j] + gravity) - wp.cross(wbj, cj)
                dis, st = contact_energy(params, n, delta, r_eff, v_rel, vb, xi_old, xi_new, fc, dt)
                diss += 0.5 * dis
                stored += 0.5 * st
                if kind[i] == KIND_DISC:  # a grain glued to the disc: the disc works on the free one
                    work -= wp.dot(fc, vi + wp.cross(wi, ci)) * dt
            f += fc
            t += wp.cross(ci, fc)
            nc += 1
            ov = wp.max(ov, delta)
        force[i] = f
        torque[i] = t
        contact_count[i] = nc
        max_overlap[i] = ov
        if wp.static(audit):
            e_diss[i] = e_diss[i] + wp.float64(diss)
            e_work[i] = e_work[i] + wp.float64(work)
            e_stored[i] = stored

    return sphere_contacts
