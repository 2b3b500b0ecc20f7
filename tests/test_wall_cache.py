"""Wall contacts from the per-sphere candidate faces (kernels/walls.py: wall_cache, issue 19)
equal the BVH query bit for bit: force, torque, wall springs and disc torque, for spheres on the
flat disc and ring, on the curved side wall, at edges and vertices of the meshes (the disc's
centre among them, where its fan of faces meets), on the turning disc inside and beyond the
cached reach, and with a pool too small for every sphere's faces."""

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from splitcell.kernels.walls import WALL_POOL_PER_SPHERE
from splitcell.model import Contacts
from splitcell.scene import load_scene
from splitcell.simulation import Simulation

DATA = Path(__file__).parent / "data"


def _pair(n_steps: int = 0, pool: float | None = None):
    """Two copies of the tiny scene: a with the face cache (a fixed pool of `pool` entries per
    sphere if given, else the growing pool of WALL_POOL_PER_SPHERE), b with none (every query a
    BVH one, the default)."""
    scene = load_scene(DATA / "tiny.yaml")
    a = Simulation(scene, "cpu", graphs=True)
    if pool is not None:
        a.contacts = Contacts(a.model, capacity=a.contacts.capacity, wall_cache=pool, wall_grow=False)
    else:
        a.contacts = Contacts(a.model, capacity=a.contacts.capacity, wall_cache=WALL_POOL_PER_SPHERE)
    b = Simulation(scene, "cpu", a.layout, graphs=True)
    b.contacts = Contacts(b.model, capacity=a.contacts.capacity, wall_cache=0)
    for s in (a, b):
        s.start_drive(0.0)
        s.stepper.step(s.state, s.contacts, n_steps)
    return a, b


def _assert_same(a: Simulation, b: Simulation):
    for k in a.state.arrays:
        np.testing.assert_array_equal(getattr(a.state, k).numpy(), getattr(b.state, k).numpy(), err_msg=k)
    for k in ("wall_hist", "torque_acc", "wall_count"):
        np.testing.assert_array_equal(getattr(a.contacts, k).numpy(), getattr(b.contacts, k).numpy(), err_msg=k)


def test_settling_tiny_cell_same_with_and_without_cache():
    """6000 steps of the tiny cell settling onto the turning disc, ring and side wall."""
    a, b = _pair(6000)
    _assert_same(a, b)
    assert int(a.contacts.wall_count.numpy().sum()) >= 20  # the grains do lean on the walls
    nt = a.contacts.wall_ntri.numpy()
    assert (nt > 0).sum() >= 20  # and the cache served them
    assert a.stepper.disc_torque(a.contacts) == b.stepper.disc_torque(b.contacts)


def _probes(sim: Simulation, rng: np.random.Generator, r: float) -> np.ndarray:
    """Sphere centres (radius r) touching the walls, overlapping them by 0.1 r to 0.5 r: on
    faces, at vertices and at edge midpoints of each mesh, and one at the disc's centre (where
    the fan's faces outnumber the cache capacity)."""
    pts = []
    for w in sim.model.walls:
        mesh = w.mesh
        on = [trimesh.sample.sample_surface(mesh, 20, seed=int(rng.integers(1 << 30)))[0]]
        on.append(np.asarray(mesh.vertices)[rng.choice(len(mesh.vertices), 15)])
        e = np.asarray(mesh.edges_unique)[rng.choice(len(mesh.edges_unique), 15)]
        on.append(np.asarray(mesh.vertices)[e].mean(1))
        for p in np.vstack(on):
            inward = np.array([0.0, 0.0, 1.0]) if w.name != "side" else -np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])
            pts.append(p + inward * r * rng.uniform(0.5, 0.9))
    pts.append(np.array([0.0, 0.0, 0.7 * r]))
    return np.asarray(pts)


