"""Background writes (io/background.py, issue 19): the asynchronous HDF5 and VTK writers leave
the same files as the synchronous ones, drain before a backup and at close, re-raise a failed
write in the caller's thread, and write nothing after a failure."""

import threading

import h5py
import numpy as np
import pytest

from splitcell.io.background import Background
from splitcell.io.hdf5 import HDF5Writer

from test_io import DISC_CENTRE, make_walls, parse_pvd, particle_frame


def _fill(path, asynchronous: bool, rows: int = 40):
    rng = np.random.default_rng(5)
    h5 = HDF5Writer(path, static={"r": (np.arange(5.0), "m")}, provenance={"a": "b"}, series={"x": "m", "y": "1"},
                    asynchronous=asynchronous)
    buf = np.zeros((7, 3))
    for s in range(rows):
        buf[:] = rng.normal(size=(7, 3))  # the caller reuses its buffer: the queued write must not see later values
        h5.append(10 * (s + 1), {"x": float(s), "y": float(buf[0, 0])})
        h5.append_table("rows", 10 * (s + 1), {"v": buf, "t": [s * 0.1] * 7}, {"v": "m/s", "t": "s"})
        if s % 10 == 0:
            h5.write_snapshot(f"s{s}", {"position": buf}, {"step": 10 * (s + 1)})
            h5.set_attrs("measure", {"n": s})
    return h5


def _contents(path) -> dict:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, o: out.__setitem__(k, np.asarray(o[()])) if isinstance(o, h5py.Dataset) else None)
        out["measure.attrs"] = dict(f["measure"].attrs)
    return out


def test_async_hdf5_writes_the_same_file(tmp_path):
    a, b = tmp_path / "sync.h5", tmp_path / "async.h5"
    _fill(a, False).close()
    w = _fill(b, True)
    assert w.n_rows == 40
    w.close()
    ca, cb = _contents(a), _contents(b)
    assert sorted(ca) == sorted(cb) and len(ca) > 10
    for k in ca:
        if k == "measure.attrs":
            assert ca[k] == cb[k]
        else:
            np.testing.assert_array_equal(ca[k], cb[k], err_msg=k)


def test_backup_holds_every_row_queued_before_it(tmp_path):
    p = tmp_path / "run.h5"
    w = _fill(p, True, rows=25)
    w.backup()
    w.append(1000, {"x": -1.0, "y": -1.0})
    w.close()
    with h5py.File(w.backup_path, "r") as f:
        assert f["series/step"].shape[0] == 25 and f["series/step"][-1] == 250
        assert f["measure/rows/step"].shape[0] == 25 * 7
    with h5py.File(p, "r") as f:
        assert f["series/step"][-1] == 1000


def test_failed_write_raises_in_the_caller_and_stops_later_writes(tmp_path):
    p = tmp_path / "run.h5"
    w = HDF5Writer(p, static={}, provenance={}, series={"x": "m"}, asynchronous=True)
    w.append(1, {"x": 1.0})
    w.append_table("t", 1, {"v": np.zeros((3, 2))}, {})
    w.append_table("t", 2, {"v": np.zeros((3, 5))}, {})  # wrong row shape: fails in the worker
    w.append(2, {"x": 2.0})  # queued after the failure: skipped
    with pytest.raises((TypeError, ValueError, OSError)):
        w.drain()
    w.close()  # closes the file; the error was raised once
    with h5py.File(p, "r") as f:
        assert list(f["series/step"][()]) == [1]


def test_background_order_error_and_close():
    seen = []
    bg = Background("test")
    gate = threading.Event()
    bg.submit(gate.wait, 5.0)
    for k in range(5):
        bg.submit(seen.append, k)
    assert seen == []  # queued behind the gate: the caller did not wait
    gate.set()
    bg.drain()
    assert seen == [0, 1, 2, 3, 4]

    def boom():
        raise OSError(28, "No space left on device")

    bg.submit(boom)
    bg.submit(seen.append, 99)
    with pytest.raises(OSError, match="No space left"):
        bg.drain()
    bg.close()
    assert 99 not in seen
    with pytest.raises(RuntimeError, match="closed"):
        bg.submit(seen.append, 1)


def test_async_vtk_writes_the_same_frames(tmp_path):
    pyvista = pytest.importorskip("pyvista")
    from splitcell.io.vtk import VTKWriter

    dirs = {}
    for mode in (False, True):
        d = tmp_path / ("async" if mode else "sync")
        w = VTKWriter(d, make_walls(), rotating={"disc": DISC_CENTRE}, asynchronous=mode)
        for i, (t, ang) in enumerate(zip((0.0, 0.1, 0.2), (0.0, 0.3, 1.1))):
            pos, rad, data = particle_frame(i)
            w.write_frame(t, pos, rad, point_data=data, wall_angles={"disc": ang})
            pos[:] = np.nan  # the caller's arrays change after the call: the frame keeps its own copy
        assert w.n_frames == 3
        w.close()
        dirs[mode] = d
    assert parse_pvd(dirs[False]) == parse_pvd(dirs[True])
    for name in ("particles_000002.vtp", "wall_disc_000002.vtp"):
        a, b = pyvista.read(dirs[False] / "vtk" / name), pyvista.read(dirs[True] / "vtk" / name)
        np.testing.assert_array_equal(a.points, b.points)
        assert np.isfinite(b.points).all()
        for k in a.point_data:
            np.testing.assert_array_equal(a.point_data[k], b.point_data[k])


# ---------------------------------------------------------------- checkpoints (checkpoint.CheckpointWriter)


