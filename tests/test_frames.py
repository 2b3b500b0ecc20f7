"""The split-bottom measurement frame, end to end: synthetic grain states through the real
measure.Sampler (into a real HDF5Writer file) and analysis.analyze_run.

The states are built in Cartesian coordinates from physics, not from measure.py's frame: the
velocity field is v = omega(r) e_z x x with omega(r) = Omega (1/2 + 1/2 erf((R_c - r)/W)) (the
split-bottom profile, omega falls with r), and each sheared grain's axis lies in the plane of
the flow direction t = v/|v| and the extensional axis of the strain-rate tensor
E = (grad v + grad v^T)/2 (its eigenvector of the largest eigenvalue, computed by finite
differences of v), at an angle theta from t toward that axis (+theta) or away from it (-theta).
Grains sit at many azimuths (the local frame turns with the position), for Omega > 0 and < 0.
The paper's convention: theta_av > 0 when the grains, oriented along the flow, tilt toward
the extensional axis, which in the split-bottom cell (omega falling with r) is toward the axis
of rotation. So theta_av, S and the sign must come back for either sign of Omega.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.special import erf

from splitcell.analysis import analyze_run
from splitcell.io.hdf5 import HDF5Writer
from splitcell.measure import Sampler
from splitcell.scene import parse_scene, scene_to_yaml
from physics_setup import true_order

DATA = Path(__file__).parent / "data"
D = 0.004  # grain diameter, m
R_CONT = 0.05  # container radius, m
R_P = 0.03  # disc radius, m
R_C, W = 0.034, 0.006  # centre and width of the erf profile, m (W = 1.5 d)
H = 0.02  # fill height (5 layers of d), m
LAYERS = 6  # grain layers at z = (k + 1/2) d: the surface layer (2) and the bulk layer (4)
THETA, S_PHI, S_PSI = 10.0, 12.0, 8.0  # in-plane angle, in-plane and elevation spread, deg
N_SAMPLES = 16


def scene(omega: float):
    d = yaml.safe_load((DATA / "tiny_rice.yaml").read_text())
    d["name"] = "frames"
    d["geometry"] = {"container_diameter": 2 * R_CONT, "disc_diameter": 2 * R_P, "fill_height": H, "wall_segments": 32}
    d["drive"] = {"omega": omega}
    d["measurements"] = {"shear_zone": True, "bands": {"count": 5, "width": D}, "order": True, "tracers": 0.3,
                         "steady_fraction": 0.5}
    return parse_scene(yaml.safe_dump(d), "frames.yaml")


def omega_of(r, omega):
    return omega * (0.5 + 0.5 * erf((R_C - r) / W))


def velocity(xy, omega):
    r = np.hypot(xy[:, 0], xy[:, 1])
    om = omega_of(r, omega)
    return np.column_stack([-om * xy[:, 1], om * xy[:, 0]])


def flow_frames(xy, omega):
    """Per grain: flow direction t, the in-plane unit normal n on the extensional side of t and
    the largest strain-rate eigenvalue, from central differences of the velocity field."""
    h = 1e-6
    jac = np.zeros((len(xy), 2, 2))  # jac[:, a, b] = d v_a / d x_b
    for b in range(2):
        dx = np.zeros(2)
        dx[b] = h
        jac[:, :, b] = (velocity(xy + dx, omega) - velocity(xy - dx, omega)) / (2 * h)
    e = 0.5 * (jac + np.swapaxes(jac, 1, 2))
    lam, vec = np.linalg.eigh(e)
    ext = vec[:, :, 1]  # eigenvector of the largest eigenvalue
    v = velocity(xy, omega)
    t = v / np.linalg.norm(v, axis=1, keepdims=True)
    ext *= np.sign(np.sum(ext * t, 1))[:, None]  # the extensional direction on the flow's side
    n = ext - np.sum(ext * t, 1)[:, None] * t
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return t, n, lam[:, 1]


def local_draw(rng, n, theta, s_phi, s_psi):
    """(along t, along n, along z) components: in-plane angle theta + N(0, s_phi), elevation
    N(0, s_psi), head or tail at random."""
    phi = np.radians(theta + s_phi * rng.standard_normal(n))
    psi = np.radians(s_psi * rng.standard_normal(n))
    ell = np.column_stack([np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)])
    return ell * rng.choice([-1.0, 1.0], size=(n, 1))


def grain_positions(rng):
    """Grains on rings of spacing d/2 (one per field bin) at many azimuths, LAYERS layers."""
    xs = []
    for r in np.arange(0.25 * D, R_CONT - 0.5 * D, 0.5 * D):
        k = max(6, int(2 * math.pi * r / D))  # about one grain per d of circumference
        phi = rng.uniform(0, 2 * math.pi) + 2 * math.pi * np.arange(k) / k
        for layer in range(LAYERS):
            z = (layer + 0.5) * D * np.ones(k)
            xs.append(np.column_stack([r * np.cos(phi), r * np.sin(phi), z]))
    return np.concatenate(xs)


def write_synthetic_run(path: Path, omega: float, theta: float, *, seed: int, rigid: bool = False) -> Path:
    """N_SAMPLES samples of a synthetic state through Sampler into RUN/run.h5 (+ summary.json)."""
    sc = scene(omega)
    rng = np.random.default_rng(seed)
    path.mkdir(parents=True, exist_ok=True)
    n = len(grain_positions(np.random.default_rng(0)))
    vol = math.pi / 6 * D**3
    smp = Sampler(sc, grain_count=n, grain_volume=np.full(n, vol), fill_height=H, container_height=3 * H)
    h5 = HDF5Writer(path / "run.h5", static={}, provenance={"scene_yaml": scene_to_yaml(sc)}, series={"phase": "1"})
    t_drive, dt = 0.5, 1e-4
    h5.set_attrs("measure", {**smp.attrs(), "fill_height": H, "drive_start_s": t_drive})
    for i in range(N_SAMPLES):
        x = grain_positions(rng)  # azimuths drawn anew per sample
        assert len(x) == n
        xy = x[:, :2]
        if rigid:
            v2 = np.column_stack([-omega * xy[:, 1], omega * xy[:, 0]])
        else:
            v2 = velocity(xy, omega) + 0.02 * abs(omega) * np.hypot(xy[:, 0], xy[:, 1])[:, None] * rng.standard_normal((n, 2))
        v = np.column_stack([v2, np.zeros(n)])
        t, nn, lam = flow_frames(xy, omega)
        ell = local_draw(rng, n, theta, S_PHI, S_PSI)
        axes = ell[:, :1] * np.column_stack([t, np.zeros(n)]) + ell[:, 1:2] * np.column_stack([nn, np.zeros(n)])
        axes[:, 2] = ell[:, 2]
        # where the flow is (numerically) unsheared the extensional axis is undefined: isotropic axes
        still = lam < 1e-3 * np.max(lam)
        iso = rng.standard_normal((int(still.sum()), 3))
        axes[still] = iso / np.linalg.norm(iso, axis=1, keepdims=True)
        time = t_drive + 0.1 * (i + 1)
        step = int(round(time / dt))
        smp.sample(h5, step, time, abs(omega) * R_P * (time - t_drive) / H, x.astype(np.float32), v.astype(np.float32),
                   axes.astype(np.float32), None)
        h5.append(step, {"phase": 1.0})
    h5.close()
    (path / "summary.json").write_text(json.dumps({"scene": "frames", "device": "synthetic", "drive_start_s": t_drive}))
    return path


class _Runs(dict):
    """Analysed synthetic runs, built on first use: theta = +10 and -10 deg toward the
    extensional axis, for Omega = +2 and -2 rad/s."""

    def __init__(self, factory):
        super().__init__()
        self.factory = factory

    def __missing__(self, key):
        omega, theta = key
        seed = 10 + [(2.0, THETA), (-2.0, THETA), (2.0, -THETA), (-2.0, -THETA)].index(key)
        p = write_synthetic_run(self.factory.mktemp(f"frames{seed}"), omega, theta, seed=seed)
        self[key] = analyze_run(p, plots=False)
        return self[key]


@pytest.fixture(scope="module")
def frame_runs(tmp_path_factory):
    return _Runs(tmp_path_factory)


def within(q, truth, k):
    assert q["value"] is not None and q["error"] is not None and q["error"] > 0, q
    assert abs(q["value"] - truth) <= k * q["error"], (q, truth)


@pytest.mark.parametrize("omega", [2.0, -2.0])
def test_sampler_fields_recover_the_erf_profile(frame_runs, omega):
    """omega(r) = v_phi / r as the Sampler bins it, fitted by the analysis: R_c and W of the
    generating profile within 4 errors (fit covariance or jackknife over blocks of the 2%
    velocity noise; 4 sigma: a false failure is a 1e-4 event), the errors below 1% of W (the
    noise averaged over ~10^4 grain samples per bin row leaves ~0.1%: a wrong omega is not
    hidden by a wide error); the fitted surface shear rate is |Omega| R_c / (sqrt(pi) W)."""
    sz = frame_runs[(omega, THETA)]["shear_zone"]
    within(sz["R_c_m"], R_C, 4)
    within(sz["W_m"], W, 4)
    assert sz["R_c_m"]["error"] < 0.01 * W and sz["W_m"]["error"] < 0.01 * W
    within(sz["gamma_dot_max_surface_per_s"], abs(omega) * R_C / (math.sqrt(math.pi) * W), 4)


@pytest.mark.parametrize("omega", [2.0, -2.0])
@pytest.mark.parametrize("theta", [THETA, -THETA])
def test_order_and_tracers_recover_theta_S_and_sign(frame_runs, omega, theta):
    """The order tensor of the surface and bulk layers over R_c +- W and the tracers of the
    central bands: theta_av equals the generating angle (toward the extensional axis positive)
    within 4 errors and has its sign, for either sign of Omega; S equals the generating
    distribution's within 4 errors. (The errors are block errors of ~10^3 independent grains
    per block; 4 sigma makes a false failure a 1e-4 event.)"""
    res = frame_runs[(omega, theta)]
    tru = true_order(theta, S_PHI, S_PSI)
    for layer in ("surface", "bulk"):
        sec = res[layer]
        within(sec["theta_av_deg"], theta, 4)
        assert sec["theta_av_deg"]["error"] < abs(theta) / 5
        assert np.sign(sec["theta_av_deg"]["value"]) == np.sign(theta)
        within(sec["S"], tru["S"], 4)
    fitted = [b["tracers"] for b in res["bands"]["bands"][1:-1]]  # the three central bands (width d) of R_c +- 2.5 d
    for tr in fitted:
        within(tr["theta_av_deg"], theta, 4)
        assert tr["theta_av_deg"]["error"] < abs(theta) / 5
        assert np.sign(tr["theta_av_deg"]["value"]) == np.sign(theta)
        within(tr["S"], tru["S"], 4)


@pytest.mark.parametrize("omega", [1.5, -1.5])
def test_rigid_rotation_omega_equals_Omega(tmp_path, omega):
    """A rigidly rotating state v = Omega e_z x x: every field bin's mean omega is Omega to the
    float32 round-off of the stored positions and velocities (relative 1e-6), so the analysis's
    omega/Omega field is 1 everywhere, and no erf zone is fitted; the band shear rates are 0 to
    the same round-off."""
    p = write_synthetic_run(tmp_path / "rigid", omega, THETA, seed=3, rigid=True)
    import h5py

    with h5py.File(p / "run.h5") as f:
        cnt = f["measure/fields/count"][()]
        osum = f["measure/fields/omega_sum"][()]
    ok = cnt > 0
    assert ok.sum() > 1000
    np.testing.assert_allclose(osum[ok] / cnt[ok], omega, rtol=1e-5)
    res = analyze_run(p, plots=False)
    field = np.array(res["shear_zone"]["field"]["omega_over_Omega"], dtype=float)
    assert np.all(np.abs(field[np.isfinite(field)] - 1) < 1e-5)
    assert res["shear_zone"]["R_c_m"]["value"] is None
    for b in res["bands"]["bands"]:
        g = b["gamma_dot_per_s"]["value"]
        assert g is None or g < 1e-3 * abs(omega)
