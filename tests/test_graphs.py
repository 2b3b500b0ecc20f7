"""Graph replay (CUDA graphs on a GPU; Warp's recorded graphs on the CPU) takes the same steps
as eager stepping, bit for bit: the same kernels in the same order, the rebuild test and a
slot overflow handled on the device."""

from pathlib import Path

import numpy as np
import pytest

from splitcell.model import Contacts
from splitcell.scene import load_scene
from splitcell.simulation import Simulation

DATA = Path(__file__).parent / "data"


def _state(sim: Simulation) -> dict:
    cnt, idx, hist, live = sim.contacts.table()
    out = {k: getattr(sim.state, k).numpy() for k in sim.state.arrays}
    w = int(cnt.max())  # entries beyond count are unused (and capacities may differ)
    idx, hist, live = idx[:, :w], hist[:, :w], live[:, :w]
    used = np.arange(w)[None, :] < cnt[:, None]
    live = np.where(used, live, 0)
    out.update(count=cnt, idx=np.where(used, idx, -1), live=live, hist=np.where(live[..., None] == 1, hist, 0.0))
    out.update(wall_hist=sim.contacts.wall_hist.numpy(), torque=sim.contacts.torque_acc.numpy())
    return out


def _pair(scene_file: str, device: str, settle: int, mode: str = "full"):
    scene = load_scene(DATA / scene_file)
    a = Simulation(scene, device, graphs=False)
    a.start_drive(0.0)
    a.stepper.step(a.state, a.contacts, settle)
    b = Simulation(scene, device, a.layout, graphs=True)
    b.stepper.graph_mode = mode
    b.start_drive(0.0)
    for k in a.state.arrays:
        getattr(b.state, k).assign(getattr(a.state, k).numpy())
    b.contacts = Contacts(b.model, capacity=a.contacts.capacity)
    for k in a.contacts.arrays:
        src = getattr(a.contacts, k).numpy()
        dst = getattr(b.contacts, k)
        assert dst.shape[0] == src.shape[0], k
        dst.assign(src)
    b.state.step, b.state.time = a.state.step, a.state.time
    b.contacts.torque_steps = a.contacts.torque_steps
    return a, b


def _assert_same(a: Simulation, b: Simulation):
    # b stepped by graph replay throughout: a failed capture or launch would have fallen back to
    # eager stepping (with a warning), and the comparison would prove nothing
    assert b.stepper.graphs and len(b.stepper._graphs) > 0, "graph replay fell back to eager stepping"
    assert not a.stepper.graphs
    sa, sb = _state(a), _state(b)
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)
    assert a.state.step == b.state.step and a.contacts.torque_steps == b.contacts.torque_steps


@pytest.mark.parametrize("mode", ["full", "split"])
@pytest.mark.parametrize("scene_file", ["tiny.yaml", "tiny_rice.yaml", "tiny_couette.yaml"])
def test_graph_replay_equals_eager(device, scene_file, mode):
    """From one state (lists rebuilt on both), 3 x 237 steps (chunks 64 ... 1, several neighbour
    builds inside the graphs, or between replays cut short by the rebuild flag in mode
    "split"): identical positions, velocities, springs and lists."""
    a, b = _pair(scene_file, device, 400, mode)
    a.contacts.rebuild.fill_(1)
    b.contacts.rebuild.fill_(1)
    b0 = a.contacts.builds
    for _ in range(3):
        a.stepper.step(a.state, a.contacts, 237)
        b.stepper.step(b.state, b.contacts, 237)
        _assert_same(a, b)
    assert a.contacts.builds - b0 >= 2  # the replays did rebuild on the device
    assert b.contacts.builds >= 2
    assert np.isclose(a.stepper.disc_torque(a.contacts), b.stepper.disc_torque(b.contacts), rtol=0, atol=0)


@pytest.mark.parametrize("mode", ["full", "split"])
def test_graph_overflow_grows_and_drops_nothing(device, mode):
    """A graph whose first build runs out of slots (2 per sphere in a dense bed) halts, grows
    the capacity, rebuilds and goes on: the same steps as eager stepping with a large list."""
    a, b = _pair("tiny.yaml", device, 3000, mode)
    a.contacts = Contacts(a.model, capacity=a.contacts.capacity)  # both rebuild, no springs
    b.contacts = Contacts(b.model, capacity=2)
    for n in (1, 64, 30):
        a.stepper.step(a.state, a.contacts, n)
        b.stepper.step(b.state, b.contacts, n)
        _assert_same(a, b)
    assert b.contacts.capacity > 2 and np.max(b.contacts.count.numpy()) > 2
    assert a.contacts.builds == b.contacts.builds >= 1


def test_split_mode_cuts_replays_at_rebuilds(device):
    """Mode "split": a replay stops at the step that raised the rebuild flag, so a run with
    several builds takes more replays than chunks, yet the same number of steps."""
    a, b = _pair("tiny.yaml", device, 400, "split")
    calls = []
    chunk = b.stepper._chunk

    def counted(state, contacts, k):
        done = chunk(state, contacts, k)
        calls.append((k, done))
        return done

    b.stepper._chunk = counted
    b0 = b.contacts.builds
    b.stepper.step(b.state, b.contacts, 640)
    assert sum(d for _, d in calls) == 640
    builds = b.contacts.builds - b0
    assert builds >= 2
    assert sum(1 for k, d in calls if d < k) >= 1  # some replay was cut short by a rebuild
    a.stepper.step(a.state, a.contacts, 640)
    _assert_same(a, b)


@pytest.mark.parametrize("scene_file", ["tiny.yaml", "tiny_rice.yaml"])
def test_device_series_match_host_reductions(device, scene_file):
    """Stepper.series (device reductions, one small read) gives the time-series row the host
    computes from full copies: disc torque, kinetic energy, contact counts, largest overlap and,
    for clumps, the order tensor of the axes."""
    from splitcell.shapes import order_tensor, order_tensor_from_moment
    from splitcell.solver import kinetic_energy

    scene = load_scene(DATA / scene_file)
    sim = Simulation(scene, device)
    sim.start_drive(0.0)
    st, c = sim.stepper, sim.contacts
    st.step(sim.state, c, 3000)  # settled enough to touch the walls and each other
    steps = c.torque_steps
    torque = float(np.sum(c.torque_acc.numpy(), dtype=np.float64)) / steps
    ke = kinetic_energy(sim.model, sim.state)
    pairs = float(np.sum(c.pair_count.numpy())) / 2
    walls = float(np.sum(c.wall_count.numpy()))
    ov = float(np.max(c.max_overlap.numpy()))
    axes = sim.grain_axes()
    row = st.series(sim.state, c)
    assert ke > 0 and pairs > 0 and walls > 0 and torque != 0.0
    assert row["drive_torque_z"] == pytest.approx(torque, rel=1e-6)
    assert row["kinetic_energy"] == pytest.approx(ke, rel=1e-6)
    assert row["contacts"] == pairs and row["wall_contacts"] == walls
    assert row["max_overlap"] == ov
    assert c.torque_steps == 0 and not np.any(c.torque_acc.numpy())  # reset, as disc_torque does
    if axes is not None:
        ref = order_tensor(axes)
        got = order_tensor_from_moment(row["ll"] / row["clumps"])
        np.testing.assert_allclose(got[0], ref[0], atol=1e-6)
        assert got[1] == pytest.approx(ref[1], abs=1e-6)
