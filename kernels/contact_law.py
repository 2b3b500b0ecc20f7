"""Hertz-Mindlin contact law with Cundall-Strack tangential history, as Warp functions.

One pure function serves sphere-sphere and sphere-wall contacts: the caller supplies the
geometry (normal, overlap, lever arms) and the relative velocity at the contact point; the law
returns the force on the first body and updates its tangential spring in place.

Conventions (all SI):
- n points from the second body towards the first; overlap delta > 0 in contact.
- F_n = k_n delta^(3/2) - eta_n v_n, k_n = 4/3 E* sqrt(R*), clamped at F_n >= 0 (no cohesion).
- eta_n = alpha sqrt(m* k_n) delta^(1/4): the Hertzian dashpot. alpha is calibrated on the host
  (splitcell.contact) so that the clamped law returns the asked restitution exactly.
- Mindlin tangential stiffness S_t = 8 G* sqrt(R* delta), damping alpha sqrt(2/3 S_t m*).
- The tangential spring xi integrates the tangential relative velocity, is rotated onto the
  current tangent plane each step (magnitude kept), and is rescaled so |S_t xi| <= mu F_n.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.struct
class ContactParams:
    """Material constants of one pair type (grain-grain or grain-wall)."""

    e_star: float  # effective Young's modulus E*, Pa
    g_star: float  # effective shear modulus G*, Pa
    alpha: float  # dimensionless dashpot constant from the restitution
    mu: float  # sliding friction coefficient


@wp.func
def rotate_spring(xi: wp.vec3, n: wp.vec3):
    """Project the spring onto the tangent plane of normal n, keeping its length."""
    mag = wp.length(xi)
    if mag == 0.0:
        return xi
    t = xi - wp.dot(xi, n) * n
    tl = wp.length(t)
    if tl > 0.0:
        return t * (mag / tl)
    return wp.vec3(0.0)


@wp.func
def hertz_mindlin(
    p: ContactParams,
    n: wp.vec3,
    delta: float,
    r_eff: float,
    m_eff: float,
    v_rel: wp.vec3,
    xi_old: wp.vec3,
    dt: float,
):
    """Force on body 1 and the updated tangential spring.

    v_rel is the velocity of body 1 relative to body 2 at the contact point, m/s.
    Returns (force, new spring, normal force magnitude).
    """
    sd = wp.sqrt(r_eff * delta)
    k_n = 4.0 / 3.0 * p.e_star * wp.sqrt(r_eff)
    v_n = wp.dot(v_rel, n)
    eta_n = p.alpha * wp.sqrt(m_eff * k_n) * wp.sqrt(wp.sqrt(delta))
    fn = k_n * delta * wp.sqrt(delta) - eta_n * v_n
    fn = wp.max(fn, 0.0)

    v_t = v_rel - v_n * n
    s_t = 8.0 * p.g_star * sd
    xi = rotate_spring(xi_old, n) + v_t * dt
    eta_t = p.alpha * wp.sqrt(2.0 / 3.0 * s_t * m_eff)
    ft = -s_t * xi - eta_t * v_t
    ft_max = p.mu * fn
    ft_mag = wp.length(ft)
    if ft_mag > ft_max:
        # sliding: the spring is rescaled so that its force alone equals the Coulomb limit
        xl = wp.length(xi)
        if xl > 0.0 and s_t > 0.0:
            xi = xi * (ft_max / (s_t * xl))
            ft = -s_t * xi
        else:
            ft = ft * (ft_max / ft_mag)
    return fn * n + ft, xi, fn


@wp.func
def contact_energy(
    p: ContactParams,
    n: wp.vec3,
    delta: float,
    r_eff: float,
    v_rel: wp.vec3,
    v_mid: wp.vec3,
    xi_old: wp.vec3,
    xi_new: wp.vec3,
    force: wp.vec3,
    dt: float,
):
    """Energy bookkeeping of one contact over one step (for the energy audit).

    v_rel is the relative velocity the force law saw; v_mid its estimate at mid-step, used for
    the work terms (the normal part of v_mid for the dashpot, its tangential part for F_t).

    Returns (dissipated energy in the step, elastic energy stored after it), J:
    normal: the non-elastic part of F_n times the approach, -(F_n - k_n delta^1.5) v_n dt;
    tangential: the work of F_t on the slip, -F_t . v_t dt, minus the rise of the spring energy
    1/2 S_t |xi|^2 (which includes what sliding cuts off the spring, and the change of S_t with
    the overlap, a non-conservative part of the Mindlin total-form spring);
    stored: 2/5 k_n delta^(5/2) + 1/2 S_t |xi|^2.
    """
    k_n = 4.0 / 3.0 * p.e_star * wp.sqrt(r_eff)
    v_n = wp.dot(v_mid, n)
    fn = wp.dot(force, n)
    fe = k_n * delta * wp.sqrt(delta)
    d_n = -(fn - fe) * v_n * dt
    # the spring grew by the tangential v_rel dt (what the law integrated); F_t works on v_mid
    v_t = v_mid - v_n * n
    ft = force - fn * n
    s_t = 8.0 * p.g_star * wp.sqrt(r_eff * delta)
    # the spring's stiffness follows the overlap (S_t ~ sqrt(delta)), so its energy also changes
    # without work; the previous step's stiffness (overlap delta + v_n dt) books that change here
    s_prev = 8.0 * p.g_star * wp.sqrt(r_eff * wp.max(delta + wp.dot(v_rel, n) * dt, 0.0))
    xr = rotate_spring(xi_old, n)
    d_t = -wp.dot(ft, v_t) * dt - 0.5 * (s_t * wp.dot(xi_new, xi_new) - s_prev * wp.dot(xr, xr))
    stored = 0.4 * fe * delta + 0.5 * s_t * wp.dot(xi_new, xi_new)
    return d_n + d_t, stored
