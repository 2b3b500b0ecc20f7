"""Checkpoints: the whole dynamic state of a run in one .npz, written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import warp as wp

from .model import Contacts, State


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
    np.savez(tmp, **data)
    os.replace(tmp, path)


def load(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def restore(data: dict, *, state: State, contacts: Contacts) -> None:
    """Put a checkpoint's arrays into freshly built State and Contacts of the same model."""
    missing = [k for k in contacts.arrays if f"contacts.{k}" not in data]
    if missing:
        raise ValueError(
            f"the checkpoint lacks {', '.join(missing)}: it was written by an older splitcell whose "
            "neighbour-list layout differs; rerun the scene from the start (delete the checkpoint)"
        )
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
    contacts.torque_steps = int(data["scalar.torque_steps"])
