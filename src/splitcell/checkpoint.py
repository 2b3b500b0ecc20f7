"""Checkpoints: the whole dynamic state of a run in one .npz, written atomically.

The file is written to a temporary name and renamed over the old one, so a process killed at
any moment leaves either the previous checkpoint or the new one, never a mix; a write that fails
(disk full, read-only folder) removes its temporary file and leaves the previous checkpoint.

`save` writes in the caller's thread. `CheckpointWriter` (the runner's, issue 19) copies the
arrays to host buffers in the caller's thread (on a GPU the device-to-host copy, into pinned
buffers kept for the run) and writes the file in a background thread: the stepping goes on
while the ~300 MB of a paper-sized state are written. The rename waits for `after` tickets (the
run.h5 backup and the VTK frames queued before the checkpoint, io/background.py), so the new
checkpoint appears only once every row and frame up to its step is on disk; if one of those
writes failed, the checkpoint is not renamed (the failed writer raises its own error). At most
one checkpoint is pending: the next one, and close, wait for it.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from . import chaos
from .io.background import Background, Ticket
from .model import Contacts, State

# everything restore and the runner read on --resume (runner.py: Runner.__init__ and _start), checked
# by load so that a checkpoint lacking one is a CheckpointError, not a KeyError mid-setup
REQUIRED = ("scalar.step", "scalar.time", "scalar.capacity", "scalar.builds", "scalar.torque_steps", "scalar.scene_yaml",
            "scalar.phase", "scalar.t_drive", "scalar.settle_time", "scalar.wall_s", "scalar.drive_steps",
            "scalar.cloud_top", "scalar.container_height", "profile.sum", "profile.count", "profile.torque_rows",
            "layout.x", "layout.radius", "layout.kind")
# optional (absent from older checkpoints; the runner falls back): scalar.compaction_json, scalar.drive_start_json,
# scalar.timings_json (the wall seconds by phase of the run so far; absent: counted as 0, said in summary timings_s.note)
# a clump scene's layout: all three or none (the runner reads the others when layout.body_x is present)
BODY_LAYOUT = ("layout.body_x", "layout.body_q", "layout.body_template")


class CheckpointError(ValueError):
    """A checkpoint that cannot be read back: truncated, corrupt, or not a splitcell checkpoint."""


def write_text_atomic(path: Path, text: str) -> None:
    """Write a small text file (summary.json, ...) so that a kill leaves the old or the new one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def collect(host: dict, contacts: Contacts, state: State, arrays: dict, extra: dict) -> dict:
    """A checkpoint's named arrays: the host copies of State and Contacts (`host`, by full name),
    the host arrays (copied: the caller may change them later) and the scalars."""
    data = dict(host)
    data.update({k: np.array(v, copy=True) for k, v in arrays.items()})  # "layout.x", "profile.sum", ...
    scalars = dict(
        step=state.step,
        time=state.time,
        capacity=contacts.capacity,
        builds=contacts.builds,
        torque_steps=contacts.torque_steps,
    )
    scalars.update(extra)
    for k, v in scalars.items():
        data[f"scalar.{k}"] = np.asarray(v)
    return data


def _device_arrays(state: State, contacts: Contacts) -> list[tuple[str, object]]:
    return [(f"state.{k}", getattr(state, k)) for k in state.arrays] + [
        (f"contacts.{k}", getattr(contacts, k)) for k in contacts.arrays
    ]


def host_arrays(state: State, contacts: Contacts) -> dict:
    """Every State and Contacts array a checkpoint holds, on the host (on the CPU device: views
    of the arrays, valid until the next step changes them)."""
    return {k: a.numpy() for k, a in _device_arrays(state, contacts)}


