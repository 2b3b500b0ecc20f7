"""Resources a run will need, estimated from the scene's counts before anything is allocated.

A scene asking for more than the machine has is refused with the estimate, the free amount and
the keys to change, instead of failing inside numpy or Warp (an allocation error, a swap storm,
a disk filling up mid-run).

Memory, per sphere (free grains, clump members and glued grains), from the arrays the run
allocates (model.py: Model, State, Contacts; solver.py: the hash grid):
- per-sphere device arrays: ~200 bytes (model 36, state 60, contact diagnostics and wall springs
  ~90, hash grid ~16);
- neighbour slots: `SLOTS` per sphere (the capacity grows from 16 to what dense packings need,
  measured 20 to 30), each 17 bytes (index 4, spring 12, live flag 1), twice (the next build
  writes spare buffers);
- host: the same arrays pass through host memory (layout, model build, the checkpoint writer's
  host buffers, kept for the run), plus
  the fill's working arrays: the device figure again plus 300 bytes per sphere.
On the CPU device and host are the same memory, so both figures count against it.

Disk, from outputs: HDF5 snapshots (36 bytes per sphere: position, velocity, angular velocity
in float32), VTK frames (~130 bytes per sphere: float64 points, point data, base64), the series
rows, and two checkpoints (the file and its temporary copy while it is written) plus the HDF5
backup made at each checkpoint (a second copy of run.h5).
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from .scene import Scene, driven_time

SLOTS = 32
SPHERE_BYTES = 200
SLOT_BYTES = 17
HOST_EXTRA_BYTES = 300
SNAPSHOT_BYTES = 36
VTK_BYTES = 130
SERIES_COLUMNS = 24


class ResourceError(RuntimeError):
    """The scene needs more memory or disk than is free; the message has both figures and the fix."""


@dataclass
class Estimate:
    grains: int
    spheres: int  # free spheres or clump members, plus glued grains or plate spheres
    device_bytes: int
    host_bytes: int
    disk_bytes: int | None = None


def _gib(b: float) -> str:
    return f"{b / 2**30:.3g} GiB" if b >= 2**27 else f"{b / 2**20:.3g} MiB"


def sphere_counts(scene: Scene) -> tuple[int, int]:
    """(free grains, all spheres) from the scene alone, without building the fill."""
    from .simulation import clump_templates, particle_count

    n = particle_count(scene)
    members = 1.0
    if scene.particles.is_clump:
        t = clump_templates(scene)
        members = sum(len(x.radii) for x in t) / len(t)
    from .cells import cell_of

    glued = cell_of(scene).glued_estimate(scene)
    return n, int(math.ceil(n * members + glued))


def estimate(scene: Scene) -> Estimate:
    n, spheres = sphere_counts(scene)
    dev = spheres * (SPHERE_BYTES + 2 * SLOTS * SLOT_BYTES)
    return Estimate(n, spheres, dev, dev + spheres * HOST_EXTRA_BYTES)


def available_host_bytes() -> int | None:
    """MemAvailable of /proc/meminfo (Linux), else free physical pages; None when unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def available_device_bytes(device: str) -> int | None:
    """Free memory of a CUDA device (Warp), None for the CPU or when unknown."""
    if not device.startswith("cuda"):
        return None
    import warp as wp

    try:
        return int(wp.get_device(device).free_memory)
    except Exception:  # noqa: BLE001 - a driver without the query: no device check
        return None


def _fix(est: Estimate) -> str:
    return (f"the scene has {est.grains} free grains ({est.spheres} spheres with clump members and glued grains): "
            "lower geometry.particle_count (or fill_height), or run on a machine with more memory")


def check_memory(scene: Scene, device: str = "cpu") -> Estimate:
    """Refuse (ResourceError) a scene whose arrays will not fit the free host or device memory."""
    est = estimate(scene)
    host = available_host_bytes()
    need_host = est.host_bytes + (est.device_bytes if device == "cpu" else 0)
    if host is not None and need_host > host:
        raise ResourceError(
            f"not enough memory: the run needs about {_gib(need_host)} of host memory, {_gib(host)} is free; " + _fix(est)
        )
    free = available_device_bytes(device)
    if free is not None and est.device_bytes > free:
        raise ResourceError(
            f"not enough GPU memory on {device}: the run needs about {_gib(est.device_bytes)}, {_gib(free)} is free; " + _fix(est)
        )
    return est


def disk_estimate(scene: Scene, est: Estimate | None = None) -> int:
    """Bytes the asked outputs will take in --out (an upper estimate, the settling at its longest)."""
    from .simulation import nominal_fill_height

    est = est or estimate(scene)
    h = nominal_fill_height(scene, est.grains)
    t = scene.fill.settle_max_time + scene.drive.start + driven_time(scene, h)
    o = scene.outputs
    series = (t / o.hdf5.series_every + 1) * (SERIES_COLUMNS + 1) * 8
    snaps = (1 + (t / o.hdf5.snapshot_every if o.hdf5.snapshot_every else 0)) * est.spheres * SNAPSHOT_BYTES
    vtk = (t / o.vtk.every + 1) * est.spheres * VTK_BYTES if o.vtk.every else 0
    h5 = series + snaps + est.spheres * 40  # static arrays
    ckpt = est.device_bytes
    return int(2 * h5 + vtk + 2 * ckpt)


def check_disk(scene: Scene, out: Path, est: Estimate | None = None) -> int:
    """Refuse (ResourceError) outputs that will not fit the free space of the disk holding `out`."""
    need = disk_estimate(scene, est)
    p = Path(out).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        free = shutil.disk_usage(p).free
    except OSError:
        return need
    if need > free:
        o = scene.outputs
        raise ResourceError(
            f"not enough disk space in {out}: the outputs need about {_gib(need)}, {_gib(free)} is free there; "
            f"write fewer frames (outputs.vtk.every = {o.vtk.every} s, outputs.hdf5.snapshot_every = "
            f"{o.hdf5.snapshot_every} s: larger, or null), or choose an --out on a larger disk"
        )
    return need
