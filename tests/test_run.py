"""End-to-end runs of a tiny cell on the CPU: outputs read back, resume equals uninterrupted."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from splitcell.cli import main
from splitcell.model import KIND_DISC, KIND_FREE
from splitcell.runner import Runner
from splitcell.scene import load_scene
from splitcell.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    summary = Runner(load_scene(TINY), out, device="cpu", progress=False).run()
    return out, summary


def test_outputs_read_back(full_run):
    pv = pytest.importorskip("pyvista")
    out, summary = full_run
    assert (out / "summary.json").is_file()
    assert json.loads((out / "summary.json").read_text())["steps"] == summary["steps"]
    with h5py.File(out / "run.h5", "r") as f:
        assert "scene_yaml" in f["provenance"].attrs and "warp_version" in f["provenance"].attrs
        assert f["provenance"].attrs["device"].startswith("cpu")
        radius = f["static/radius"][...]
        kind = f["static/kind"][...]
        assert f["static/radius"].attrs["unit"] == "m"
        t = f["series/time"][...]
        torque = f["series/drive_torque"][...]
        phase = f["series/phase"][...]
        assert f["series/drive_torque"].attrs["unit"] == "N m"
        assert np.all(np.diff(t) > 0) and np.all(np.isfinite(torque))
        final = f["snapshots/final/position"][...]
    assert np.sum(kind == KIND_FREE) == 150 and np.sum(kind == KIND_DISC) > 10
    # the grains resist the turning disc: the motor torque is positive once driven
    assert np.mean(torque[phase == 1][1:]) > 0
    # every free grain is inside the container and above the bottom
    free = kind == KIND_FREE
    r = np.hypot(final[free, 0], final[free, 1])
    assert np.all(r + radius[free] <= 0.024 * 1.001) and np.all(final[free, 2] > 0)

    tree = ET.parse(out / "cell.pvd")
    sets = tree.getroot().findall("./Collection/DataSet")
    names = {d.get("name") for d in sets}
    assert names == {"particles", "disc", "ring", "side"}
    times = sorted({float(d.get("timestep")) for d in sets})
    assert len(times) >= 3
    last = [d for d in sets if float(d.get("timestep")) == times[-1]]
    parts = {d.get("name"): pv.read(out / d.get("file")) for d in last}
    p = parts["particles"]
    assert p.n_points == len(radius)
    np.testing.assert_allclose(p["radius"], radius, rtol=1e-6)
    np.testing.assert_allclose(p.points, final, rtol=1e-6)
    for name in ("velocity", "angular_velocity", "id"):
        assert name in p.point_data
    # the disc mesh is written rotated by the drive angle at that time
    with h5py.File(out / "run.h5", "r") as f:
        v0 = f["static/wall_disc_vertices"][...]
    angle = float(parts["disc"].field_data["angle"][0])
    assert angle > 0
    c, s = np.cos(angle), np.sin(angle)
    rot = np.column_stack([c * v0[:, 0] - s * v0[:, 1], s * v0[:, 0] + c * v0[:, 1], v0[:, 2]])
    np.testing.assert_allclose(parts["disc"].points, rot, atol=1e-9)


def test_resolved_scene_beside_the_results(full_run):
    """scene_as_run.yaml is the resolved scene, the same text as run.h5 /provenance, and what a folder
    kept without its run.h5 is read by (runfolder.run_scene)."""
    import yaml

    from splitcell.runfolder import run_scene

    out, _ = full_run
    with h5py.File(out / "run.h5", "r") as f:
        prov = f["provenance"].attrs["scene_yaml"]
    prov = prov.decode() if isinstance(prov, bytes) else str(prov)
    assert (out / "scene_as_run.yaml").read_text() == prov
    assert run_scene(out, h5=False) == yaml.safe_load(prov) and run_scene(out, h5=False)["name"] == load_scene(TINY).name
    # a user's own scene.yaml kept beside it (unresolved, other keys) does not win over the resolved one
    (out / "scene.yaml").write_text("name: edited_by_hand\n")
    try:
        assert run_scene(out, h5=False)["name"] == load_scene(TINY).name
    finally:
        (out / "scene.yaml").unlink()


def test_resume_equals_uninterrupted(full_run, tmp_path):
    out_full, summary = full_run
    out = tmp_path / "resumed"
    scene = load_scene(TINY)
    cut = summary["steps"] // 2 + 7  # mid-interval: not on any output step
    stopped = Runner(scene, out, device="cpu", progress=False).run(max_steps=cut)
    assert stopped == {"stopped_at_step": cut}
    with np.load(out / "checkpoint.npz") as ck:
        before = json.loads(str(ck["scalar.timings_json"]))  # the first invocation's phases
    resumed = Runner(scene, out, device="cpu", resume=True, progress=False).run()
    # the time to result is the whole run's: both invocations' phases, at least the loop's wall_s of both parts
    tm = resumed["timings_s"]
    assert tm["before_resume_s"] == pytest.approx(sum(before.values())) and tm["before_resume_s"] > 0
    assert all(tm["phases"][k] >= v for k, v in before.items())
    assert tm["total_s"] > tm["before_resume_s"] and tm["total_s"] >= resumed["wall_s"]
    with h5py.File(out_full / "run.h5", "r") as a, h5py.File(out / "run.h5", "r") as b:
        for key in ("position", "velocity", "angular_velocity"):
            np.testing.assert_array_equal(a[f"snapshots/final/{key}"][...], b[f"snapshots/final/{key}"][...])
        for key in a["series"]:
            np.testing.assert_array_equal(a[f"series/{key}"][...], b[f"series/{key}"][...], err_msg=key)


def test_resume_refuses_other_scene(full_run, tmp_path, capsys):
    out_full, _ = full_run
    other = tmp_path / "other.yaml"
    other.write_text(TINY.read_text().replace("omega: 5.0", "omega: 4.0"))
    assert main(["run", str(other), "--out", str(out_full), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "the scene differs" in err and "(drive.omega)" in err  # the key that differs is named
    assert main(["run", str(TINY), "--out", str(tmp_path / "none"), "--resume", "--quiet"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted((ROOT / "scenes").rglob("*.yaml")), ids=lambda p: p.stem)
def test_every_scene_runs_a_few_steps(path):
    scene = load_scene(path)
    sim = Simulation(scene, "cpu")
    sim.stepper.step(sim.state, sim.contacts, 3)
    x = sim.state.x.numpy()
    assert np.all(np.isfinite(x)) and sim.state.step == 3
    assert sim.grain_count > 0


def test_glued_ring_does_not_wedge(tmp_path):
    """A glued static ring beside the glued disc: with the bare band at the split, grains pass
    the split without wedging (overlap stays a small fraction of d, torque stays finite)."""
    text = TINY.read_text().replace("  wall_segments: 32", "  wall_segments: 32\n  ring_roughness: glued")
    text = text.replace("    time: 0.02", "    time: 0.06")
    p = tmp_path / "ring.yaml"
    p.write_text(text)
    scene = load_scene(p)
    s = Runner(scene, tmp_path / "out", device="cpu", progress=False).run()
    assert s["glued_grains"] > 40
    assert s["max_overlap_ratio"] < 0.05
    # The mean drive torque is held by the static boundaries (ring and side wall) against the
    # bed of weight W = N m g, at radii <= R_c. A grain resting on a rough (glued) layer with its
    # contacts within 45 deg of the vertical resists sliding with an effective friction of at
    # most tan(atan(mu) + 45 deg) = (1 + mu) / (1 - mu) (3 for mu = 0.5), so
    # 0 < M < (1 + mu) / (1 - mu) W R_c (3.9e-3 N m here; the smooth-disc estimate mu W R_p is 3.8e-4)
    mu, d, rho = scene.material.friction, scene.particles.diameter, scene.material.density
    W = scene.geometry.particle_count * rho * math.pi / 6 * d**3 * 9.81
    bound = (1 + mu) / (1 - mu) * W * 0.5 * scene.geometry.container_diameter
    assert 0 < s["drive_torque_Nm"]["value"] < bound


def test_neighbour_capacity_grows_and_drops_nothing():
    """Starting with 2 slots per sphere, the list overflows, grows and gives the same forces as
    a list that never overflowed."""
    from splitcell.model import Contacts

    scene = load_scene(TINY)
    a = Simulation(scene, "cpu")
    a.stepper.step(a.state, a.contacts, 3000)  # settled into dense contact
    b = Simulation(scene, "cpu", a.layout)
    b.contacts = Contacts(b.model, capacity=2)
    b.state.x.assign(a.state.x.numpy())
    a.contacts.rebuild.fill_(1)
    b.contacts.rebuild.fill_(1)
    a.stepper.step(a.state, a.contacts, 1)
    b.stepper.step(b.state, b.contacts, 1)
    assert b.contacts.capacity > 2
    assert np.max(b.contacts.count.numpy()) > 2
    np.testing.assert_array_equal(np.sort(a.contacts.pair_count.numpy()), np.sort(b.contacts.pair_count.numpy()))


def test_extra_stl_wall_is_a_wall(tmp_path):
    """A static STL wall (a box standing on the disc axis) keeps grains out of its volume."""
    import trimesh

    box = trimesh.creation.box(extents=(0.012, 0.012, 0.05))
    box.apply_translation((0, 0, 0.025))
    box.export(tmp_path / "post.stl")
    text = TINY.read_text().replace("  wall_segments: 32", "  wall_segments: 32\n  extra_walls:\n    - stl: post.stl")
    p = tmp_path / "stl.yaml"
    p.write_text(text)
    sim = Simulation(load_scene(p), "cpu")
    assert [w.name for w in sim.walls] == ["disc", "ring", "side", "extra_0"]
    sim.stepper.step(sim.state, sim.contacts, 4000)
    x = sim.state.x.numpy()[: sim.model.free_count]
    r = sim.model.host_radius[: sim.model.free_count]
    inside = (np.abs(x[:, 0]) < 0.006 - 0.5 * r) & (np.abs(x[:, 1]) < 0.006 - 0.5 * r)
    assert not np.any(inside)
    assert int(sim.contacts.wall_count.numpy().sum()) > 0


def test_guard_stops_unstable_run_with_ids_and_keeps_checkpoint(tmp_path, capsys):
    """A time step far beyond the bound (run.dt set past the refusal by editing the resolved
    time step) blows the contacts up; the guard stops within run.guard.every steps, names the
    sphere and keeps the last good checkpoint."""
    scene = load_scene(TINY)
    out = tmp_path / "guard"
    r = Runner(scene, out, device="cpu", progress=False)
    r.run(max_steps=1000)  # a good checkpoint at step 1000
    good = np.load(out / "checkpoint.npz")["scalar.step"]
    r = Runner(scene, out, device="cpu", resume=True, progress=False)
    r.sim.stepper.dt *= 40.0  # 4 x min(t_c, t_R): longer than a whole contact
    from splitcell.runner import RunError

    with pytest.raises(RunError) as info:
        r.run()
    msg = str(info.value)
    assert "unstable at step" in msg and "sphere" in msg and "last good checkpoint" in msg
    step = int(msg.split("unstable at step ")[1].split(" ")[0])
    assert step <= 1000 + 3000
    assert int(np.load(out / "checkpoint.npz")["scalar.step"]) == int(good)
    with h5py.File(out / "run.h5") as f:  # the series written before the stop are readable
        assert len(f["series/time"]) > 0


# ------------------------------------------------------------ L_z of the free grains (issue 15)

EPS32 = float(np.finfo(np.float32).eps)


def _set(arr, values):
    arr.assign(np.asarray(values, np.float32))


def test_angular_momentum_of_a_rigidly_turning_ring_of_spheres():
    """Free spheres on a ring of radius R turning rigidly at Omega about z and spinning at Omega:
    L_z = Omega sum(m R^2 + 2/5 m r^2) = I_total Omega. Radial and vertical velocities and spin
    about x and y carry no L_z and are added to show it. Each term is a product of float32
    numbers (v, m from 1/m, r^2): a relative error of at most 4 eps32."""
    sim = Simulation(load_scene(TINY), "cpu")
    m = sim.model
    n = m.free_count
    rng = np.random.default_rng(0)
    omega, big_r = 3.7, 0.015
    phi = 2 * np.pi * np.arange(n) / n
    x = np.column_stack([big_r * np.cos(phi), big_r * np.sin(phi), rng.uniform(0.002, 0.02, n)])
    radial = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n)])
    v = omega * np.column_stack([-x[:, 1], x[:, 0], np.zeros(n)]) + rng.normal(0, 0.05, (n, 1)) * radial
    v[:, 2] = rng.normal(0, 0.05, n)
    w = np.column_stack([rng.normal(0, 5, n), rng.normal(0, 5, n), np.full(n, omega)])
    for name, val in (("x", x), ("v", v), ("w", w)):
        full = getattr(sim.state, name).numpy()
        full[:n] = val
        _set(getattr(sim.state, name), full)
    lo = sim.state.x_lo.numpy()
    lo[:n] = x - sim.state.x.numpy()[:n].astype(np.float64)
    _set(sim.state.x_lo, lo)
    mass, r = m.host_mass[:n], m.host_radius[:n]
    want = omega * float(np.sum(mass * big_r**2 + 0.4 * mass * r**2))
    assert sim.angular_momentum_z() == pytest.approx(want, rel=4 * EPS32)


def test_angular_momentum_of_a_rigidly_turning_ring_of_clumps():
    """Clumps on a ring turning rigidly at Omega: L_z = Omega sum(m R^2 + I_zz) with I_zz the
    world zz component of each clump's inertia tensor at its orientation (body_l = I Omega z)."""
    from splitcell.shapes import rotate

    sim = Simulation(load_scene(ROOT / "tests" / "data" / "tiny_rice.yaml"), "cpu")
    c = sim.model.host_clumps
    b = sim.model.clump_count
    omega, big_r = -2.3, 0.012
    phi = 2 * np.pi * np.arange(b) / b
    x = np.column_stack([big_r * np.cos(phi), big_r * np.sin(phi), np.full(b, 0.01)])
    v = omega * np.column_stack([-x[:, 1], x[:, 0], np.zeros(b)])
    q = sim.state.body_q.numpy().astype(np.float64)
    axes = [rotate(q, np.tile(e, (b, 1))) for e in np.eye(3)]  # body axes in the world frame
    inertia = c["inertia"]  # principal, body frame
    i_world = sum(inertia[:, k, None, None] * axes[k][:, :, None] * axes[k][:, None, :] for k in range(3))
    ell = omega * i_world[:, :, 2]
    _set(sim.state.body_x, x)
    _set(sim.state.body_x_lo, x - sim.state.body_x.numpy().astype(np.float64))
    _set(sim.state.body_v, v)
    _set(sim.state.body_l, ell)
    want = omega * float(np.sum(c["mass"] * big_r**2 + i_world[:, 2, 2]))
    assert sim.angular_momentum_z() == pytest.approx(want, rel=4 * EPS32)