def write_npz(path: Path, data: dict, *, before_rename: Callable[[], bool] | None = None) -> bool:
    """Write `data` (name -> array) as an .npz at a temporary name and rename it over `path`;
    a failed or interrupted write removes the temporary and leaves the previous file.
    `before_rename` (the background writer's wait for the backup) returning False: not renamed.
    Returns whether the file was renamed."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    try:
        np.savez(tmp, **data)  # stored, not compressed (a writer of its own measured slower: benchmarks/HISTORY.md, issue 19)
        chaos.point("checkpoint.written")
        if before_rename is not None and not before_rename():
            tmp.unlink(missing_ok=True)
            return False
        os.replace(tmp, path)
        return True
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save(path: Path, *, state: State, contacts: Contacts, arrays: dict, extra: dict) -> None:
    """Write arrays and scalars now; a crash during the write leaves the previous checkpoint intact."""
    write_npz(path, collect(host_arrays(state, contacts), contacts, state, arrays, extra))


class CheckpointWriter:
    """Checkpoints written in a background thread after a synchronous host copy (module docstring).

    submit(): wait for the previous checkpoint (re-raising its error), copy State and Contacts
    into the host buffers, queue the write; the file is renamed once every `after` ticket
    (run.h5's backup, the VTK queue) reports its writes done. drain() waits for the pending one;
    close() drains and stops the thread. Errors of a write are raised at the next submit, drain
    or close. asynchronous=False: submit writes before it returns (the same file)."""

    def __init__(self, *, asynchronous: bool = True) -> None:
        self._bg = Background("checkpoint", depth=1) if asynchronous else None
        self._buf: dict[str, object] = {}  # full name -> host wp.array (pinned for a CUDA source)
        self.written = 0  # checkpoints renamed into place
        self.dropped = 0  # not renamed: a write they wait for failed

    def _copy(self, state: State, contacts: Contacts) -> dict:
        import warp as wp

        out, dev = {}, None
        for k, a in _device_arrays(state, contacts):
            b = self._buf.get(k)
            if b is None or b.shape != a.shape or b.dtype != a.dtype:
                b = wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=a.device.is_cuda)
                self._buf[k] = b
            wp.copy(b, a)
            dev = a.device if a.device.is_cuda else dev
            out[k] = b.numpy()  # a view of the buffer: the write reads it before the next copy
        if dev is not None:
            wp.synchronize_device(dev)  # the device-to-host copies are done
        return out

    def submit(self, path: Path, *, state: State, contacts: Contacts, arrays: dict, extra: dict,
               after: Iterable[Ticket] = ()) -> None:
        self.drain()  # the buffers are free again, and memory holds one pending checkpoint at most
        if self._bg is None:
            data = collect(host_arrays(state, contacts), contacts, state, arrays, extra)
            self._write(path, data, list(after))
            return
        data = collect(self._copy(state, contacts), contacts, state, arrays, extra)
        self._bg.submit(self._write, Path(path), data, list(after))

    def _write(self, path: Path, data: dict, after: list[Ticket]) -> None:
        if write_npz(path, data, before_rename=lambda: all([t.wait() for t in after])):
            self.written += 1
        else:
            self.dropped += 1

    def drain(self) -> None:
        if self._bg is not None:
            self._bg.drain()

    def close(self) -> None:
        if self._bg is not None:
            self._bg.close()


def load(path: Path) -> dict:
    """Every array of a checkpoint; CheckpointError (with what to do) if it cannot be read."""
    fix = (f"it cannot be resumed from: start the run again without --resume (the other files in {Path(path).parent} "
           "are rewritten), or put back a copy of the checkpoint")
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except (zipfile.BadZipFile, EOFError, ValueError, OSError, KeyError) as exc:
        if isinstance(exc, OSError) and exc.errno is not None:
            raise CheckpointError(f"cannot read the checkpoint {path}: {exc.strerror}") from None
        why = "not an .npz archive" if "pickled" in str(exc) else f"{type(exc).__name__}: {exc}"
        raise CheckpointError(f"the checkpoint {path} is truncated or corrupt ({why}); {fix}") from None
    missing = [k for k in REQUIRED if k not in data]
    if any(k in data for k in BODY_LAYOUT):
        missing += [k for k in BODY_LAYOUT if k not in data]
    if missing:
        raise CheckpointError(f"the checkpoint {path} lacks {', '.join(missing)}: not a complete splitcell checkpoint; {fix}")
    return data


def restore(data: dict, *, state: State, contacts: Contacts) -> None:
    """Put a checkpoint's arrays into freshly built State and Contacts of the same model;
    CheckpointError (with what to do) when the checkpoint does not fit them."""
    fix = ("it cannot be resumed from: start the run again without --resume (the run's other files are rewritten), "
           "or resume with the scene and the splitcell version that wrote it")
    missing = [f"contacts.{k}" for k in contacts.arrays if f"contacts.{k}" not in data]
    if missing:
        raise CheckpointError(
            f"the checkpoint lacks {', '.join(missing)}: it was written by an older splitcell whose "
            f"neighbour-list layout differs; {fix}"
        )
    # the low parts of the positions (x_lo, body_x_lo, body_q_lo) may be absent: written before them, 0 is exact
    missing = [f"state.{k}" for k in state.arrays if f"state.{k}" not in data and not k.endswith("_lo")]
    if missing:
        raise CheckpointError(f"the checkpoint lacks {', '.join(missing)}: not a complete splitcell checkpoint; {fix}")
    bad = [f"state.{k} ({np.shape(data[f'state.{k}'])[0] if np.ndim(data[f'state.{k}']) else 'no'} rows, the model has "
           f"{getattr(state, k).shape[0]})" for k in state.arrays
           if f"state.{k}" in data and np.shape(data[f"state.{k}"])[:1] != (getattr(state, k).shape[0],)]
    if bad:
        raise CheckpointError(f"its state arrays {', '.join(bad)} do not match this scene's model (sphere or clump counts "
                              f"differ); {fix}")
    import warp as wp

    contacts.capacity = int(data["scalar.capacity"])
    dev = contacts.device
    for k in contacts.arrays:
        old = getattr(contacts, k)
        setattr(contacts, k, wp.array(data[f"contacts.{k}"], dtype=old.dtype, device=dev))
    for k in state.arrays:
        old = getattr(state, k)
        if k.endswith("_lo") and f"state.{k}" not in data:
            old.zero_()  # written before positions had a low part (kernels/twofloat.py): 0 is exact for it
            continue
        setattr(state, k, wp.array(data[f"state.{k}"], dtype=old.dtype, device=dev))
    state.step = int(data["scalar.step"])
    state.time = float(data["scalar.time"])
    contacts.builds = int(data["scalar.builds"])
    contacts.wall_ntri.fill_(-1)  # candidate wall faces are not saved: BVH queries until the next build
    contacts.torque_steps = int(data["scalar.torque_steps"])
