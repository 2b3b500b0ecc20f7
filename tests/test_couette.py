"""Plane Couette cell: periodic contacts, momentum across the faces, the plate servo, the scene."""

import math
from pathlib import Path

import numpy as np
import pytest

from physics_setup import make_material
from splitcell.model import Contacts, ModelBuilder, State
from splitcell.scene import SceneError, parse_scene
from splitcell.solver import Stepper

DATA = Path(__file__).parent / "data"
R = 1e-3  # sphere radius, m


def _periodic_model(x, r, box, device="cpu", mu=0.5):
    b = ModelBuilder(make_material(0.5, mu, mu), gravity=(0.0, 0.0, 0.0))
    b.add_spheres(np.asarray(x, float), np.asarray(r, float))
    b.box = box
    m = b.finalize(device)
    return m, State(m), Contacts(m)


def _min_image_pairs(x, r, box):
    """Overlapping pairs (i < j) by brute force with the minimum image along x and y."""
    d = x[:, None, :] - x[None, :, :]
    for k in (0, 1):
        d[..., k] -= box[k] * np.round(d[..., k] / box[k])
    dist = np.linalg.norm(d, axis=2)
    i, j = np.nonzero(np.triu(dist < (r[:, None] + r[None, :]), 1))
    raw = np.linalg.norm(x[i] - x[j], axis=1)
    return len(i), int(np.sum(raw > r[i] + r[j]))  # all pairs, pairs that touch across a face


def test_momentum_is_conserved_across_the_periodic_faces(device):
    """100 frictional spheres with random velocities in a small periodic box (no gravity, no
    walls): at every check the contacts the kernels count equal a brute-force minimum-image count
    (many of them across a face), spheres cross the faces, and the total momentum stays at its
    initial value to float32 round-off."""
    rng = np.random.default_rng(4)
    box = (14 * R, 12 * R, 0.0)
    pts = []
    while len(pts) < 100:  # random non-overlapping start in a slab 8 R thick (packing fraction 0.31)
        p = np.array([rng.uniform(0, box[0]), rng.uniform(0, box[1]), rng.uniform(0, 8 * R)])
        ok = True
        for q in pts:
            dd = p - q
            dd[:2] -= np.array(box[:2]) * np.round(dd[:2] / np.array(box[:2]))
            if np.linalg.norm(dd) < 2.02 * R:
                ok = False
                break
        if ok:
            pts.append(p)
    x0 = np.array(pts)
    r = np.full(len(x0), R)
    m, s, c = _periodic_model(x0, r, box, device)
    v0 = rng.normal(0, 0.5, (len(x0), 3))
    v0[:, 2] *= 0.2
    s.v.assign(v0.astype(np.float32))
    dt = 2e-6
    st = Stepper(m, dt=dt, skin=0.2 * R)
    mass = m.host_mass
    p0 = (mass[:, None] * s.v.numpy().astype(np.float64)).sum(0)
    scale = float(np.sum(mass * np.linalg.norm(s.v.numpy(), axis=1)))
    across = 0
    crossed = 0
    x_prev = s.x.numpy().copy()
    for _ in range(30):
        st.step(s, c, 99)
        x = s.x.numpy().copy()  # the positions at which the next step evaluates the contacts (numpy() is a view on the CPU)
        st.step(s, c, 1)
        assert np.all((x[:, :2] >= 0) & (x[:, :2] <= np.array(box[:2]))), "positions are kept in the box"
        crossed += int(np.sum(np.abs(x[:, :2] - x_prev[:, :2]) > 0.5 * np.array(box[:2])))
        x_prev = x.copy()
        n_pairs, n_across = _min_image_pairs(x.astype(np.float64), r, box)
        assert int(c.pair_count.numpy().sum()) // 2 == n_pairs, f"check {_}"
        across += n_across
    p1 = (mass[:, None] * s.v.numpy().astype(np.float64)).sum(0)
    assert crossed >= 10 and across >= 5  # spheres did cross the faces and touched across them
    assert np.all(np.abs(p1 - p0) < 2e-6 * scale), (p1 - p0) / scale