@pytest.mark.parametrize("pool", [None, 0.3])
def test_probe_spheres_on_faces_edges_vertices_and_turning_disc(pool):
    """pool None: the default, grown as needed; 0.3 entries per sphere, fixed: the spheres that
    do not fit use the BVH."""
    a, b = _pair(0, pool)
    rng = np.random.default_rng(19)
    free = np.nonzero(a.model.host_kind == 0)[0]
    r_min = float(a.model.host_radius[free].min())
    probes = _probes(a, rng, r_min)
    probes = np.vstack([probes[:-1][: len(free) - 1], probes[-1:]])  # keep the disc's centre
    idx = free[: len(probes)]
    assert len(probes) >= 100
    x = a.state.x.numpy().copy()  # (a CPU array's numpy() is a view)
    x[free] = np.array([0.0, 0.0, 0.04]) + np.arange(len(free))[:, None] * [1e-3, 0, 0]  # the rest away from the walls
    x[idx] = probes
    v = rng.normal(0.0, 0.05, (len(x), 3)).astype(np.float32)
    w = rng.normal(0.0, 5.0, (len(x), 3)).astype(np.float32)
    for s in (a, b):
        s.state.x.assign(x.astype(np.float32))
        s.state.x_lo.zero_()
        s.state.v.assign(v)
        s.state.w.assign(w)
        for _ in range(2):  # (the first build grows the default pool: the second one fills it)
            s.contacts.rebuild.fill_(1)
            s.stepper.step(s.state, s.contacts, 1)  # gather at this pose, then one step
    _assert_same(a, b)
    nt = a.contacts.wall_ntri.numpy()
    assert int(a.contacts.wall_count.numpy()[idx].sum()) >= 0.8 * len(idx)  # the probes do touch
    if pool is None:
        assert (nt[idx] > 0).sum() >= 0.8 * len(idx)  # the cache served them
        assert nt[idx[-1]] >= 20  # the disc's centre: its fan's faces (32) within reach
    else:
        assert (nt[idx] > 0).sum() >= 3 and (nt[idx] == -1).sum() >= 0.5 * len(idx)  # some fit, most did not
    # the disc turns with no rebuild in between: small angles stay within the cached reach,
    # larger ones take the sphere beyond it (BVH queries); the glued grains follow the pose
    for angle in (1e-4, 0.02, 0.1, 0.6):
        pose = np.zeros((len(a.stepper.poses), 4), np.float32)
        pose[:] = (np.cos(angle), np.sin(angle), 40.0, angle)
        for s in (a, b):
            s.stepper.poses.assign(pose)
            s.stepper._advance(s.state, s.contacts, 0)
        _assert_same(a, b)
    assert 2 * a.stepper.skin < 0.6 * 0.01  # at 0.6 rad a probe 10 mm out moves beyond 2 skin in the disc's frame
    assert a.stepper.disc_torque(a.contacts) == b.stepper.disc_torque(b.contacts)


PAY = textwrap.dedent(
    """
    from pathlib import Path
    from splitcell.scene import load_scene
    from splitcell.simulation import Simulation
    from splitcell.kernels.walls import make_wall_cache
    sim = Simulation(load_scene(Path(%r)), "cpu")
    sim.stepper.step(sim.state, sim.contacts, 3)
    print("wall_cache", len(make_wall_cache().module.execs), sim.contacts.wall_tri.shape[0])
    """
)


def test_scene_without_walls_compiles_no_wall_cache():
    """Pay for use: the Couette cell (no wall meshes) never loads the gather kernel, and its
    Contacts hold a one-entry placeholder for the face cache."""
    out = subprocess.run([sys.executable, "-c", PAY % str(DATA / "tiny_couette.yaml")], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("wall_cache")][0]
    assert line == "wall_cache 0 1"


def test_wall_cache_default_is_the_bvh_unless_asked(monkeypatch):
    """The cache is off by default (it measured slower on a GPU, BENCHMARKS.md issue 19 session 5);
    SPLITCELL_WALL_CACHE turns it on with a pool size, and a bad value names the variable and the fix."""
    from splitcell.model import wall_cache_default

    monkeypatch.delenv("SPLITCELL_WALL_CACHE", raising=False)
    assert wall_cache_default() == 0.0
    monkeypatch.setenv("SPLITCELL_WALL_CACHE", "4")
    assert wall_cache_default() == 4.0
    for bad in ("four", "-1", "nan"):
        monkeypatch.setenv("SPLITCELL_WALL_CACHE", bad)
        with pytest.raises(ValueError, match="SPLITCELL_WALL_CACHE.*number >= 0"):
            wall_cache_default()


def test_bad_wall_cache_env_is_a_setup_error_through_the_cli(monkeypatch, tmp_path, capsys):
    """`splitcell run` with a bad SPLITCELL_WALL_CACHE exits 2 with the message (a setup error
    naming the variable and the fix), not 3 (internal error)."""
    from splitcell.cli import main

    monkeypatch.setenv("SPLITCELL_WALL_CACHE", "four")
    rc = main(["run", str(DATA / "tiny.yaml"), "--out", str(tmp_path / "run"), "--max-steps", "1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "SPLITCELL_WALL_CACHE='four'" in err and "number >= 0" in err and "unset it" in err
    assert "internal error" not in err


@pytest.mark.parametrize("graphs", [False, True])
def test_pool_zero_launches_no_gather(monkeypatch, graphs):
    """With the face cache off (wall_cache = 0, the default) a neighbour build launches neither
    the gather kernel nor the pool reset, eager or in a captured graph; with a pool it does."""
    import warp as wp

    from splitcell.kernels.walls import make_wall_cache, wall_pool_reset

    launched = []
    real = wp.launch

    def counting(kernel, *args, **kwargs):
        launched.append(kernel)
        return real(kernel, *args, **kwargs)

    monkeypatch.setattr(wp, "launch", counting)
    scene = load_scene(DATA / "tiny.yaml")
    for pool, expect in ((0, False), (WALL_POOL_PER_SPHERE, True)):
        sim = Simulation(scene, "cpu", graphs=graphs)
        sim.contacts = Contacts(sim.model, capacity=sim.contacts.capacity, wall_cache=pool)
        sim.start_drive(0.0)
        launched.clear()
        sim.stepper.rebuild(sim.state, sim.contacts)
        sim.stepper.step(sim.state, sim.contacts, 50)
        assert sim.model.wall_count and len(launched) > 10
        gathered = [k for k in launched if k is make_wall_cache() or k is wall_pool_reset]
        assert bool(gathered) is expect, (pool, len(gathered))
        if pool == 0:
            assert (sim.contacts.wall_ntri.numpy() == -1).all()
