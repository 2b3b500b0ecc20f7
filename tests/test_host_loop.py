"""The drive loop's host work (issue 19): a series row is one device reduction and one read
(L_z, the largest overlap and the build counter folded into make_sphere_series /
make_clump_series), the profile row and the sample of a step share one host copy and one surface
height, surface_height works column by column. Each is pinned against the computation it
replaced (the separate reductions, the host arrays, the old formula)."""

from pathlib import Path

import numpy as np
import pytest

from splitcell.frames import surface_height
from splitcell.kernels.observe import make_clump_series, make_sphere_series
from splitcell.runner import Runner
from splitcell.scene import load_scene
from splitcell.simulation import Simulation

DATA = Path(__file__).resolve().parent / "data"


def _stirred(scene_file: str, steps: int = 20) -> Simulation:
    """The scene's Simulation after a few steps, with random velocities and spins on every
    grain (so L_z has terms of both signs) and the drive started (the glued grains move)."""
    sim = Simulation(load_scene(DATA / scene_file), "cpu")
    sim.start_drive(0.0)
    sim.stepper.step(sim.state, sim.contacts, steps)
    rng = np.random.default_rng(7)
    st = sim.state
    names = ("body_v", "body_w", "body_l") if sim.model.clump_count else ("v", "w")
    for name in names:
        a = getattr(st, name)
        h = a.numpy()
        # 0.05 m/s, 0.05 rad/s; a clump's spin angular momentum l that of a grain rolling at 0.05 m/s
        # (I 0.05 / r; not 0.05 kg m^2/s, which would outweigh the orbital m (x v_y - y v_x) by 10^6
        # and hide it below the comparison's rounding)
        roll = 0.05 / (0.5 * sim.scene.particles.diameter) * float(np.mean(sim.model.host_clumps["inertia"])) if sim.model.clump_count else 0.0
        sd = roll if name == "body_l" else 0.05
        a.assign((h + rng.normal(0, sd, h.shape)).astype(np.float32))
    return sim


def _host_lz(sim: Simulation) -> tuple[float, float]:
    """L_z of the free grains from the host arrays (float64 products of the float32 state, as
    documented in Simulation.angular_momentum_z), and the sum of the terms' magnitudes."""
    m, st = sim.model, sim.state
    if m.clump_count:
        mass = (np.float32(1.0) / m.body_inv_mass.numpy()).astype(np.float64)
        x = st.body_positions()
        v = st.body_v.numpy().astype(np.float64)
        terms = mass * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + st.body_l.numpy()[:, 2].astype(np.float64)
    else:
        free = m.host_kind == 0
        mass = (np.float32(1.0) / m.inv_mass.numpy()[free]).astype(np.float64)
        x = st.positions()[free]
        v = st.v.numpy()[free].astype(np.float64)
        r = m.radius.numpy()[free].astype(np.float64)
        w = st.w.numpy()[free].astype(np.float64)
        terms = mass * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + 0.4 * mass * r * r * w[:, 2]
    return float(np.sum(terms)), float(np.sum(np.abs(terms)))


@pytest.mark.parametrize("scene_file", ["tiny.yaml", "tiny_rice.yaml"])
def test_series_row_folds_lz_overlap_and_builds_into_one_reduction(scene_file):
    sim = _stirred(scene_file)
    st, c = sim.stepper, sim.contacts
    assert st.series_sums == ("angular_momentum_z",)  # the split-bottom cell asks for L_z
    lz_separate = sim.angular_momentum_z()  # the separate kernels (sphere_/clump_angular_momentum_z)
    lz_host, scale = _host_lz(sim)
    ov = float(np.max(c.max_overlap.numpy()))
    builds = c.builds
    row = st.series(sim.state, c)
    assert row["angular_momentum_z"] == lz_separate  # same per-thread sums, same atomic order on the CPU
    assert abs(row["angular_momentum_z"] - lz_host) <= 1e-12 * scale  # float64 sums, another order
    assert abs(lz_host) > 1e-3 * scale  # not a sum that cancels to rounding
    assert row["max_overlap"] == ov > 0.0
    assert row["neighbour_builds"] == builds >= 1
    plain = st.series(sim.state, c, sums=())
    assert "angular_momentum_z" not in plain and plain["kinetic_energy"] == row["kinetic_energy"]
    with pytest.raises(ValueError, match="unknown sums"):
        st.series(sim.state, c, sums=("angular_momentum_x",))


