"""Material constants and small helpers shared by the contact and clump tests (SI units)."""

import math

from splitcell.contact import alpha_for_restitution, effective_modulus, effective_shear_modulus
from splitcell.model import Material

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
