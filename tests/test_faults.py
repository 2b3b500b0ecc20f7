"""Faults around a run: corrupt checkpoints, unreadable run.h5, failed writes, memory and disk estimates.

Cheap: no simulation steps; the HDF5 and checkpoint files are written directly."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from splitcell import checkpoint, resources
from splitcell.cli import main
from splitcell.io.hdf5 import HDF5Writer
from splitcell.scene import load_scene

TINY = Path(__file__).parent / "data" / "tiny.yaml"


def _writer(path: Path, rows: int) -> HDF5Writer:
    h5 = HDF5Writer(path, static={"r": (np.arange(3.0), "m")}, provenance={"a": "b"}, series={"x": "m"})
    for s in range(1, rows + 1):
        h5.append(s * 10, {"x": float(s)})
    return h5


def test_unreadable_h5_is_restored_from_the_checkpoint_backup(tmp_path):
    """run.h5 left unreadable (its superblock overwritten, as a kill inside a metadata flush can
    leave it): resuming falls back to run.h5.bak taken with the checkpoint and keeps every row up
    to the resume step."""
    p = tmp_path / "run.h5"
    h5 = _writer(p, 5)
    h5.backup()  # with the checkpoint at step 50
    h5.append(60, {"x": 6.0})
    h5.close()
    with open(p, "r+b") as f:
        f.write(b"\0" * 512)
    with pytest.raises(OSError):
        h5py.File(p, "r")
    h5 = HDF5Writer(p, static={}, provenance={}, series={"x": "m"}, resume_step=50)
    assert h5.n_rows == 5
    h5.append(60, {"x": 6.0})
    h5.close()
    with h5py.File(p, "r") as f:
        assert f["series/step"][...].tolist() == [10, 20, 30, 40, 50, 60]


def test_unreadable_h5_without_backup_is_a_clear_error(tmp_path):
    p = tmp_path / "run.h5"
    p.write_bytes(b"not hdf5")
    with pytest.raises(ValueError, match="cannot be read .* no backup run.h5.bak; rerun without --resume"):
        HDF5Writer(p, static={}, provenance={}, series={"x": "m"}, resume_step=5)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "not-a-checkpoint"])
def test_corrupt_checkpoint_is_a_clear_error(tmp_path, damage):
    """A truncated, overwritten or foreign checkpoint: CheckpointError saying what to do."""
    p = tmp_path / "checkpoint.npz"
    np.savez(p, **{k: np.zeros(3) for k in checkpoint.REQUIRED})
    good = p.read_bytes()
    if damage == "truncate":
        p.write_bytes(good[: len(good) // 2])
    elif damage == "garbage":
        p.write_bytes(bytes(range(256)))
    else:
        np.savez(p, other=np.zeros(2))
    with pytest.raises(checkpoint.CheckpointError, match="without --resume"):
        checkpoint.load(p)


def test_resume_from_corrupt_checkpoint_via_cli(tmp_path, capsys):
    """`splitcell run --resume` on a truncated checkpoint: exit status 2, the file named, the fix given."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"PK\x03\x04" + b"\0" * 100)
    assert main(["run", str(TINY), "--out", str(out), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "checkpoint.npz is truncated or corrupt" in err and "without --resume" in err and "Traceback" not in err


def test_failed_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    """A write that fails midway (disk full) leaves the previous checkpoint byte for byte and no
    temporary file."""
    p = tmp_path / "checkpoint.npz"
    p.write_bytes(b"previous checkpoint")

    def full(path, **data):
        Path(path).write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(np, "savez", full)

    class Empty:
        arrays = ()
        step, time, capacity, builds, torque_steps = 0, 0.0, 16, 0, 0

    with pytest.raises(OSError):
        checkpoint.save(p, state=Empty(), contacts=Empty(), arrays={}, extra={})
    assert p.read_bytes() == b"previous checkpoint"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["checkpoint.npz"]


def test_atomic_text_write(tmp_path, monkeypatch):
    p = tmp_path / "summary.json"
    checkpoint.write_text_atomic(p, json.dumps({"a": 1}))
    assert json.loads(p.read_text()) == {"a": 1}
    assert [x.name for x in tmp_path.iterdir()] == ["summary.json"]


def test_memory_estimate_scales_with_the_counts():
    """The estimate is linear in the sphere count: per sphere 200 B of arrays plus 2 x 32 slots of
    17 B (resources.py); glued grains add at most a dense layer on the disc (tiny: disc of 7 d
    diameter: 0.907 x 49 = 44.4, so at most 45 spheres)."""
    sc = load_scene(TINY)
    est = resources.estimate(sc)
    assert est.grains == 150 and 150 < est.spheres <= 150 + 45
    per = resources.SPHERE_BYTES + 2 * resources.SLOTS * resources.SLOT_BYTES
    assert est.device_bytes == est.spheres * per
    big = sc.model_copy(update={"geometry": sc.geometry.model_copy(update={"particle_count": 10**12})})
    with pytest.raises(resources.ResourceError, match="not enough memory: the run needs about .* GiB of host memory, .* is free"):
        resources.check_memory(big, "cpu")


def test_disk_estimate_refuses_when_the_outputs_do_not_fit(tmp_path, monkeypatch):
    """Outputs against the free space of --out: refused with both figures and the keys to change."""
    sc = load_scene(TINY)
    need = resources.disk_estimate(sc)
    assert need > 0
    import shutil

    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10 * need, 10 * need, need // 2))
    with pytest.raises(resources.ResourceError, match="not enough disk space .*outputs.vtk.every"):
        resources.check_disk(sc, tmp_path / "out")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10 * need, 0, 2 * need))
    assert resources.check_disk(sc, tmp_path / "out") == need