def _pair_run(x_a, device, steps, v_common, graphs=False):
    """Two spheres colliding head-on along x with a sliding component along y, both carried at
    v_common along x; returns per step (normal-force proxy: |force on sphere 0|, |spring|)."""
    box = (20 * R, 20 * R, 0.0)
    x = np.array([x_a, x_a + np.array([1.98 * R, 0.0, 0.0])])
    x[:, 0] %= box[0]
    m, s, c = _periodic_model(x, [R, R], box, device)
    v = np.array([[v_common + 0.05, 0.02, 0.0], [v_common - 0.05, -0.02, 0.0]], np.float32)
    s.v.assign(v)
    st = Stepper(m, dt=4e-7, skin=0.1 * R, graphs=graphs)
    out = []
    for _ in range(steps):
        st.step(s, c, 1)
        _, idx, hist, live = c.table()
        f = s.force.numpy()[0]
        out.append((np.linalg.norm(f), np.linalg.norm(hist[0, 0]) if c.count.numpy()[0] else 0.0,
                    int(c.pair_count.numpy()[0]), s.x.numpy()[0, 0]))
    return np.array(out), c.builds


def test_sphere_crossing_a_periodic_face_keeps_its_contacts(device):
    """A colliding pair carried across the face x = L (the first sphere wraps from L to 0 while
    they touch, several neighbour rebuilds in between) sees the same contact at every step as
    the same pair in the middle of the box: same force and tangential spring to float32
    round-off of the coordinates (relative 1e-3), never a lost contact."""
    steps = 700
    mid, builds_mid = _pair_run(np.array([8 * R, 10 * R, 5 * R]), device, steps, 10.0)
    edge, builds_edge = _pair_run(np.array([20 * R - 1.0 * R, 10 * R, 5 * R]), device, steps, 10.0)
    touching = mid[:, 2] > 0
    assert touching.sum() > 200 and builds_edge >= 3
    wrapped = np.nonzero(np.diff(edge[:, 3]) < -10 * R)[0]
    assert len(wrapped) == 1 and touching[wrapped[0]], "sphere 0 crosses the face while in contact"
    np.testing.assert_array_equal(edge[:, 2], mid[:, 2])
    fmax, smax = mid[:, 0].max(), mid[:, 1].max()
    assert smax > 0
    np.testing.assert_allclose(edge[:, 0], mid[:, 0], rtol=0, atol=1e-3 * fmax)
    # near separation the sliding spring is mu F_n / S_t of an overlap that float32 coordinates
    # near x = L resolve to their spacing only: allow 2 ulp of the coordinates besides 1e-3
    ulp = float(np.spacing(np.float32(20 * R)))
    np.testing.assert_allclose(edge[:, 1], mid[:, 1], rtol=0, atol=1e-3 * smax + 2 * ulp)


@pytest.fixture(scope="module")
def couette_run(tmp_path_factory):
    from splitcell.runner import Runner

    out = tmp_path_factory.mktemp("couette")
    text = (DATA / "tiny_couette.yaml").read_text().replace("    strain: 2.0", "    strain: 4.0").replace("  png: false", "  png: true")
    summary = Runner(parse_scene(text, DATA / "tiny_couette.yaml"), out, device="cpu", progress=False).run()
    return out, summary


