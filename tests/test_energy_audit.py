"""Energy audit: the contact kernels' dissipation accounts for the kinetic energy lost in impacts,
and the audit kernels are separate variants that plain runs never compile."""

import math

import numpy as np
import pytest
import warp as wp

from splitcell.contact import alpha_for_restitution, effective_modulus, effective_shear_modulus, hertz_contact_time
from splitcell.model import Contacts, Material, ModelBuilder, State
from splitcell.solver import Stepper, energy_terms, kinetic_energy

E, NU, RHO, R = 1e7, 0.3, 1000.0, 1e-3


def material(e: float, mu: float) -> Material:
    es, gs = effective_modulus(E, NU, E, NU), effective_shear_modulus(E, NU, E, NU)
    return Material(density=RHO, e_star=es, g_star=gs, e_star_wall=es, g_star_wall=gs,
                    alpha=alpha_for_restitution(e), friction=mu, wall_friction=mu)


@pytest.mark.parametrize("e, mu, v_side", [(0.5, 0.5, 0.0), (0.3, 0.5, 0.3), (0.7, 0.2, 0.4)])
def test_impact_dissipation_equals_kinetic_energy_lost(device, e, mu, v_side):
    """Head-on and oblique frictional impacts at dt = t_c/100: the accounted dissipation (dashpots,
    sliding) equals the kinetic energy lost within 1% of the initial kinetic energy (the audit's
    target; the integrator's own error is O(dt/t_c) = 1%)."""
    mat = material(e, mu)
    b = ModelBuilder(mat, gravity=(0.0, 0.0, 0.0))
    b.add_spheres([[0, 0, 0], [2.0001 * R, 0.5 * R, 0]], R)
    m = b.finalize(device)
    s, c = State(m), Contacts(m, audit=True)
    v0 = 0.5
    s.v.assign(np.array([[v0, v_side, 0], [-v0, 0, 0]], np.float32))
    mass = RHO * 4 / 3 * math.pi * R**3
    tc = hertz_contact_time(mat.e_star, R / 2, mass / 2, 2 * v0)
    st = Stepper(m, dt=tc / 100, skin=0.2 * R, audit=True)
    ke0 = kinetic_energy(m, s)
    st.step(s, c, 400)
    assert int(c.pair_count.numpy().sum()) == 0  # separated again: nothing stored
    ke1 = kinetic_energy(m, s)
    work, diss, stored = energy_terms(c)
    assert work == 0.0 and stored == 0.0
    assert ke0 - ke1 > 0.2 * ke0  # the impact really dissipated
    assert abs(ke0 - ke1 - diss) < 0.01 * ke0


def test_audit_variant_is_a_separate_kernel():
    from splitcell.kernels.spheres import make_sphere_contacts

    plain, audit = make_sphere_contacts(False), make_sphere_contacts(True)
    assert plain is not audit and plain.module is not audit.module
    assert make_sphere_contacts(False) is plain  # cached: one compile per variant