def test_angular_momentum_follows_the_drive_torque(tmp_path):
    """With frictionless walls the only axial torque on the free grains is the disc's (through its
    glued grains; gravity and the flat bottom's normal forces have none), so the series' L_z is
    the time integral of drive_torque, row by row, through the settling and the spin-up. The one
    other term: a frictionless contact on a facet of the side wall (N segments) at s from the
    facet's middle has a lever s <= R_c sin(pi / N) about the axis. The disc's torque per unit
    normal force is at least mu R_p / 2 (friction mu on glued grains, lever at least R_p / 2 on
    average), and the side wall carries no more normal load than the bottom (the grains fall and
    rest on it), so |L_z - int tau dt| <= sin(pi / N) R_c / (mu R_p / 2) int |tau| dt."""
    segments = 256
    text = TINY.read_text().replace("wall_friction: 0.5", "wall_friction: 0.0")
    text = text.replace("wall_segments: 32", f"wall_segments: {segments}").replace("    every: 0.01\n", "    every: null\n")
    p = tmp_path / "lz.yaml"
    p.write_text(text)
    sc = load_scene(p)
    Runner(sc, tmp_path / "run", device="cpu", progress=False).run()
    with h5py.File(tmp_path / "run" / "run.h5", "r") as f:
        s = f["series"]
        t, lz, tau = s["time"][...], s["angular_momentum_z"][...], s["drive_torque"][...]
        assert s["angular_momentum_z"].attrs["unit"] == "kg m^2/s"
    dt = np.diff(np.concatenate([[0.0], t]))  # drive_torque: the mean since the previous row (the first: since t = 0)
    integral = np.cumsum(tau * dt)
    g = sc.geometry
    r_c, r_p = 0.5 * g.container_diameter, 0.5 * g.disc_diameter
    bound = math.sin(math.pi / segments) * r_c / (sc.material.friction * 0.5 * r_p)
    bound *= float(np.sum(np.abs(tau) * dt))
    assert np.max(np.abs(lz - integral)) <= bound
    assert lz[-1] > 0.5 * np.max(np.abs(lz))  # the disc (Omega > 0) has spun the bed up counterclockwise