class _Dev:
    """A State/Contacts stand-in: warp arrays on the CPU under `arrays`."""

    def __init__(self, **arrays):
        import warp as wp

        self.arrays = list(arrays)
        for k, v in arrays.items():
            setattr(self, k, wp.array(v, dtype=wp.vec3 if v.ndim == 2 else wp.int32, device="cpu"))
        self.step, self.time, self.capacity, self.builds, self.torque_steps = 7, 0.5, 16, 3, 0


def test_background_checkpoint_waits_for_the_backup_and_holds_the_submitted_state(tmp_path):
    """CheckpointWriter: the state is copied at submit (later changes are not in the file), and the
    file is renamed only after run.h5.bak (queued behind the rows so far) is in place."""
    from splitcell import checkpoint

    h5 = _fill(tmp_path / "run.h5", True, rows=5)
    gate = threading.Event()
    h5._bg.submit(gate.wait, 10.0)  # hold the HDF5 worker: the backup cannot run yet
    h5.append(60, {"x": 6.0, "y": 0.0})
    x = np.arange(12.0).reshape(4, 3)
    st, co = _Dev(x=x), _Dev(count=np.array([1, 2, 3, 4]))
    backup = h5.backup_ticket()
    reached = threading.Event()

    class Spy:  # the writer's wait for the backup, seen from here
        def wait(self):
            reached.set()
            return backup.wait()

    w = checkpoint.CheckpointWriter()
    w.submit(tmp_path / "checkpoint.npz", state=st, contacts=co, arrays={"layout.x": x}, extra={"phase": 1}, after=[Spy()])
    st.x.zero_()  # the stepping goes on: the checkpoint holds the state at submit
    h5.append(70, {"x": 7.0, "y": 0.0})  # after the checkpoint: not in the backup
    assert reached.wait(10.0), "the writer did not wait for the backup before the rename"
    assert (tmp_path / "checkpoint.npz.tmp.npz").exists() and not (tmp_path / "checkpoint.npz").exists()
    assert not h5.backup_path.exists()
    gate.set()
    w.close()
    h5.close()
    d = np.load(tmp_path / "checkpoint.npz")
    assert np.array_equal(d["state.x"], x.astype(np.float32)) and list(d["contacts.count"]) == [1, 2, 3, 4]
    assert int(d["scalar.step"]) == 7 and w.written == 1
    with h5py.File(h5.backup_path, "r") as f:
        assert list(f["series/step"][-2:]) == [50, 60]
    assert sorted(x.name for x in tmp_path.iterdir()) == ["checkpoint.npz", "run.h5", "run.h5.bak"]


def test_background_checkpoint_is_not_renamed_after_a_failed_hdf5_write(tmp_path):
    """A run.h5 write that fails before the backup: the new checkpoint is dropped (the previous one
    stays byte for byte, no temporary), and the HDF5 writer raises the error."""
    from splitcell import checkpoint

    p = tmp_path / "checkpoint.npz"
    p.write_bytes(b"previous checkpoint")
    h5 = HDF5Writer(tmp_path / "run.h5", static={}, provenance={}, series={"x": "m"}, asynchronous=True)
    gate = threading.Event()
    h5._bg.submit(gate.wait, 10.0)  # the failure comes after the backup was asked for
    h5.append_table("t", 1, {"v": np.zeros((3, 2))}, {})
    h5.append_table("t", 2, {"v": np.zeros((3, 5))}, {})  # wrong row shape: fails in the worker
    w = checkpoint.CheckpointWriter()
    w.submit(p, state=_Dev(x=np.ones((2, 3))), contacts=_Dev(), arrays={}, extra={}, after=[h5.backup_ticket()])
    gate.set()
    w.close()
    assert p.read_bytes() == b"previous checkpoint" and w.dropped == 1 and w.written == 0
    with pytest.raises((TypeError, ValueError, OSError)):
        h5.close()
    assert not h5.backup_path.exists() and sorted(x.name for x in tmp_path.iterdir()) == ["checkpoint.npz", "run.h5"]


def test_a_write_queued_after_a_failure_is_refused_loudly():
    """After a failed write, drain raises once; a later submit raises again rather than queue a
    write the worker would skip (no silent loss), while a second drain or close is quiet."""
    bg = Background("test-sticky")

    def boom():
        raise OSError(28, "No space left on device")

    bg.submit(boom)
    with pytest.raises(OSError):
        bg.drain()
    with pytest.raises(OSError):
        bg.submit(print, "never written")
    bg.drain()
    bg.close()


def test_measure_table_chunks_hold_about_a_mebibyte(tmp_path):
    """/measure tables are chunked by about 1 MiB of rows (at most 4096): float32 scalars 4096 rows,
    3-vectors of float32 4096, a 600 kB row 1 (an operator-precedence slip once gave 2 to 32 rows)."""
    from splitcell.io.hdf5 import table_chunk_rows

    h5 = _fill(tmp_path / "a.h5", asynchronous=False, rows=2)
    h5.append_table("big", 1, {"w": np.zeros((2, 150_000), np.float32)}, {})
    h5.close()
    with h5py.File(tmp_path / "a.h5", "r") as f:
        assert f["measure/rows/v"].chunks == (4096, 3) and f["measure/rows/t"].chunks == (4096,)
        assert f["measure/rows/step"].chunks == (4096,) and f["measure/big/w"].chunks == (1, 150_000)
    assert table_chunk_rows(np.zeros((5, 3), np.float32)) == 4096 and table_chunk_rows(np.zeros((5, 1000), np.float64)) == 131
