"""The plane Couette measurement end to end on a synthetic run: synthetic grain states through the
real couette.Sampler (into a real HDF5Writer file), synthetic plate stresses in /series, and
couette_analysis.analyze_couette.

The state is built from physics in the lab frame (x flow, y vorticity, z gradient): the bottom
plate moves at -V, the top at +V, so v_x(z) = -V + 2 V (z - z_b) / h, a shear rate 2 V / h; the
grains' axes lie in the (x, z) plane of the flow direction t = v/|v| and the extensional axis
of the strain-rate tensor (from finite differences of the velocity field), at theta_0 from t
toward that axis (+theta_0) or away from it (-theta_0). The plates carry a normal stress sigma
(8% above the target pressure P: the analysis must use the measured stress) and a shear
stress mu sigma (both walls, 1% noise). The analysis must return the shear rate, the inertial
number gamma_dot d sqrt(rho / sigma), theta_av with its sign (positive toward the extensional
axis), S of the generating distribution and mu.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from splitcell.cells.couette import Sampler
from splitcell.model import KIND_PLATE_BOTTOM, KIND_PLATE_TOP
from splitcell.cells.couette_analysis import analyze_couette
from splitcell.io.hdf5 import HDF5Writer
from splitcell.scene import parse_scene, scene_to_yaml
from physics_setup import true_order

DATA = Path(__file__).parent / "data"
SCENE = parse_scene((DATA / "tiny_couette.yaml").read_text(), DATA / "tiny_couette.yaml")
C = SCENE.geometry.couette
D = SCENE.particles.diameter
RHO = SCENE.material.density
H_GAP = 0.012  # gap between the plates' surfaces, m
V = 0.05  # wall speed, m/s: shear rate 2 V / h = 8.33 1/s
MU = 0.35  # wall friction of the synthetic stresses
SIGMA_OVER_P = 1.08  # the synthetic walls' normal stress is 8% above the target P (the analysis must use the measured one)
N_GRAINS = 3000
N_SAMPLES = 16
THETA, S_PHI, S_PSI = 12.0, 15.0, 10.0  # deg: angle toward the extensional axis, in-plane and out-of-plane spread


def velocity_x(z):
    return -V + 2 * V * z / H_GAP


def frames(z):
    """Flow direction t and the unit normal n (in the flow-gradient plane) on the extensional
    side of t, from central differences of v = (v_x(z), 0, 0) in the (x, z) plane."""
    h = 1e-7
    dvx_dz = (velocity_x(z + h) - velocity_x(z - h)) / (2 * h)
    t = np.column_stack([np.sign(velocity_x(z)), np.zeros(len(z))])  # (x, z) components
    ext = np.zeros((len(z), 2))
    for i, g in enumerate(dvx_dz):
        lam, vec = np.linalg.eigh(np.array([[0.0, 0.5 * g], [0.5 * g, 0.0]]))  # E in (x, z)
        ext[i] = vec[:, 1]
    ext *= np.sign(np.sum(ext * t, 1))[:, None]
    n = ext - np.sum(ext * t, 1)[:, None] * t
    return t, n / np.linalg.norm(n, axis=1, keepdims=True)


def write_run(path: Path, theta: float, seed: int) -> Path:
    rng = np.random.default_rng(seed)
    # the least of a Simulation that the Sampler reads: one plate sphere each, centred d/2 outside
    # the gap, so that cells.couette.plate_surfaces puts the plate surfaces at z = 0 and H_GAP
    model = SimpleNamespace(host_kind=np.array([KIND_PLATE_BOTTOM, KIND_PLATE_TOP]),
                            host_x0=np.array([[0.0, 0.0, -0.5 * D], [0.0, 0.0, H_GAP + 0.5 * D]]))
    state = SimpleNamespace(plate=SimpleNamespace(numpy=lambda: np.zeros(4)))
    sim = SimpleNamespace(scene=SCENE, model=model, state=state, fill_height=H_GAP, wall_speed=V)
    smp = Sampler(SCENE, sim)
    series = {"time": "s", "phase": "1", "gap": "m", "plate_vz_rms": "m/s", "normal_stress_top": "Pa", "normal_stress_bottom": "Pa",
              "shear_stress_top": "Pa", "shear_stress_bottom": "Pa"}
    path.mkdir(parents=True, exist_ok=True)
    h5 = HDF5Writer(path / "run.h5", static={}, provenance={"scene_yaml": scene_to_yaml(SCENE)}, series=series)
    t_drive, dt = 0.1, 1e-5
    h5.set_attrs("measure", {**smp.attrs(), "drive_start_s": t_drive})
    P = C.pressure * SIGMA_OVER_P
    for i in range(N_SAMPLES):
        time = t_drive + 0.01 * (i + 1)
        step = int(round(time / dt))
        x = np.column_stack([rng.uniform(0, C.length, N_GRAINS), rng.uniform(0, C.width, N_GRAINS),
                             rng.uniform(0.5 * D, H_GAP - 0.5 * D, N_GRAINS)])
        v = np.zeros((N_GRAINS, 3))
        v[:, 0] = velocity_x(x[:, 2]) + 0.1 * V * rng.standard_normal(N_GRAINS)
        v[:, 1:] = 0.05 * V * rng.standard_normal((N_GRAINS, 2))
        t, n = frames(x[:, 2])
        phi = np.radians(theta + S_PHI * rng.standard_normal(N_GRAINS))
        psi = np.radians(S_PSI * rng.standard_normal(N_GRAINS))
        a_t, a_n, a_y = np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)
        axes = np.zeros((N_GRAINS, 3))
        axes[:, 0] = a_t * t[:, 0] + a_n * n[:, 0]
        axes[:, 2] = a_t * t[:, 1] + a_n * n[:, 1]
        axes[:, 1] = a_y
        axes *= rng.choice([-1.0, 1.0], size=(N_GRAINS, 1))
        smp.sample(h5, step, time, 2 * V * (time - t_drive) / H_GAP, x.astype(np.float32), v.astype(np.float32),
                   axes.astype(np.float32), None)
        for k in range(5):  # five series rows per sample
            s_row = step - 4 + k
            h5.append(s_row, {
                "time": s_row * dt, "phase": 1.0, "gap": H_GAP, "plate_vz_rms": 1e-4,
                "normal_stress_top": P * (1 + 0.01 * rng.standard_normal()), "normal_stress_bottom": P * (1 + 0.01 * rng.standard_normal()),
                "shear_stress_top": MU * P * (1 + 0.01 * rng.standard_normal()), "shear_stress_bottom": MU * P * (1 + 0.01 * rng.standard_normal()),
            })
    h5.close()
    (path / "summary.json").write_text(json.dumps({"scene": SCENE.name, "device": "synthetic", "couette": {"plate_mass_kg": 1e-3}}))
    return path


@pytest.fixture(scope="module")
def couette_results(tmp_path_factory):
    return {th: analyze_couette(write_run(tmp_path_factory.mktemp(f"c{th:+.0f}"), th, seed=7 if th > 0 else 8), plots=False)
            for th in (THETA, -THETA)}


def within(q, truth, k=4.0):
    assert q["value"] is not None and q["error"] is not None and q["error"] > 0, q
    assert abs(q["value"] - truth) <= k * q["error"], (q, truth)


@pytest.mark.parametrize("theta", [THETA, -THETA])
def test_couette_analysis_recovers_the_synthetic_run(couette_results, theta):
    """Shear rate 2 V / h, I = gamma_dot d sqrt(rho / sigma) with the measured sigma, mu, S and theta_av
    with its sign, each within 4 block errors (a false failure is a 1e-4 event). The errors are
    bounded too, so that a flipped frame cannot pass on a wide error: the shear rate's below 2%
    (0.1 V noise over ~10^4 grain samples per bin), theta's below theta/5 (the sign at 5 sigma),
    mu's below 1% (1% noise on 80 rows)."""
    c = couette_results[theta]["couette"]
    gd = 2 * V / H_GAP
    within(c["shear_rate_per_s"], gd)
    assert c["shear_rate_per_s"]["error"] < 0.02 * gd
    assert c["inertial_number"]["value"] == pytest.approx(c["shear_rate_per_s"]["value"] * D * math.sqrt(RHO / c["normal_stress_Pa"]["value"]), rel=1e-12)
    within(c["inertial_number"], gd * D * math.sqrt(RHO / (SIGMA_OVER_P * C.pressure)))
    within(c["normal_stress_Pa"], SIGMA_OVER_P * C.pressure)
    within(c["mu_wall"], MU)
    assert c["mu_wall"]["error"] < 0.01 * MU
    within(c["theta_av_deg"], theta)
    assert c["theta_av_deg"]["error"] < abs(theta) / 5
    assert np.sign(c["theta_av_deg"]["value"]) == np.sign(theta)
    within(c["S"], true_order(theta, S_PHI, S_PSI)["S"])