def test_isotropic_preparation_resumes_like_uninterrupted(tmp_path):
    """fill.orientation: isotropic (the compaction before the settling): a run stopped in its
    settling and resumed from the checkpoint (which holds the compacted layout and the
    compaction's record) ends bit for bit as the uninterrupted run, with the same summary
    records of the preparation and of the drive's start."""
    text = TINY.read_text().replace("fill:\n  seed: 3\n", "fill:\n  seed: 3\n  orientation: isotropic\n")
    text = text.replace("    every: 0.01\n", "    every: null\n")
    p = tmp_path / "iso.yaml"
    p.write_text(text)
    scene = load_scene(p)
    full = Runner(scene, tmp_path / "full", device="cpu", progress=False).run()
    out = tmp_path / "resumed"
    cut = int(0.5 * (full["settle_time_s"] / full["dt_s"])) + 7  # in the settling, after the compaction
    assert Runner(scene, out, device="cpu", progress=False).run(max_steps=cut) == {"stopped_at_step": cut}
    again = Runner(scene, out, device="cpu", resume=True, progress=False).run()
    for key in ("preparation", "drive_start", "settle_time_s", "steps"):
        assert again[key] == full[key], key
    assert full["preparation"]["compaction"]["steps"] > 0
    with h5py.File(tmp_path / "full" / "run.h5", "r") as a, h5py.File(out / "run.h5", "r") as b:
        for key in ("position", "velocity", "angular_velocity"):
            np.testing.assert_array_equal(a[f"snapshots/final/{key}"][...], b[f"snapshots/final/{key}"][...])
        np.testing.assert_array_equal(a["series/angular_momentum_z"][...], b["series/angular_momentum_z"][...])