def test_read_only_out_is_refused_before_writing(tmp_path, monkeypatch, capsys):
    """An --out that cannot be written (here os.open raising EROFS, as on a read-only mount):
    exit status 2 and a one-line message; the folder's files are untouched."""
    import os

    from splitcell import lock

    out = tmp_path / "out"
    out.mkdir()
    (out / "run.h5").write_bytes(b"earlier results")
    real = os.open

    def ro(path, flags, *a):
        if str(path).endswith(lock.LOCK_NAME):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real(path, flags, *a)

    monkeypatch.setattr(lock.os, "open", ro)
    with pytest.raises(lock.LockError, match="cannot write into the output folder .*Read-only file system"):
        with lock.run_lock(out):
            pass
    assert (out / "run.h5").read_bytes() == b"earlier results"


def test_unreadable_scene_file(tmp_path, monkeypatch, capsys):
    """A scene file that cannot be read (permissions; simulated, as root reads everything): exit
    status 2 naming the file and the fix."""
    p = tmp_path / "scene.yaml"
    p.write_text(TINY.read_text())

    def denied(self):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "scene.yaml" in err and "cannot read the scene file: Permission denied" in err and "chmod" in err


def _model_arrays(n: int = 4):
    """A State- and Contacts-like pair (the attributes restore uses) of n spheres on the CPU."""
    import types

    import warp as wp

    st = types.SimpleNamespace(arrays=["x", "x_lo", "v"], step=0, time=0.0)
    for k in st.arrays:
        setattr(st, k, wp.zeros(n, dtype=wp.vec3, device="cpu"))
    ct = types.SimpleNamespace(arrays=["count"], device="cpu", count=wp.zeros(n, dtype=wp.int32, device="cpu"),
                               wall_ntri=wp.zeros(n, dtype=wp.int32, device="cpu"))
    return st, ct


def _checkpoint_data(n: int = 4) -> dict:
    rng = np.random.default_rng(5)
    data = {"state.x": rng.random((n, 3)).astype(np.float32), "state.x_lo": np.zeros((n, 3), np.float32),
            "state.v": rng.random((n, 3)).astype(np.float32), "contacts.count": np.arange(n, dtype=np.int32)}
    data.update({k: np.asarray(7) for k in ("scalar.step", "scalar.capacity", "scalar.builds", "scalar.torque_steps")})
    data["scalar.time"] = np.asarray(0.25)
    return data