def test_servo_holds_the_target_pressure(couette_run):
    """Steady state of the tiny Couette cell (second half of a nominal strain of 4): the mean
    normal stress on the top plate is the target pressure within 2%; the bottom plate carries
    the same load; the speed limit did not act in the steady state."""
    out, s = couette_run
    c = s["couette"]
    assert abs(c["pressure_error_top"]) < 0.02
    assert c["normal_stress_bottom"]["value"] == pytest.approx(c["pressure_Pa"], rel=0.1)
    assert c["nominal_strain_reached"] == pytest.approx(4.0, rel=0.01)
    import h5py

    with h5py.File(out / "run.h5") as f:
        ph = f["series/phase"][...]
        capped = f["series/plate_capped_steps"][...]
    drive = np.nonzero(ph >= 1)[0]
    steady = drive[len(drive) // 2:]
    print(f"speed limit acted at {capped[steady[-1]] - capped[steady[0]]:g} steps of the steady state")
    assert capped[steady[-1]] == capped[steady[0]]  # the speed limit did not act in the steady state


def test_couette_picture_shows_the_shear(couette_run):
    """outputs.png draws the side view (cells/couette.py picture): the figure's size, both plates
    as grey bands, and the shear itself: the grains' colour (red - blue, v_x / V on coolwarm) is
    redder in the upper third of the gap than in the lower third, since v_x rises from -V at the
    bottom plate to +V at the top one."""
    from plotcheck import assert_drawn, count_colour
    from splitcell.cells.couette import PICTURE_DPI, PICTURE_SIZE

    out, s = couette_run
    path = Path(s["picture"])
    assert path == out / "cell_side.png" and path.is_file(), s["picture"]
    img = assert_drawn(path, PICTURE_SIZE, PICTURE_DPI, colours=("0.6",), min_pixels=500)
    grey = np.all(np.abs(img - 0.6) < 0.03, axis=-1)
    rows = np.nonzero(grey.sum(1) > 0.5 * grey.sum(1).max())[0]  # the rows of the two bands
    split = np.nonzero(np.diff(rows) > 1)[0]
    assert len(split) == 1, "two separate grey bands (the plates)"
    top_band_end, bottom_band_start = rows[split[0]], rows[split[0] + 1]
    cols = np.nonzero(grey[rows].any(0))[0]
    box = img[top_band_end + 1 : bottom_band_start, cols.min() : cols.max() + 1]
    coloured = (np.ptp(box, axis=-1) > 0.08) & ~np.all(box > 0.95, axis=-1)  # neither white nor grey
    redness = box[..., 0] - box[..., 2]
    third = box.shape[0] // 3
    upper = redness[:third][coloured[:third]].mean()
    lower = redness[-third:][coloured[-third:]].mean()
    print(f"picture: redness upper third {upper:.3f}, lower third {lower:.3f}; "
          f"coolwarm red pixels {count_colour(box, '#b40426', 0.2)}, blue {count_colour(box, '#3b4cc0', 0.2)}")
    assert upper > lower and lower < 0, (upper, lower)
    # the CLI draws the same picture through the cell
    from splitcell.cli import main

    path.unlink()
    assert main(["export", str(out), "--png-only"]) == 0 and path.is_file()


def test_couette_results_have_errors_and_cost(couette_run):
    import json

    out, _ = couette_run
    res = json.loads((out / "results.json").read_text())
    c = res["couette"]
    for key in ("theta_av_deg", "S", "D", "shear_rate_per_s", "inertial_number", "mu_wall", "normal_stress_Pa"):
        assert c[key]["value"] is not None and c[key]["error"] is not None and "unit" in c[key], key
    assert 0 < c["S"]["value"] < 1 and 0 < c["mu_wall"]["value"] < 1.5
    assert res["cost"]["wall_s"]["value"] > 0 and res["cost"]["sphere_steps"]["value"] > 0
    from plotcheck import assert_drawn

    # the profile's points (C0 blue) and its linear fit (C1 orange) are drawn
    assert_drawn(out / "plots" / "velocity_profile.png", (5.2, 4.2), 110, colours=("tab:blue", "tab:orange"))


BASE = (DATA / "tiny_couette.yaml").read_text()


@pytest.mark.parametrize(
    "edit, expect",
    [
        (("    inertial_number: 0.05\n", ""), "give exactly one of geometry.couette.wall_speed"),
        (("    length: 0.012\n", "    length: 0.008\n"), "geometry.couette.length = 0.008 m is shorter than"),
        (("  cell: couette\n", "  cell: couette\n  disc_diameter: 0.05\n"), "geometry.disc_diameter belongs to the split-bottom cell"),
        (("run:\n", "drive:\n  omega: 1.0\nrun:\n"), "drive.omega is for the split-bottom cell"),
        (("  couette: true\n", "  couette: true\n  order: true\n"), "measurements.order is a split-bottom measurement"),
        (("  cell: couette\n", "  cell: kuette\n"), "geometry.cell"),
    ],
)
def test_couette_scene_errors_name_the_key(edit, expect):
    with pytest.raises(SceneError) as info:
        parse_scene(BASE.replace(*edit), "x.yaml")
    assert expect in str(info.value)


def test_split_bottom_never_builds_periodic_kernels():
    """Pay for use: a split-bottom step builds only the plain kernel variants."""
    import subprocess
    import sys

    code = (
        "from splitcell.scene import load_scene\nfrom splitcell.simulation import Simulation\n"
        f"sim = Simulation(load_scene({str(DATA / 'tiny.yaml')!r}), 'cpu')\nsim.stepper.step(sim.state, sim.contacts, 3)\n"
        "import sys\nfrom splitcell.kernels import neighbors, integrate, clumps\n"
        "print('PROBE', 'splitcell.kernels.plates' in sys.modules, neighbors.make_build_neighbors.cache_info().currsize,"
        " integrate.make_integrate.cache_info().currsize, clumps.make_clump_step.cache_info().currsize, sim.stepper.periodic)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("PROBE")][-1]
    assert line.split()[1:] == ["False", "1", "1", "1", "False"]


def test_random_plate_layer_is_saturated_and_closed():
    """The random plate layer (plate_packing: random): centres at least plate_pitch d apart
    (minimum image) and saturated, i.e. no point of the periodic plate lies farther than
    plate_pitch d (+ the saturation grid's half diagonal) from a centre, so no grain passes
    through (a sphere of 0.9 d, the smallest, needs a hole of 0.95 d); the hollows are deeper
    than the hexagonal 1.2 d layer's (largest hole radius beyond 1.2 d / sqrt 3)."""
    from scipy.spatial import cKDTree

    from splitcell.cells.couette import random_layer

    d, lx, ly, s, grid = 2e-3, 0.012, 0.014, 0.9, 0.02
    p = random_layer(lx, ly, s * d, np.random.default_rng(3), grid * d)
    tree = cKDTree(p, boxsize=[lx, ly])
    nn, _ = tree.query(p, k=2)
    assert nn[:, 1].min() >= s * d * (1 - 1e-12)
    probe = np.random.default_rng(4).uniform(0, 1, (100_000, 2)) * [lx, ly]
    hole, _ = tree.query(probe)
    assert hole.max() <= (s + grid / math.sqrt(2)) * d
    assert hole.max() < 0.95 * d  # a grain of width d (the spheres' smallest, 0.9 d: 0.95 d) cannot pass
    assert hole.max() > 1.2 * d / math.sqrt(3)


def test_random_plate_pitch_must_close_the_layer():
    text = BASE.replace("    plate_pitch: 1.2\n", "    plate_packing: random\n    plate_pitch: 1.0\n")
    with pytest.raises(SceneError) as info:
        parse_scene(text, "x.yaml")
    assert "plate_pitch = 1.0 with plate_packing: random" in str(info.value)


def test_plate_bumps_rest_on_the_layer():
    """plate_bumps: the bumps are at least plate_bumps d apart, each touches the base layer
    (distance d to its nearest base sphere, to round-off) and overlaps none, and stands on the
    grains' side of it; the top plate is the mirror image of that rule."""
    from splitcell.cells.couette import plate_layer

    text = BASE.replace("    plate_pitch: 1.2\n", "    plate_packing: random\n    plate_pitch: 0.9\n    plate_bumps: 2.0\n")
    sc = parse_scene(text, "x.yaml")
    c = sc.geometry.couette
    d = sc.particles.diameter
    per = np.array([c.length, c.width])
    for sign in (1.0, -1.0):
        p = plate_layer(sc, 0.0, sign, np.random.default_rng(5))
        flat = sc.model_copy(deep=True)
        flat.geometry.couette.plate_bumps = 0.0
        base = plate_layer(flat, 0.0, sign, np.random.default_rng(5))  # the bumps are drawn after the base
        np.testing.assert_array_equal(p[: len(base)], base)
        bumps = p[len(base):]
        nb = len(bumps)
        assert nb >= 3 and np.all(sign * base[:, 2] <= c.plate_jitter * d + 1e-12) and np.all(sign * bumps[:, 2] > 0.4 * d)
        dv = bumps[:, None, :] - base[None, :, :]
        dv[..., :2] -= per * np.round(dv[..., :2] / per)
        dist = np.linalg.norm(dv, axis=2).min(1)
        np.testing.assert_allclose(dist, d, rtol=1e-9)
        db = bumps[:, None, :2] - bumps[None, :, :2]
        db -= per * np.round(db / per)
        sep = np.linalg.norm(db, axis=2) + np.eye(nb) * 1e9
        assert sep.min() >= c.plate_bumps * d * (1 - 1e-12)


def test_tiny_couette_grains_tilt_toward_the_extensional_axis(couette_run):
    """The tiny real Couette run (chains L/d 2.5, I ~ 0.05, nominal strain 4): in steady shear
    elongated grains align at a small positive angle toward the extensional axis (the paper,
    and every simulation of sheared rods), so theta_av > 0, by more than 2 block errors (a
    flipped gradient or wall direction gives theta_av < 0); the measured shear rate has the
    sign of the imposed one (top plate at +V along x: v_x rises with z)."""
    import json

    out, _ = couette_run
    c = json.loads((out / "results.json").read_text())["couette"]
    th = c["theta_av_deg"]
    print(f"theta_av = {th['value']:.2f} +- {th['error']:.2f} deg, S = {c['S']['value']:.3f}, shear rate / nominal {c['shear_rate_over_nominal']}")
    assert th["value"] > 2 * th["error"] > 0
    assert c["shear_rate_per_s"]["value"] > 0
    # the bulk is sheared at the imposed rate less the plates' slip: plates of glued spheres carried
    # at least 0.29 of 2 V / h in the Couette sweep's plate trials (docs/couette, the smoothest
    # plate); plates that do not move against each other leave no steady shear at all
    assert c["shear_rate_over_nominal"]["value"] > 0.25
