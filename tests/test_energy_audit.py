"""Energy audit: the contact kernels' dissipation accounts for the kinetic energy lost in impacts,
and the audit kernels are separate variants that plain runs never compile."""

import math

import numpy as np
import pytest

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


def test_driven_cell_energy_balance_closes(tmp_path):
    """A tiny driven cell (settling grains, glued disc, walls): the disc's work equals the
    dissipation plus the changes of kinetic, potential and elastic energy within 1% (the issue's
    target; measured -0.15% here and -0.02% on scenes/quick.yaml)."""
    from pathlib import Path

    from splitcell.runner import Runner
    from splitcell.scene import parse_scene

    tiny = Path(__file__).resolve().parent / "data" / "tiny.yaml"
    text = tiny.read_text().replace("    time: 0.02", "    time: 0.1").replace("    every: 0.01", "    every: null")
    scene = parse_scene(text + "measurements:\n  energy_audit: true\n", tiny)
    s = Runner(scene, tmp_path, device="cpu", progress=False).run()
    ea = s["energy_audit"]
    assert ea["wall_work_J"] > 0 and ea["dissipated_J"] > 0
    assert abs(ea["residual_over_work"]) < 0.01