@pytest.mark.parametrize("damage, named", [
    ("drop contacts.count", "lacks contacts.count"),
    ("drop state.v", "lacks state.v"),
    ("short state.x", "state.x (3 rows, the model has 4)"),
    ("scalar state.v", "state.v (no rows, the model has 4)"),
])
def test_checkpoint_that_does_not_fit_the_model_is_a_checkpoint_error(damage, named):
    """restore on a checkpoint missing an array or with other sphere counts: CheckpointError naming
    the array and the fix (not a bare ValueError)."""
    data = _checkpoint_data()
    what, key = damage.split(" ")
    if what == "drop":
        del data[key]
    elif what == "short":
        data[key] = data[key][:3]
    else:
        data[key] = np.asarray(1.0)
    st, ct = _model_arrays()
    with pytest.raises(checkpoint.CheckpointError) as exc:
        checkpoint.restore(data, state=st, contacts=ct)
    assert named in str(exc.value) and "without --resume" in str(exc.value)


def test_checkpoint_without_the_low_position_parts_restores():
    """A checkpoint written before positions had a low part (no state.x_lo) restores with x_lo = 0
    (exact) instead of being refused as a model mismatch."""
    data = _checkpoint_data()
    del data["state.x_lo"]
    st, ct = _model_arrays()
    st.x_lo.fill_(1.0)
    checkpoint.restore(data, state=st, contacts=ct)
    np.testing.assert_array_equal(st.x.numpy(), data["state.x"])
    np.testing.assert_array_equal(st.x_lo.numpy(), np.zeros((4, 3), np.float32))
    np.testing.assert_array_equal(ct.count.numpy(), data["contacts.count"])
    assert (st.step, st.time, ct.capacity, ct.wall_ntri.numpy().tolist()) == (7, 0.25, 7, [-1] * 4)


def test_an_error_mid_run_closes_the_writers(tmp_path, monkeypatch):
    """An exception other than Ctrl-C or a guard stop (here an OSError from a sample) still closes
    run.h5 and stops every background writer, so the file is readable at once and no worker
    thread outlives the run (a Dask worker or a test process goes on)."""
    import threading

    from splitcell.io import background
    from splitcell.runner import Runner

    scene = load_scene(Path(__file__).parent / "data" / "tiny.yaml")
    r = Runner(scene, tmp_path / "out", device="cpu", progress=False)
    calls = {"n": 0}
    real = Runner._op_series

    def failing(self, lp, step):
        calls["n"] += 1
        if calls["n"] == 5:
            raise OSError(errno.EIO, "Input/output error")
        return real(self, lp, step)

    monkeypatch.setattr(Runner, "_op_series", failing)
    with pytest.raises(OSError, match="Input/output"):
        r.run()
    with h5py.File(tmp_path / "out" / "run.h5", "r") as f:  # closed by the runner: opens, holds rows
        assert len(f["series/step"]) >= 1
    alive = [t for t in threading.enumerate() if any(t is bg._thread for bg in list(background._LIVE))]
    assert not alive, alive


# every scalar and array Runner reads on --resume (runner.py: __init__ and _start), none optional
RESUME_READS = ("scalar.scene_yaml", "scalar.cloud_top", "scalar.container_height", "scalar.phase", "scalar.t_drive",
                "scalar.settle_time", "scalar.wall_s", "scalar.drive_steps", "profile.sum", "profile.count",
                "profile.torque_rows", "layout.x", "layout.radius", "layout.kind")


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """A real checkpoint of the tiny cell, stopped after a few steps (vtk off: no pyvista needed)."""
    from splitcell.runner import Runner

    out = tmp_path_factory.mktemp("ckpt") / "run"
    scene = load_scene(TINY).model_copy(deep=True)
    scene.outputs.vtk.every = None
    assert Runner(scene, out, device="cpu", progress=False).run(max_steps=20) == {"stopped_at_step": 20}
    with np.load(out / "checkpoint.npz") as f:
        data = {k: f[k] for k in f.files}
    return scene, out, data


@pytest.mark.parametrize("key", RESUME_READS)
def test_checkpoint_missing_what_resume_reads_is_a_checkpoint_error(tiny_checkpoint, key, tmp_path):
    """A checkpoint lacking any value the runner reads on resume used to end in a KeyError traceback
    (setup or the loop's start): load refuses it, naming the key and the fix."""
    _, _, data = tiny_checkpoint
    assert key in data  # the runner writes it
    p = tmp_path / "checkpoint.npz"
    np.savez(p, **{k: v for k, v in data.items() if k != key})
    with pytest.raises(checkpoint.CheckpointError) as exc:
        checkpoint.load(p)
    msg = str(exc.value)
    assert f"lacks {key}:" in msg and "without --resume" in msg and "a copy of the checkpoint" in msg


