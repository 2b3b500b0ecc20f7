"""Negative Omega in the engine: the disc turns the other way and so does everything it drives.

The tiny cell driven from the start at Omega = +5 and -5 rad/s (ramp 5 ms, and -5 without a
ramp): the glued disc grains
sit at the disc pose, their azimuth advanced by Omega (t - ramp/2) (the ramp's angle) to float32
round-off of the positions (1e-9 m over r ~ 1e-2 m: 1e-6 rad); the free grains resting on the
disc (r < R_p - d, within 1.5 d of the bottom) are carried by the rough disc well inside the
shear zone (R_c ~ R_p): they turn with the sign of Omega at more than half its rate; the axial torque the
grains exert on the disc opposes its rotation (sign -Omega)."""

import math
from pathlib import Path

import numpy as np
import pytest

from splitcell.model import KIND_DISC, KIND_FREE
from splitcell.scene import parse_scene
from splitcell.simulation import Simulation

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("omega, ramp", [(5.0, 0.005), (-5.0, 0.005), (-5.0, 0.0)])
def test_negative_omega_turns_the_disc_and_the_grains_the_other_way(omega, ramp):
    text = (DATA / "tiny.yaml").read_text().replace("  omega: 5.0\n", f"  omega: {omega}\n")
    text = text.replace("  ramp: 0.005\n", f"  ramp: {ramp}\n")
    sc = parse_scene(text, "tiny.yaml")
    sim = Simulation(sc, "cpu")
    sim.start_drive(0.0)
    kind = sim.model.host_kind
    x0 = sim.model.host_x0.astype(np.float64)
    sim.stepper.step(sim.state, sim.contacts, 3000)  # grains fall onto the turning disc and settle
    sim.stepper.disc_torque(sim.contacts)  # reset
    sim.stepper.step(sim.state, sim.contacts, 1000)
    tz = sim.stepper.disc_torque(sim.contacts)
    t = sim.state.time
    x = sim.state.x.numpy().astype(np.float64)
    v = sim.state.v.numpy().astype(np.float64)
    disc = kind == KIND_DISC
    turned = np.arctan2(x[disc, 1], x[disc, 0]) - np.arctan2(x0[disc, 1], x0[disc, 0])
    want = omega * (t - 0.5 * sc.drive.ramp)
    np.testing.assert_allclose(np.angle(np.exp(1j * (turned - want))), 0.0, atol=1e-5)
    d = sc.particles.diameter
    r = np.hypot(x[:, 0], x[:, 1])
    on = (kind == KIND_FREE) & (r < 0.5 * sc.geometry.disc_diameter - d) & (x[:, 2] < 1.5 * d) & (r > d)
    assert on.sum() >= 10
    w_grains = (x[on, 0] * v[on, 1] - x[on, 1] * v[on, 0]) / r[on] ** 2
    print(f"Omega {omega}: mean grain omega {w_grains.mean():.3f} rad/s over {on.sum()} grains, disc torque {tz:.3e} N m")
    assert np.sign(w_grains.mean()) == np.sign(omega) and abs(w_grains.mean()) > 0.5 * abs(omega)
    assert np.sign(tz) == -np.sign(omega)
    assert math.isfinite(tz)
