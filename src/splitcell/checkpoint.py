"""Checkpoints: the whole dynamic state of a run in one .npz, written atomically.

The file is written to a temporary name and renamed over the old one, so a process killed at
any moment leaves either the previous checkpoint or the new one, never a mix; a write that fails
(disk full, read-only folder) removes its temporary file and leaves the previous checkpoint.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from . import chaos
from .model import Contacts, State

REQUIRED = ("scalar.step", "scalar.time", "scalar.capacity", "scalar.builds", "scalar.torque_steps", "scalar.scene_yaml",
            "scalar.phase", "layout.x", "layout.radius", "layout.kind")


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


def save(path: Path, *, state: State, contacts: Contacts, arrays: dict, extra: dict) -> None:
    """Write arrays and scalars; a crash during the write leaves the previous checkpoint intact."""
    data = {f"state.{k}": getattr(state, k).numpy() for k in state.arrays}
    data.update({f"contacts.{k}": getattr(contacts, k).numpy() for k in contacts.arrays})
    data.update(arrays)  # host arrays under their full names ("layout.x", "profile.sum", ...)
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
    tmp = path.with_name(path.name + ".tmp.npz")
    try:
        np.savez(tmp, **data)
        chaos.point("checkpoint.written")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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