@pytest.mark.parametrize("scene_file", ["tiny.yaml", "tiny_rice.yaml"])
def test_series_row_with_fewer_threads_than_grains(scene_file, monkeypatch):
    """On a large bed (GPU: more grains than SERIES_THREADS) each thread walks several spheres
    (clumps): with 3 threads the row's largest overlap is still the largest of all, the counts
    their totals, L_z and the kinetic energy the host sums, as with one sphere per thread."""
    import splitcell.kernels.observe as observe
    import splitcell.solver as solver

    sim = _stirred(scene_file)
    st, c = sim.stepper, sim.contacts
    full = st.series(sim.state, c)
    monkeypatch.setattr(solver, "SERIES_THREADS", 3)
    monkeypatch.setattr(observe, "SERIES_THREADS", 3)
    assert sim.model.sphere_count > 3 * 10  # every thread walks many spheres
    row = st.series(sim.state, c)
    ov = c.max_overlap.numpy()
    assert row["max_overlap"] == float(np.max(ov)) > 0.0
    assert np.sum(ov == np.max(ov)) == 1  # one largest: a thread that loses it reports less
    assert row["contacts"] == float(np.sum(c.pair_count.numpy())) / 2 and row["wall_contacts"] == float(np.sum(c.wall_count.numpy()))
    assert row["neighbour_builds"] == c.builds
    lz_host, scale = _host_lz(sim)
    assert abs(row["angular_momentum_z"] - lz_host) <= 1e-12 * scale
    assert row["angular_momentum_z"] == sim.angular_momentum_z()  # the same 3-thread walk
    assert row["kinetic_energy"] == pytest.approx(full["kinetic_energy"], rel=1e-12)


def test_series_kernels_are_pay_for_use():
    """L_z is compiled into the sphere kernel only where there are free spheres, into the clump
    kernel only for clumps; the Couette cell asks for none."""
    rice = Simulation(load_scene(DATA / "tiny_rice.yaml"), "cpu")
    assert rice.model.free_count == 0
    assert rice.stepper._series_kernels(rice.stepper.series_sums) == (make_sphere_series(False), make_clump_series(True))
    spheres = Simulation(load_scene(DATA / "tiny.yaml"), "cpu")
    assert spheres.stepper._series_kernels(spheres.stepper.series_sums)[0] is make_sphere_series(True)
    couette = Simulation(load_scene(DATA / "tiny_couette.yaml"), "cpu")
    assert couette.stepper.series_sums == ()
    assert couette.stepper._series_kernels(())[0] is make_sphere_series(False)
    assert "angular_momentum_z" not in couette.stepper.series(couette.state, couette.contacts)


def _surface_height_2d(x, d):
    """frames.surface_height as it was: keys of the (n, 2) array at once."""
    key = np.floor(x[:, :2] / (2 * d)).astype(np.int64)
    key -= key.min(0)
    flat = key[:, 0] * (int(key[:, 1].max()) + 1) + key[:, 1]
    top = np.full(int(flat.max()) + 1, -np.inf)
    np.maximum.at(top, flat, x[:, 2])
    return float(np.median(top[np.bincount(flat, minlength=len(top)) > 0]))


