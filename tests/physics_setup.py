"""Material constants and small helpers shared by the contact and clump tests (SI units)."""

import math

import numpy as np

from splitcell.contact import alpha_for_restitution, effective_modulus, effective_shear_modulus
from splitcell.model import Material
from splitcell.order import order_parameters, order_tensor

YOUNG, POISSON, DENSITY = 1e7, 0.3, 1000.0
YOUNG_WALL = 5e7  # a stiffer wall, so that a mix-up of grain and wall constants shows
GRAV = 9.81

E_STAR = effective_modulus(YOUNG, POISSON, YOUNG, POISSON)
G_STAR = effective_shear_modulus(YOUNG, POISSON, YOUNG, POISSON)
E_STAR_WALL = effective_modulus(YOUNG, POISSON, YOUNG_WALL, POISSON)
G_STAR_WALL = effective_shear_modulus(YOUNG, POISSON, YOUNG_WALL, POISSON)


def make_material(e: float, mu: float, mu_wall: float) -> Material:
    """The test material with restitution e and friction coefficients mu (grain) and mu_wall."""
    return Material(
        density=DENSITY, e_star=E_STAR, g_star=G_STAR, e_star_wall=E_STAR_WALL, g_star_wall=G_STAR_WALL,
        alpha=alpha_for_restitution(e), friction=mu, wall_friction=mu_wall,
    )


def k_n(e_star: float, r_eff: float) -> float:
    """Hertz stiffness 4/3 E* sqrt(R*), N/m^1.5."""
    return 4.0 / 3.0 * e_star * math.sqrt(r_eff)


def true_order(theta_deg, s_phi_deg, s_psi_deg) -> dict:
    """S, D, theta of a generating distribution of axes at theta to the flow with Gaussian
    spreads s_phi (in plane) and s_psi (out of plane), degrees, from its exact second moments
    (<cos^2 phi> = (1 + a cos 2 theta)/2 with a = exp(-2 s_phi^2), and likewise for psi)."""
    a = math.exp(-2 * math.radians(s_phi_deg) ** 2)
    c2 = 0.5 * (1 + math.exp(-2 * math.radians(s_psi_deg) ** 2))
    t2 = math.radians(2 * theta_deg)
    m = np.array([[c2 * (1 + a * math.cos(t2)) / 2, c2 * a * math.sin(t2) / 2, 0.0],
                  [c2 * a * math.sin(t2) / 2, c2 * (1 - a * math.cos(t2)) / 2, 0.0],
                  [0.0, 0.0, 1 - c2]])
    return order_parameters(order_tensor(m))