def test_drive_start_records_bulk_packing_fraction(tmp_path, monkeypatch):
    """summary.json drive_start.packing_fraction_bulk (the bed at the start of the drive, on
    results.json shear_zone.packing_fraction_bulk's bins and bulk layer) equals a recomputation,
    written out here without the package's binning, from the grains captured at that moment: the
    grains with centres in r from 2 d to the last d/2 edge at or below R - d and z from dz to the
    last dz edge at or below z_s - d/2 (z_s the median of the 2d x 2d column tops), their volumes
    4/3 pi r^3 summed, over the annulus volume pi (r_hi^2 - r_lo^2)(z_hi - z_lo)."""
    text = TINY.read_text().replace("particle_count: 150", "particle_count: 400")
    text = text.replace("    every: 0.01\n", "    every: null\n").replace("    time: 0.02\n", "    time: 0.004\n")
    p = tmp_path / "deep.yaml"
    p.write_text(text)
    scene = load_scene(p)
    seen = {}
    original = Runner._drive_start_record

    def capture(self, row):
        seen["x"] = self.sim.grains()[0].copy()
        seen["radius"] = self.sim.model.host_radius[self.sim.model.host_kind == KIND_FREE].astype(np.float64)
        return original(self, row)

    monkeypatch.setattr(Runner, "_drive_start_record", capture)
    s = Runner(scene, tmp_path / "run", device="cpu", progress=False).run()
    rec = s["drive_start"]["packing_fraction_bulk"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["drive_start"]["packing_fraction_bulk"] == rec
    assert rec["unit"] == "1" and "0.5 d below the surface" in rec["definition"]
    assert 0.3 < rec["value"] < 0.74, rec

    x, rad = seen["x"], seen["radius"]
    d, R = scene.particles.diameter, 0.5 * scene.geometry.container_diameter
    tops: dict = {}
    for (cx, cy), z in zip(np.floor(x[:, :2] / (2 * d)).astype(int).tolist(), x[:, 2].tolist()):
        tops[(cx, cy)] = max(tops.get((cx, cy), -math.inf), z)
    z_s = float(np.median(list(tops.values())))
    assert rec["surface_height_m"] == z_s
    dr, dz = 0.5 * d, d
    r_lo = 2 * d
    r_hi = max((k + 1) * dr for k in range(1000) if (k + 1) * dr <= R - d)
    z_lo, z_hi = dz, max((j + 1) * dz for j in range(1000) if (j + 1) * dz <= z_s - 0.5 * d)
    assert z_hi > z_lo, "the bed is deep enough for a bulk layer above the first bin"
    r = np.hypot(x[:, 0], x[:, 1])
    inside = (r >= r_lo) & (r < r_hi) & (x[:, 2] >= z_lo) & (x[:, 2] < z_hi)
    phi = float(np.sum(4.0 / 3.0 * np.pi * rad[inside] ** 3)) / (math.pi * (r_hi**2 - r_lo**2) * (z_hi - z_lo))
    # a sum of N positive terms and a few products: relative rounding below N eps
    assert abs(rec["value"] - phi) <= len(x) * np.finfo(float).eps * phi, (rec["value"], phi)
    assert inside.sum() > 50


@pytest.mark.parametrize("orientation, checks", [("poured", 1), ("isotropic", 2)])
def test_isotropic_compacted_bed_is_preflighted_again(orientation, checks, tmp_path, monkeypatch, capsys):
    """The preflight (stability checks of the built layout) ran on the inserted cloud only; the
    isotropic compaction's bed, which is what settles and is driven, is checked again on the
    rebuilt Simulation: the second check sees the compacted layout (its grains lower than the
    inserted ones), a warning printed by the first is not repeated, and a refusal of the
    compacted bed names it and is refused like the first (SetupError: the CLI exits 2)."""
    from splitcell import stability
    from splitcell.scene import parse_scene

    seen = []
    check = stability.check_simulation

    def counting(sim):
        seen.append(float(np.mean(sim.layout.bodies.x[:, 2])))
        rep = check(sim)
        rep.findings.append(stability.Finding("guard", stability.WARN, "run.guard.every", 1, 1, "steps", "test warning"))
        return rep

    monkeypatch.setattr(stability, "check_simulation", counting)
    rice = Path(__file__).resolve().parent / "data" / "tiny_rice.yaml"
    text = rice.read_text().replace("  seed: 5\n", f"  seed: 5\n  orientation: {orientation}\n"
                                    + ("  compaction_time: 0.01\n" if orientation == "isotropic" else ""))
    sc = parse_scene(text.replace("    every: 0.01\n", "    every: null\n"), rice)
    Runner(sc, tmp_path / "ok", device="cpu", progress=False)
    assert len(seen) == checks
    if checks == 2:
        assert seen[1] < seen[0]  # the compacted bed, not the inserted cloud again
    assert capsys.readouterr().out.count("warning: guard: test warning") == 1
    if orientation == "isotropic":
        calls = []

        def refuse_second(sim):
            calls.append(1)
            rep = check(sim)
            if len(calls) == 2:
                rep.findings.append(stability.Finding("initial", stability.REFUSE, "fill.initial_overlap", 1, 0, "of d", "test refusal"))
            return rep

        monkeypatch.setattr(stability, "check_simulation", refuse_second)
        with pytest.raises(stability.StabilityError) as exc:
            Runner(sc, tmp_path / "refused", device="cpu", progress=False)
        assert str(exc.value).startswith("the compacted bed (fill.orientation: isotropic): refused before the start (1 stability problem(s)):")
        assert "- initial: test refusal" in str(exc.value)
        assert not (tmp_path / "refused").exists()  # refused before anything is written


def test_scene_differences_reads_an_older_checkpoint_scene():
    """A checkpoint written before a schema key existed (its resolved scene YAML lacks the key) is
    the same scene once read through the current schema (the key's default), so --resume accepts
    it; a changed value is named by its key path; a saved scene the schema cannot read differs as a whole."""
    from splitcell.runner import scene_differences
    from splitcell.scene import scene_to_yaml

    scene = load_scene(TINY)
    now = scene_to_yaml(scene)
    assert "compaction_dt_fraction: null" in now
    older = "\n".join(line for line in now.splitlines() if "compaction_dt_fraction" not in line) + "\n"
    assert older != now and scene_differences(older, scene) == []
    assert scene_differences(now.replace("omega: 5.0", "omega: 4.0"), scene) == ["drive.omega"]
    assert scene_differences("drive: {omega: [1, 2]}\n", scene)[0].startswith("the whole scene")