@pytest.mark.parametrize("seed", range(4))
def test_surface_height_is_the_old_formula(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5000))
    d = float(rng.uniform(5e-4, 5e-3))
    x = np.column_stack([rng.uniform(-0.14, 0.1, n), rng.uniform(-0.05, 0.14, n), rng.uniform(0, 0.03, n)])
    x[: n // 3, :2] = np.round(x[: n // 3, :2] / (2 * d)) * 2 * d  # centres on the column edges
    assert surface_height(x, d) == _surface_height_2d(x, d)
    # a column's top is its highest centre: raising one grain above the rest of its column moves the median
    assert surface_height(np.array([[0.0, 0.0, 0.01], [3e-3, 0.0, 0.02], [0.0, 0.0, 0.05]]), 1e-3) == 0.035


def test_the_step_s_observers_share_one_host_copy(tmp_path, monkeypatch):
    """Through the staged path (State.host's pinned buffers on CUDA, forced on the CPU): one copy
    per step, shared; after a step the next _grains() reads the new state into the buffers."""
    from splitcell.model import State

    host = State.host
    monkeypatch.setattr(State, "host", lambda self, *names, staged=None: host(self, *names, staged=True))
    r = Runner(load_scene(DATA / "tiny.yaml"), tmp_path / "run", device="cpu", progress=False)
    sim = r.sim
    n = sim.model.free_count
    x1, v1 = r._grains()
    assert not np.shares_memory(v1, sim.state.v.numpy())  # a buffer, not a view of the state
    assert r._grains()[0] is x1  # the same step: the same copy
    z1 = r._surface_height(x1)
    assert z1 == surface_height(sim.state.positions()[:n], r.scene.particles.diameter)
    v1_before = v1.copy()
    sim.stepper.step(sim.state, sim.contacts, 5)
    assert not np.array_equal(sim.state.v.numpy()[:n], v1_before)  # the step moved the grains
    x2, v2 = r._grains()
    assert x2 is not x1 and not np.array_equal(x2, x1)  # a new step: a new copy
    np.testing.assert_array_equal(x2, (sim.state.x.numpy()[:n].astype(np.float64) + sim.state.x_lo.numpy()[:n]))
    assert not np.array_equal(v2, v1_before)
    np.testing.assert_array_equal(v2, sim.state.v.numpy()[:n])  # the state's own memory, not the buffer
    assert "surface_height" not in r._at  # and the surface height of the new positions, when asked


def test_rotate_x_is_rotate_of_e_x_bit_for_bit():
    """Simulation.grain_axes uses shapes.rotate_x: the same numbers as rotate(q, e_x), signed
    zeros included (inplane_angle tells -0.0 from 0.0 before it folds), also for quaternions
    that are not unit (float32 state)."""
    from splitcell.shapes import random_quaternions, rotate, rotate_x

    import itertools

    rng = np.random.default_rng(3)
    corners = list(itertools.product([0.0, -0.0, 1.0, -1.0, 0.5, -0.5], repeat=4))  # signed zeros in every slot
    q = np.vstack([
        random_quaternions(2000, rng).astype(np.float32).astype(np.float64),
        rng.normal(size=(500, 4)),  # not unit
        np.array(corners),
    ])
    want = rotate(q, np.tile([1.0, 0.0, 0.0], (len(q), 1)))
    got = rotate_x(q)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    assert np.signbit(want).any() and (want == 0).any()  # the special rows do reach signed zeros


def test_surface_profile_is_the_old_formula():
    """SurfaceProfile.observe (one gather, counts by bincount) against its earlier form, over
    three rows (the sums run on): grains on the axis (r = 0) and beyond the last bin included."""
    from splitcell.runner import SurfaceProfile

    d, r_max = 2e-3, 0.02
    new, old = SurfaceProfile(r_max, d), SurfaceProfile(r_max, d)
    rng = np.random.default_rng(5)
    for _ in range(3):
        n = 3000
        r = rng.uniform(0, 1.2 * r_max, n)
        p = rng.uniform(0, 2 * np.pi, n)
        x = np.column_stack([r * np.cos(p), r * np.sin(p), rng.uniform(0, 0.01, n)])
        x[:20, :2] = 0.0
        v = rng.normal(0, 0.01, (n, 3)).astype(np.float32)
        new.observe(x, v)
        z_top = surface_height(x, d)
        sel = x[:, 2] > z_top - 2 * d
        rr = np.hypot(x[sel, 0], x[sel, 1])
        ok = rr > 0
        omega = (x[sel, 0] * v[sel, 1] - x[sel, 1] * v[sel, 0])[ok] / rr[ok] ** 2
        k = np.digitize(rr[ok], old.edges) - 1
        good = (k >= 0) & (k < len(old.sum))
        np.add.at(old.sum, k[good], omega[good])
        np.add.at(old.count, k[good], 1)
    assert old.count.sum() > 0 and np.count_nonzero(old.count) > 5
    np.testing.assert_array_equal(new.sum, old.sum)
    np.testing.assert_array_equal(new.count, old.count)


def test_state_host_reads_through_reused_buffers():
    """State.host: the staged path (pinned buffers on CUDA; forced here on the CPU) gives the
    arrays' values, reuses one buffer per name, and shows the state of its own call."""
    sim = Simulation(load_scene(DATA / "tiny_rice.yaml"), "cpu")
    st = sim.state
    names = ("body_x", "body_x_lo", "body_v")
    a = st.host(*names, staged=True)
    for n, h in zip(names, a):
        np.testing.assert_array_equal(h, getattr(st, n).numpy())
    buf = st._host_buf["body_x"]
    sim.stepper.step(st, sim.contacts, 5)
    x0 = a[0].copy()
    b = st.host(*names, staged=True)
    assert st._host_buf["body_x"] is buf  # reused, not reallocated
    np.testing.assert_array_equal(b[0], st.body_x.numpy())
    assert not np.array_equal(b[0], x0)  # the grains fell: the buffer holds the new step
    np.testing.assert_array_equal(sim.grains()[0], b[0].astype(np.float64) + b[1])


def test_a_cells_unknown_series_sum_is_refused_when_the_simulation_is_built(monkeypatch):
    """Cell.series_sums is checked where it is set (Simulation), not at the first series row."""
    from splitcell.cells.split_bottom import SplitBottom

    monkeypatch.setattr(SplitBottom, "series_sums", ("angular_momentum_x",))
    with pytest.raises(ValueError, match=r"SplitBottom.series_sums: unknown sums \['angular_momentum_x'\]; known: angular_momentum_z"):
        Simulation(load_scene(DATA / "tiny.yaml"), "cpu")