def test_resume_from_a_checkpoint_missing_a_scalar_is_refused_at_setup(tiny_checkpoint, tmp_path, capsys):
    """Through the runner: --resume with scalar.t_drive gone is a RunError (the CLI: exit 2) at setup, not a KeyError."""
    import shutil

    from splitcell.runner import RunError, Runner

    scene, out0, data = tiny_checkpoint
    out = tmp_path / "run"
    shutil.copytree(out0, out)
    np.savez(out / "checkpoint.npz", **{k: v for k, v in data.items() if k != "scalar.t_drive"})
    with pytest.raises(RunError, match=r"--resume: the checkpoint .* lacks scalar.t_drive: .*without --resume"):
        Runner(scene, out, device="cpu", resume=True, progress=False).run()


def test_resume_from_a_checkpoint_without_timings_counts_them_as_zero_and_says_so(tiny_checkpoint, tmp_path):
    """An older checkpoint has no scalar.timings_json: it still resumes; timings_s counts the part
    before the resume as 0 and its note says so (the one with it: test_run.py test_resume_equals_uninterrupted)."""
    import shutil

    from splitcell.runner import Runner

    scene, out0, data = tiny_checkpoint
    assert "scalar.timings_json" in data
    out = tmp_path / "run"
    shutil.copytree(out0, out)
    np.savez(out / "checkpoint.npz", **{k: v for k, v in data.items() if k != "scalar.timings_json"})
    tm = Runner(scene, out, device="cpu", resume=True, progress=False).run()["timings_s"]
    assert tm["before_resume_s"] == 0 and "without stored timings" in tm["note"]
    assert tm["total_s"] == pytest.approx(sum(tm["phases"].values())) and tm["total_s"] > 0


def test_resume_adds_the_phases_the_checkpoint_carries(tiny_checkpoint, tmp_path):
    """The invocations before a resume count with the wall seconds the checkpoint carries
    (scalar.timings_json): with 1000 s put on each of its phases, every phase of the resumed run's
    timings_s is at least that, before_resume_s is their sum and total_s the sum of all phases
    (so above before_resume_s by this invocation's own seconds)."""
    import json
    import shutil

    from splitcell.runner import Runner

    scene, out0, data = tiny_checkpoint
    before = {k: v + 1000.0 for k, v in json.loads(str(data["scalar.timings_json"])).items()}
    out = tmp_path / "run"
    shutil.copytree(out0, out)
    np.savez(out / "checkpoint.npz", **{**data, "scalar.timings_json": np.array(json.dumps(before))})
    summary = Runner(scene, out, device="cpu", resume=True, progress=False).run()
    tm = summary["timings_s"]
    assert tm["before_resume_s"] == pytest.approx(sum(before.values())) and "note" not in tm
    assert all(tm["phases"][k] >= v for k, v in before.items())
    assert tm["total_s"] == pytest.approx(sum(tm["phases"].values()))
    assert tm["before_resume_s"] < tm["total_s"] < tm["before_resume_s"] + 1000.0  # this invocation: seconds, not 1000s


def test_checkpoint_with_part_of_a_clump_layout_is_a_checkpoint_error(tiny_checkpoint, tmp_path):
    """layout.body_x without body_q and body_template (a clump scene's layout cut short) is refused
    by load, naming both, instead of a KeyError while the layout is rebuilt."""
    _, _, data = tiny_checkpoint
    p = tmp_path / "checkpoint.npz"
    np.savez(p, **data, **{"layout.body_x": np.zeros((2, 3))})
    with pytest.raises(checkpoint.CheckpointError, match="lacks layout.body_q, layout.body_template: .*without --resume"):
        checkpoint.load(p)
    np.savez(p, **data)  # a sphere scene's checkpoint: no body layout at all, loads
    assert set(checkpoint.load(p)) == set(data)
